r"""Exact metrics of a truncated model's policy on the untruncated model.

Extension rule
    A stationary policy :math:`\pi` of the model truncated at :math:`N` acts on the
    untruncated model by keeping its boundary action for every larger counter: a state whose
    counter :math:`c` exceeds :math:`N` takes the action of the state with :math:`c = N`
    (for beliefs, of the belief whose last component holds :math:`c \ge N`).

Exact lumping
    Under the extended policy, the process of clipped counters :math:`\min(c, N)` is a
    Markov chain, and it is the truncated model itself: the action and the next clipped
    value depend on the clipped value only. So the truncated chain's long-run law
    :math:`p` is the exact law of the clipped states, and only the *costs* beyond
    :math:`N` differ: the model charges :math:`\kappa\,\varphi(N)` where the untruncated
    chain pays :math:`\kappa\,\varphi(c + 1)` (:class:`CounterTail`).

Level process
    Let :math:`q_\ell(s)` be the long-run probability of the truncated state :math:`s` with
    the counter at :math:`N + \ell`. Mass enters level 0 from the states where the counter
    is :math:`N - 1` and moves up a level at each step without a reset:

    .. math:: q_0 = (p \circ e)\, T_\pi, \qquad q_{\ell+1} = q_\ell\, T_\pi,

    with :math:`e` the entry weights and :math:`T_\pi` the policy's ``survive`` matrix. The
    correction of a metric is
    :math:`\Delta = \sum_{\ell \ge 0} a_\ell\,(\varphi(N+\ell+1) - \varphi(N))`,
    :math:`a_\ell = q_\ell\,\kappa_\pi`. It is computed per recurrent class :math:`K` of the
    truncated chain (weighted by its absorption probability):

    * *trace sequences* (linear, :math:`\varphi(m) = r^T X^m v`): the vectors
      :math:`y_s = \sum_\ell q_\ell(s) X^\ell v_{N+1}` solve
      :math:`(I - T_\pi^T \otimes X)\,y = q_0 \otimes v_{N+1}`, one sparse solve; the series
      converges iff :math:`\rho(T_\pi)\,\max(1, \rho(A)^2) < 1` on the part reachable from
      :math:`q_0`, and otherwise the metric is ``inf`` with that product as its certificate
      (the side of the limit is decided by a bracket of :math:`\rho`,
      :func:`secopt.mdp.linalg.spectral_radius_below`, the eigenvalues only name it);
    * *information* (increments :math:`d_m = \varphi(m+1) - \varphi(m)` non-increasing to
      :math:`d_\infty`): :math:`\Delta = \sum_i d_{N+i} A_i` with
      :math:`A_i = q_i (I - T_\pi)^{-1}\kappa_\pi`; after :math:`I` terms the rest lies in
      :math:`[d_\infty S_I, d_{N+I} S_I]`, :math:`S_I = q_I (I - T_\pi)^{-2}\kappa_\pi`, and
      the sum stops when that bracket is below :data:`EXACT_RTOL` of the value, or when
      :math:`d_{N+I}` equals :math:`d_\infty` to rounding (:data:`LIMIT_ULPS`), where the
      rest is exactly :math:`d_\infty S_I` (a counter that almost never resets would
      otherwise take :data:`MAX_INFORMATION_TERMS` terms);
    * a class in which the counter never resets (no survive row leaks) has the counter
      growing without bound: the metric is :math:`\kappa_\pi\,\varphi(\infty)` there, ``inf``
      unless :math:`A` is stable.

Rare resets
    A policy that transmits in the corner with probability 3.6e-18 resets the counter at
    that rate: :math:`T_\pi`'s rows are one to rounding, an LU of :math:`I - T_\pi` loses
    every digit, and the information would be read as never reset (``inf``). Yet it is
    finite: information is charged on the resets themselves, at rate :math:`\kappa_\pi`
    about the leak, after a gap of about :math:`1/\text{leak}` steps, so the correction is
    about :math:`d_\infty` times the mass beyond :math:`N`. Where the tail carries its
    ``exits`` (the reset probabilities, summed from the transitions) and the expected time
    to reset passes :data:`~secopt.mdp.gth.CAREFUL_TIME`, the solves with
    :math:`(I - T_\pi)^{-1}` are GTH eliminations with those exits
    (:func:`secopt.mdp.gth.gth_factor`): every pivot a sum of non-negative terms, each entry
    of :math:`h` and :math:`h_2` to a few ulps however rare the reset. Only a class whose
    exits are all exactly zero never resets.

Transient states
    The long-run law puts no mass on transient states, but the counter's *cost* can still
    blow up there: if the start reaches the level process through transient states in
    which the counter survives with :math:`\rho(T_R)\max(1, \rho(A)^2) \ge 1` (a link
    state that blocks every transmission for a geometric time, say), the expected cost at
    step :math:`k` grows like :math:`(\rho(T_R)\rho(A)^2)^k` and its Cesàro average is
    infinite though the class is left for good: the trace metric is ``inf`` with that
    product as its reason.

Each metric gets a status: ``exact`` (computed as above to rounding), ``converged`` (the
information bracket stopped above rounding but below :data:`CONVERGED_RTOL`), ``inf`` (with
the failing condition as the reason) or ``truncation-driven`` (no exact evaluation was
possible; the value shown is the truncated model's).
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import math
import threading
import weakref
from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation
from secopt.mdp.gth import CAREFUL_TIME, gth_factor
from secopt.mdp.linalg import solve_m_matrix, spectral_radius, spectral_radius_below
from secopt.models.tail_transients import transient_blowup, transient_states

__all__ = [
    "CounterTail",
    "Untruncated",
    "untruncated",
    "METRIC_STATUSES",
    "EXACT_RTOL",
    "CONVERGED_RTOL",
]


@dataclasses.dataclass(frozen=True, eq=False)
class CounterTail:
    """How a truncated counter continues beyond its truncation level ``N``.

    Used by :func:`untruncated` to evaluate a policy on the untruncated
    model (docs/conventions.md, "Untruncated metrics").

    Attributes
    ----------
    counter : str
        Name of the counter (``"n"``, ``"n_e"``).
    N : int
        Its truncation level: the model's states hold ``min(counter, N)``.
    entry : (S,) float array
        Probability that the counter equals ``N - 1`` exactly, given the state.
    survive : (L, S) sparse array
        ``survive[l, s']``: probability of moving to ``s'`` from pair ``l`` with the counter
        incremented (no reset), restricted to the moves that leave it ``>= N``.
    costs : mapping of metric name to ``(kappa, sequence)``
        The metric's cost at a state whose counter is ``c`` is ``kappa[l] * phi(c + 1)`` plus
        a part that does not depend on ``c``; the model charges ``phi(min(c + 1, N))``.
        ``sequence`` gives ``phi`` (:mod:`secopt.plant.sequences`).
    exits : (L,) float array, optional
        ``exits[l]``: probability that pair ``l``'s move does *not* survive (the counter
        resets), summed from the transitions, never computed as ``1 - survive.sum(1)``. With
        it a counter that resets with probability 1e-18 per step keeps its tail finite
        (module docstring, "Rare resets"); without it rows within rounding of one are read
        as never resetting.
    """

    counter: str
    N: int
    entry: np.ndarray
    survive: sp.csr_array
    costs: Mapping[str, tuple]
    exits: np.ndarray | None = None


#: the per-metric statuses of an untruncated value
METRIC_STATUSES = ("exact", "converged", "inf", "truncation-driven")

#: an information bracket this narrow (relative) is exact to rounding
EXACT_RTOL = 1e-15
#: ... and this narrow, converged
CONVERGED_RTOL = 1e-9
#: largest Kronecker system (unknowns) solved for a trace correction
MAX_KRONECKER_UNKNOWNS = 2_000_000
#: largest Kronecker matrix (stored entries, about 12 bytes each) built for it: a 100-state
#: plant's X = A (x) A has 10^8 entries, and its product with T would not fit in memory
MAX_KRONECKER_ENTRIES = 20_000_000
#: information terms summed at most
MAX_INFORMATION_TERMS = 100_000
#: increments this many ulps from their limit have reached it (the information tail sum
#: then stops with the rest at the limit)
LIMIT_ULPS = 8
#: a class whose survive rows all sum to 1 within this never resets the counter
STUCK_ATOL = 1e-12


@dataclasses.dataclass(frozen=True)
class Untruncated:
    """Metrics of the extended policy on the untruncated model, with a status per metric."""

    metrics: dict
    status: dict
    reasons: dict


def _solve(T: sp.sparray, b: np.ndarray) -> np.ndarray:
    """``(I - T) x = b`` for a substochastic ``T`` with ``rho(T) < 1`` (an M-matrix)."""
    n = T.shape[0]
    return solve_m_matrix(sp.eye_array(n) - sp.csr_array(T), b)


def _trace_sum(T, q0, k, seq, N) -> float:
    """``sum_l (q0 T^l k) phi(N + l + 1)`` by one Kronecker solve (module docstring)."""
    w = seq.state(N + 1)
    ws, qs = float(np.max(np.abs(w))), float(np.sum(q0))
    X = seq.X
    M = sp.eye_array(T.shape[0] * X.shape[0]) - sp.kron(sp.csr_array(T).T, sp.csr_array(X))
    rhs = np.kron(q0 / qs, w / ws)
    Y = spla.spsolve(sp.csc_array(M), rhs).reshape(T.shape[0], X.shape[0])
    return float((k @ Y) @ seq.readout) * ws * qs


def _information_sum(T, q0, k, seq, N, h, h2) -> tuple[float, float]:
    """``sum_i d_{N+i} A_i`` and the width of its final bracket (module docstring), from
    ``h = (I - T)^{-1} k`` and ``h2 = (I - T)^{-1} h``."""
    TT = sp.csr_array(T).T
    q = q0.copy()
    acc = 0.0
    d_inf = seq.increment_limit
    for i in range(MAX_INFORMATION_TERMS):
        acc += seq.increment(N + i) * float(q @ h)
        q = TT @ q
        rest = float(q @ h2)
        nxt = seq.increment(N + i + 1)
        lo, hi = acc + d_inf * rest, acc + nxt * rest
        if hi - lo <= EXACT_RTOL * max(abs(hi), 1e-300):
            return 0.5 * (lo + hi), hi - lo
        if abs(nxt - d_inf) <= LIMIT_ULPS * np.finfo(float).eps * abs(d_inf):
            # the increments have reached their limit to rounding: the rest is d_inf * rest
            # (a counter that almost never resets leaves a large rest; summing on would only
            # repeat d_inf)
            return lo, 0.0
    return 0.5 * (lo + hi), hi - lo


def _class_correction(
    tail: CounterTail, name: str, kappa_pi: np.ndarray, cls, p, Tpi, exits_pi=None
):
    """Correction of metric ``name`` on the recurrent class ``cls``: ``(value, status, reason)``;
    ``exits_pi`` the policy's reset probabilities per state (module docstring, "Rare resets")."""
    _, seq = tail.costs[name]
    N = tail.N
    TK = sp.csr_array(Tpi[cls][:, cls])
    k = kappa_pi[cls]
    if exits_pi is not None:
        stuck = not np.any(exits_pi[cls] > 0.0)
    else:
        stuck = bool(np.all(np.asarray(TK.sum(axis=1)).ravel() >= 1.0 - STUCK_ATOL))
    if stuck:
        weight = float(p @ k)
        if weight <= 0.0:
            return 0.0, "exact", ""
        lim = seq.limit
        if math.isinf(lim):
            return (
                math.inf,
                "inf",
                (
                    f"the counter {tail.counter} never resets on a recurrent class of the extended "
                    f"policy (it waits forever there), so it grows without bound"
                ),
            )
        return weight * (lim - seq.value(N)), "exact", ""
    q0 = (p * tail.entry[cls]) @ TK
    if not np.any(q0 > 0):
        return 0.0, "exact", ""
    seen = csg.breadth_first_order(
        TK, int(np.flatnonzero(q0 > 0)[0]), directed=True, return_predecessors=False
    )
    reach = np.zeros(len(cls), dtype=bool)
    reach[seen] = True
    for s in np.flatnonzero(q0 > 0):
        if not reach[s]:
            reach[csg.breadth_first_order(TK, int(s), directed=True, return_predecessors=False)] = (
                True
            )
    TR, qR, kR = TK[reach][:, reach], q0[reach], k[reach]
    if seq.linear:
        if not spectral_radius_below(TR, 1.0 / seq.growth):
            rho = spectral_radius(TR)
            return (
                math.inf,
                "inf",
                (
                    f"beyond N = {N} the counter {tail.counter} survives with spectral radius "
                    f"rho(T) = {rho:.6g} per step and rho(T) max(1, rho(A)^2) = {rho * seq.growth:.6g} >= 1"
                ),
            )
        X_entries = seq.X.nnz if sp.issparse(seq.X) else int(np.count_nonzero(seq.X))
        entries = sp.csr_array(TR).nnz * X_entries
        if TR.shape[0] * seq.X.shape[0] > MAX_KRONECKER_UNKNOWNS or entries > MAX_KRONECKER_ENTRIES:
            return (
                0.0,
                "truncation-driven",
                (
                    f"the exact tail of {tail.counter} needs {TR.shape[0] * seq.X.shape[0]:,} unknowns "
                    f"and a matrix of {entries:,} entries (limits {MAX_KRONECKER_UNKNOWNS:,} and "
                    f"{MAX_KRONECKER_ENTRIES:,})"
                ),
            )
        total = _trace_sum(TR, qR, kR, seq, N)
        corr = total - seq.value(N) * float(qR @ _solve(TR, kR))
        return max(corr, 0.0), "exact", ""
    solved = _rare_reset_solves(TR, exits_pi[cls][reach], kR) if exits_pi is not None else None
    if solved is None:
        if not spectral_radius_below(TR, 1.0 - 1e-12):
            rho = spectral_radius(TR)
            return (
                math.inf,
                "inf",
                f"the counter {tail.counter} almost never resets (rho(T) = {rho:.12g})",
            )
        h = _solve(TR, kR)
        solved = h, _solve(TR, h)
    elif not (np.all(np.isfinite(solved[0])) and np.all(np.isfinite(solved[1]))):
        return (
            math.inf,
            "inf",
            f"the counter {tail.counter} never resets on a set of states the level process reaches",
        )
    corr, width = _information_sum(TR, qR, kR, seq, N, *solved)
    if width <= EXACT_RTOL * max(abs(corr), 1e-300):
        return corr, "exact", ""
    status = (
        "converged" if width <= CONVERGED_RTOL * max(abs(corr), 1e-300) else "truncation-driven"
    )
    return (
        corr,
        status,
        f"the tail sum of {name} stopped with relative bracket {width / max(abs(corr), 1e-300):.2g}",
    )


