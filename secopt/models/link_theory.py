r"""The paper's theory on a Markov-modulated link (docs/conventions.md, "Markov channels").

:func:`classify_link` is :func:`secopt.plant.theory.classify` for a
:class:`~secopt.plant.link.MarkovChannel`; for a one-state chain it reaches the same
verdicts (tests/models/test_link_theory.py). Write :math:`g = \rho(A)^2` for the growth of
:math:`\mathrm{tr} f^m(\bar P)`.

Divergence (eq. (13), stability_condition, on a Markov link; Liu et al., IEEE TAC 2022)
    :math:`g\,\min_\ell \rho(F_\ell) \ge 1` (:meth:`MarkovChannel.failure_radius
    <secopt.plant.link.MarkovChannel.failure_radius>`): every policy has
    :math:`E[\mathrm{tr}\,P] = \infty`; with :math:`\lambda_e` in place of :math:`\lambda`,
    every policy has :math:`E[\mathrm{tr}\,P_e] = \infty`. An objective penalising the
    metric has no finite value: ``"diverges"``.

Witness thresholds (Theorem 3.4, infinite_horizon_unbounded_thm, on a Markov link)
    The policy "transmit at level :math:`\ell(o)` iff the *driving* counter is
    :math:`\ge t`" (driving: the receiver's :math:`n`; in the mirror, the eavesdropper's
    :math:`n_e`) acts on the chain of :math:`(\min(n, t), o)`. The *watched* counter (the
    other one) survives a slot unless its party receives; restricted to those moves the
    chain has spectral radius :math:`\sigma(t)` (:func:`survival_radius`, on the recurrent
    classes reachable from the start), and the watched party's expected error is infinite
    iff :math:`g\,\sigma(t) \ge 1`, exactly, while the driving party's error is finite iff
    :math:`g\,\rho(F_\ell) < 1` for the rule :math:`\ell`. :func:`witness_threshold` finds
    the smallest such :math:`t` by doubling and bisection (:math:`\sigma` grows with
    :math:`t`: fewer transmissions), checking the :math:`t` it returns. On the i.i.d. link
    this is exact where eq. (14) (lambda_e_condition_infinite_horizon) is only sufficient,
    so its :math:`t` is at most the paper's.

Classification
    As :func:`secopt.plant.theory.classify`: rewarding ``eavesdropper_error`` while the
    receiver can be kept stable is ``"unbounded"`` if the witness exists and (with
    constraints) its exact metrics (:func:`evaluate_link_threshold`) meet every constraint
    and none bounds ``eavesdropper_error`` from above; rewarding ``estimation_error``
    without constraints is ``"unbounded"`` when :math:`A` is unstable and
    ``eavesdropper_error`` is not penalised (never transmit), or through the mirror
    witness.

Exact threshold evaluation
    :func:`evaluate_link_threshold` evaluates "transmit at level :math:`\ell(o)` iff
    :math:`n \ge T(o)`" on the model truncated at :math:`N = \max T + 1` and
    :math:`N_e = 1`: the policy's boundary action is its action beyond :math:`N` and it
    ignores :math:`n_e`, so the untruncated evaluation of :mod:`secopt.models.tails` is the
    policy's exact value, ``inf`` with its certificate where infinite.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.linalg import spectral_radius
from secopt.mdp.objective import Constraint, Objective
from secopt.models.extension import estimation
from secopt.models.known import MAX_KNOWN_STATES, known_model
from secopt.models.tails import untruncated
from secopt.plant.link import MarkovChannel
from secopt.plant.paper import cite
from secopt.plant.system import System
from secopt.plant.theory import WITNESS_MARGIN, Classification

__all__ = [
    "LinkThresholdEvaluation",
    "classify_link",
    "evaluate_link_threshold",
    "survival_radius",
    "threshold_policy",
    "witness_threshold",
    "witness_levels",
    "WITNESS_T_MAX",
]

#: largest witness threshold searched
WITNESS_T_MAX = 4096

_PARTY = {"receiver": "reception", "eavesdropper": "eavesdrop"}


def _growth(system: System) -> float:
    return system.spectral_radius**2


def survival_radius(link: MarkovChannel, t: int, driving: str, levels) -> float:
    """:math:`\\sigma(t)` of the module docstring: the watched counter's survival radius
    under "transmit at ``levels[o]`` iff the ``driving`` counter is ``>= t``".

    Examples
    --------
    >>> from secopt.plant.channel import Channel
    >>> link = MarkovChannel.iid(Channel(0.6, 0.6))
    >>> round(survival_radius(link, 0, "receiver", [1]), 12)  # always transmit: 1 - lambda_e
    0.4
    """
    t = validate.integer(t, "t", minimum=0)
    validate.choice(driving, "driving", tuple(_PARTY))
    M = link.n_states
    n_hat = t + 1
    size = n_hat * M
    full_r, full_c, full_v, surv = [], [], [], []
    o = np.arange(M)

    def add(src, dst_level, kernel_rows, survives):
        # src: (n_hat_value), kernel_rows: (M, M) from each o to each o'
        rr = np.repeat(src * M + o, M)
        cc = np.tile(dst_level * M + o, M)
        vv = kernel_rows.ravel()
        full_r.append(rr)
        full_c.append(cc)
        full_v.append(vv)
        surv.append(np.full(vv.size, survives))

    T = link.transition
    for k in range(t):
        add(k, k + 1, T, True)
    # at the threshold: transmit; outcomes (r, e) = (1,1), (1,0), (0,1), (0,0)
    kernels = np.zeros((4, M, M))
    for oo in range(M):
        K = link.outcome_kernels(int(levels[oo]))
        kernels[:, oo, :] = K[:, oo, :]
    if driving == "receiver":  # driving success r, watched success e
        moves = [(0, False), (0, True), (t, False), (t, True)]
    else:  # driving success e, watched success r
        moves = [(0, False), (t, False), (0, True), (t, True)]
    for i, (dst, survives) in enumerate(moves):
        add(t, dst, kernels[i], survives)
    r, c, v, s = map(np.concatenate, (full_r, full_c, full_v, surv))
    full = sp.csr_array((v, (r, c)), shape=(size, size))
    keep = s & (v > 0)
    S = sp.csr_array((v[keep], (r[keep], c[keep])), shape=(size, size))
    start = link.initial_index  # (0, initial)
    reach = np.zeros(size, dtype=bool)
    G = sp.csr_array(full > 0)
    reach[csg.breadth_first_order(G, start, directed=True, return_predecessors=False)] = True
    n_comp, label = csg.connected_components(G, directed=True, connection="strong")
    worst = 0.0
    for k in range(n_comp):
        members = np.flatnonzero(label == k)
        if not reach[members[0]]:
            continue
        outside = np.flatnonzero(label != k)
        if sp.csr_array(full[members][:, outside]).nnz:  # not closed: transient
            continue
        worst = max(worst, spectral_radius(sp.csr_array(S[members][:, members])))
    return worst


def witness_threshold(system: System, link: MarkovChannel, driving: str, levels) -> int | None:
    """Smallest ``t`` (module docstring) at which the watched party's error is infinite
    under the threshold policy on the ``driving`` counter; ``None`` if none up to
    :data:`WITNESS_T_MAX` or for a stable ``A``."""
    g = _growth(system)
    if not system.is_unstable:
        return None

    def diverges(t):
        return g * survival_radius(link, t, driving, levels) >= 1.0

    if diverges(0):
        return 0
    hi = 1
    while not diverges(hi):
        if hi >= WITNESS_T_MAX:
            return None
        hi = min(2 * hi, WITNESS_T_MAX)
    lo = hi // 2  # does not diverge (checked above, or t = 0)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if diverges(mid):
            hi = mid
        else:
            lo = mid
    return hi


@dataclasses.dataclass(frozen=True)
class LinkThresholdEvaluation:
    """Exact metrics of "transmit at level ``levels[o]`` iff ``n >= thresholds[o]``".

    Attributes
    ----------
    thresholds, levels : tuple of int
        Per observed channel state.
    metrics : dict
        ``math.inf`` where infinite.
    status : dict
        Per metric: ``exact``, ``converged`` or ``inf`` (:mod:`secopt.models.tails`).
    reasons : dict
        For each infinite metric, the certificate.
    N : int
        The truncation of the model evaluated (``max(thresholds) + 1``).
    """

    thresholds: tuple
    levels: tuple
    metrics: dict
    status: dict
    reasons: dict
    N: int


def _per_state(value, name: str, M: int, minimum: int, maximum: int | None = None) -> tuple:
    if isinstance(value, (list, tuple, np.ndarray)):
        vals = list(value)
        if len(vals) != M:
            raise InputError(f"{name} needs {M} values (one per channel state), found {len(vals)}")
    else:
        vals = [value] * M
    return tuple(
        validate.integer(v, f"{name}[{i}]", minimum=minimum, maximum=maximum)
        for i, v in enumerate(vals)
    )


def threshold_policy(model: MDP, thresholds, levels=None, counter: str = "n") -> np.ndarray:
    """``(S, A)`` policy "transmit at ``levels[o]`` iff ``counter >= thresholds[o]``" on a
    known-eavesdropper model (default levels: the best effective reception per state).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), 4)
    >>> threshold_policy(m, 2)[m.layout.index(n=2, n_e=0)].tolist()
    [0.0, 1.0]
    """
    link = estimation(model).params.link
    T = _per_state(thresholds, "thresholds", link.n_states, 0)
    L = _levels(link, levels)
    o = model.layout.coordinate("c") if "c" in model.layout.names else np.zeros(model.n_states, int)
    k = model.layout.coordinate(counter)
    act = np.where(k >= np.asarray(T)[o], np.asarray(L)[o], 0)
    return model.deterministic(act)


def evaluate_link_threshold(
    system: System, channel, thresholds, levels=None
) -> LinkThresholdEvaluation:
    """Exact metrics of a channel-dependent threshold policy (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, evaluate_threshold
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> ev = evaluate_link_threshold(s, Channel(0.6, 0.6), 1)
    >>> exact = evaluate_threshold(s, Channel(0.6, 0.6), 1).metrics["estimation_error"]
    >>> bool(abs(ev.metrics["estimation_error"] / exact - 1) < 1e-12)
    True
    """
    link = channel if isinstance(channel, MarkovChannel) else MarkovChannel.iid(channel)
    T = _per_state(thresholds, "thresholds", link.n_states, 0)
    L = _levels(link, levels)
    top = system.largest_counter
    if top is not None and max(T) + 1 > top:
        raise InputError(
            f"thresholds must be at most {top - 1:,} for this system: the exact evaluation "
            f"holds every n up to the threshold, and tr f^n(P_bar) overflows double precision "
            f"beyond n = {top:,}; found {max(T):,}"
        )
    N = max(T) + 1
    largest = MAX_KNOWN_STATES // (2 * link.n_states) - 2
    if N - 1 > largest:
        raise InputError(
            f"thresholds must be at most {largest:,} for an exact evaluation on this link "
            f"(the model holds every n up to the threshold), found {N - 1:,}"
        )
    model = known_model(system, channel, N, N_e=1)  # the policy ignores n_e: its tail is exact
    pol = threshold_policy(model, T, L)
    u = untruncated(model, pol, evaluate_policy(model, pol), estimation(model).tails)
    return LinkThresholdEvaluation(T, L, dict(u.metrics), dict(u.status), dict(u.reasons), N)


def _levels(link: MarkovChannel, levels) -> tuple[int, ...]:
    """Validated per-state levels (default: the best effective reception per state)."""
    given = link.best_levels("reception") if levels is None else levels
    return _per_state(given, "levels", link.n_states, 1, link.n_levels)


# ---------------------------------------------------------------- classification
def _stability(system: System, link: MarkovChannel, party: str):
    radius, rule = link.failure_radius(_PARTY[party])
    return _growth(system) * radius, rule


def classify_link(
    system: System,
    link: MarkovChannel,
    objective: Objective,
    constraints: tuple[Constraint, ...] = (),
) -> Classification:
    """Classify a known-eavesdropper problem on a Markov link (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> ge = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.2], 0.5)
    >>> classify_link(s, ge, Objective.trace_tradeoff(0.7)).status
    'unbounded'
    """
    rec_margin, rec_rule = _stability(system, link, "receiver")
    eav_margin, eav_rule = _stability(system, link, "eavesdropper")
    if rec_margin >= 1.0 and objective.penalises("estimation_error"):
        return Classification(
            "diverges",
            f"the stability condition on the Markov link ({cite('stability_condition')} with "
            f"the failure kernel; Liu et al. 2022) fails: rho(A)^2 min rho(F) = "
            f"{rec_margin:.6g} >= 1, so every policy has infinite E[tr P]",
        )
    if eav_margin >= 1.0 and objective.penalises("eavesdropper_error"):
        return Classification(
            "diverges",
            f"rho(A)^2 min rho(F_e) = {eav_margin:.6g} >= 1 on the eavesdropper's link: every "
            "policy has infinite E[tr P_e], which the objective penalises",
        )
    unstable = system.is_unstable
    if not constraints and unstable and objective.rewards("estimation_error"):
        if not objective.penalises("eavesdropper_error"):
            return Classification(
                "unbounded",
                "unbounded below: the objective rewards estimation_error and A is unstable: "
                "never transmitting makes E[tr P] infinite while information, "
                "transmission_rate and energy are 0",
            )
        if eav_margin < 1.0:
            t = witness_threshold(system, link, "eavesdropper", eav_rule)
            if t is not None:
                return Classification(
                    "unbounded",
                    f"unbounded below: the objective rewards estimation_error and A is "
                    f"unstable: the policy 'transmit iff n_e >= {t}' keeps E[tr P_e] finite "
                    f"while E[tr P] is infinite ({cite('lambda_e_condition_infinite_horizon')} "
                    "with receiver and eavesdropper exchanged, on the Markov link)",
                )
    if not (unstable and rec_margin < 1.0 and objective.rewards("eavesdropper_error")):
        return Classification("optimal")
    if any(c.metric == "eavesdropper_error" and c.at_most is not None for c in constraints):
        return Classification("optimal")
    t = witness_threshold(system, link, "receiver", rec_rule)
    if t is None:
        return Classification("optimal")
    if constraints:
        others = [c for c in constraints if c.metric != "eavesdropper_error"]
        ev = evaluate_link_threshold(system, link, t, rec_rule)
        if all(c.holds(ev.metrics[c.metric], rtol=1e-9) for c in others):
            why = (
                f"the threshold policy t={t} meets every constraint and has E[tr P_e] = "
                "infinity (its exact evaluation)"
            )
        else:  # the family witness of secopt.plant.theory, "Unboundedness under budgets"
            always = evaluate_link_threshold(system, link, 0, rec_rule)
            if not all(c.holds(always.metrics[c.metric], rtol=-WITNESS_MARGIN) for c in others):
                return Classification("optimal")
            why = (
                f"'transmit always while n_e < M, and at threshold {t} once n_e >= M' has "
                "E[tr P_e] = infinity for every M and, for M large, meets every constraint, "
                "as 'always transmit' does with a margin"
            )
    else:
        why = f"the threshold policy t={t} keeps E[tr P] bounded while E[tr P_e] = infinity"
    return Classification(
        "unbounded",
        f"unbounded below: rho(A)^2 min rho(F) = {rec_margin:.6g} < 1 on the Markov link, and "
        f"{why} ({cite('infinite_horizon_unbounded_thm')})",
        t,
    )


def witness_levels(link: MarkovChannel) -> tuple[int, ...]:
    """The level rule of the receiver's witness policy (a minimiser of rho(F))."""
    return link.failure_radius("reception")[1]