def _rare_reset_solves(TR, exits: np.ndarray, k: np.ndarray):
    """``(h, h2)`` by GTH elimination with the exact exits where resetting is rare (the
    expected time to reset past :data:`~secopt.mdp.gth.CAREFUL_TIME`, module docstring
    "Rare resets"); ``None`` where it is not (the LU is accurate) or the band is too wide."""
    if spectral_radius_below(TR, 1.0 - 1.0 / CAREFUL_TIME):
        return None
    solve = gth_factor(TR, exits)
    if solve is None:
        return None
    h = solve(k)
    return h, solve(h)


def untruncated(
    model: MDP, policy: np.ndarray, evaluation: Evaluation, tails: tuple = ()
) -> Untruncated:
    """Metrics of ``policy`` extended beyond the truncation (module docstring).

    ``evaluation`` is the policy's exact evaluation on ``model``
    (:func:`secopt.mdp.evaluate.evaluate_policy`), ``tails`` the counters'
    :class:`CounterTail` (no tails: the model is exact). The last
    :data:`CACHE_PER_MODEL` answers are kept per model, keyed by the policy's bytes (the
    evaluation is a function of the policy), so the methods of a cross-check that return
    the same policy pay for its tails once; each call returns its own dictionaries.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, evaluate_policy, evaluate_threshold
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> m = known_model(s, Channel(0.6, 0.8), N=8)
    >>> pol = m.layout.coordinate("n") >= 2        # transmit iff n >= 2
    >>> from secopt.models.extension import estimation
    >>> tails = estimation(m).tails                 # the counters n and n_e
    >>> u = untruncated(m, m.deterministic(pol), evaluate_policy(m, pol), tails)
    >>> exact = evaluate_threshold(s, Channel(0.6, 0.8), 2).metrics
    >>> bool(abs(u.metrics["eavesdropper_error"] / exact["eavesdropper_error"] - 1) < 1e-12)
    True
    """
    if not tails:
        metrics = dict(evaluation.metrics)
        return Untruncated(metrics, {m: "exact" for m in metrics}, {})
    key = _policy_key(policy)
    with _CACHE_LOCK:
        found = _CACHE.get(model, {}).get(key)
    if found is None:
        found = _untruncated(model, policy, evaluation, tails)
        with _CACHE_LOCK:
            per_model = _CACHE.setdefault(model, collections.OrderedDict())
            per_model[key] = found
            while len(per_model) > CACHE_PER_MODEL:
                per_model.popitem(last=False)
    return Untruncated(dict(found.metrics), dict(found.status), dict(found.reasons))


#: untruncated evaluations kept per model, by policy: the methods of a cross-check (LP, RVI
#: and PI usually return the same policy) and a report's renderers share one evaluation
CACHE_PER_MODEL = 8
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CACHE_LOCK = threading.Lock()


def _policy_key(policy: np.ndarray) -> bytes:
    data = np.ascontiguousarray(policy, dtype=float)
    return hashlib.blake2b(data.tobytes() + repr(data.shape).encode(), digest_size=16).digest()


def _untruncated(model: MDP, policy: np.ndarray, evaluation: Evaluation, tails) -> Untruncated:
    """:func:`untruncated` itself, on a model with tails (no cache)."""
    metrics = dict(evaluation.metrics)
    status = {m: "exact" for m in metrics}
    reasons: dict[str, str] = {}
    weights = policy[model.state_of, model.action_of]
    W = sp.csr_array(
        (weights, (model.state_of, np.arange(model.n_pairs))), shape=(model.n_states, model.n_pairs)
    )
    rank = {"exact": 0, "converged": 1, "truncation-driven": 2, "inf": 3}
    transient = transient_states(model, policy, evaluation)
    for tail in tails:
        Tpi = sp.csr_array(W @ tail.survive)
        exits_pi = None if tail.exits is None else W @ np.asarray(tail.exits, dtype=float)
        for name, (_, seq) in tail.costs.items():
            why = transient_blowup(tail, seq, Tpi, transient) if seq.linear else ""
            if why:
                status[name], reasons[name] = "inf", why
        for name, (kappa, _) in tail.costs.items():
            kappa_pi = model.policy_average(policy, kappa)
            for cls, alpha in zip(evaluation.recurrent_classes, evaluation.absorption, strict=True):
                if alpha <= 0 or status[name] == "inf":
                    continue
                p = evaluation.distribution[cls] / alpha
                corr, st, why = _class_correction(tail, name, kappa_pi, cls, p, Tpi, exits_pi)
                if st != "truncation-driven":
                    metrics[name] = metrics[name] + alpha * corr
                if rank[st] > rank[status[name]]:
                    status[name] = st
                    if why:
                        reasons[name] = why
    for name, st in status.items():
        if st == "truncation-driven":
            metrics[name] = evaluation.metrics[name]
        elif st == "inf":
            metrics[name] = math.inf
    return Untruncated(metrics, status, reasons)
