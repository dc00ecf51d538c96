r"""Exact evaluation of a stationary policy on a finite model.

For a stationary (possibly randomized) policy :math:`\pi(\nu|s)` the state chain has
matrix :math:`P_\pi`. Started at ``model.start`` its Cesàro-limit distribution is

.. math:: \bar p = \sum_k a_k\, p_k,

where :math:`p_k` is the stationary distribution of the :math:`k`-th closed (recurrent)
class reachable from the start and :math:`a_k` the probability of absorption in it. Every
long-run metric is then :math:`\bar m = \sum_s \bar p(s) \sum_\nu \pi(\nu|s) m(s,\nu)`.

The law of each closed class is solved in cost-weighted masses by a sparse LU, or by GTH
state reduction where the class is nearly decomposable (:mod:`secopt.mdp.stationary`).

Averages over the first steps
-----------------------------
A run of :math:`K` steps from the start averages the costs at steps :math:`0..K-1`;
its expectation, :func:`transient_average`, is
:math:`\frac1K \sum_{k<K} p_0 P_\pi^k\, c_\pi`, by :math:`K` sparse products. It
differs from the long-run value by the transient (a Monte Carlo run of few steps
estimates this, not :math:`\bar m`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.tolerances import POLICY_ATOL
from secopt.mdp.core import MDP
from secopt.mdp.dense import closed_classes
from secopt.mdp.gth import CAREFUL_TIME, gth_solve
from secopt.mdp.objective import Objective
from secopt.mdp.stationary import stationary_distribution

__all__ = [
    "Evaluation",
    "evaluate_policy",
    "law_evaluation",
    "transient_average",
    "check_policy",
    "check_weight",
    "recurrent_classes",
    "reachable",
    "graph",
]


@dataclasses.dataclass(frozen=True, eq=False)
class Evaluation:
    """Long-run behaviour of a stationary policy started at ``model.start``.

    Attributes
    ----------
    distribution : (S,) ndarray
        Long-run state distribution (Cesàro limit from the start state).
    metrics : dict
        Long-run average of each metric.
    recurrent_classes : list of ndarray
        Closed classes reachable from the start.
    absorption : ndarray
        Probability of ending in each class.
    closed_classes : int, optional
        The number of closed classes of the chain in all, where the evaluation counted
        them (:func:`law_evaluation`); ``None`` where only those the start reaches were
        found.
    """

    distribution: np.ndarray
    metrics: dict
    recurrent_classes: list
    absorption: np.ndarray
    closed_classes: int | None = None

    def value(self, objective: Objective) -> float:
        """Long-run average of ``objective``."""
        return objective.value(self.metrics)

    @property
    def unichain(self) -> bool:
        return len(self.recurrent_classes) == 1


def graph(P) -> sp.csr_array:
    """``P`` as CSR with 32-bit indices, which scipy.sparse.csgraph needs before scipy 1.13
    ("Buffer dtype mismatch, expected 'const int' but got 'long'" on 64-bit indices)."""
    G = P if isinstance(P, sp.csr_array) else sp.csr_array(P)
    if G.indices.dtype != np.int32 and G.nnz < 2**31 and G.shape[0] < 2**31:
        G = sp.csr_array(
            (G.data, G.indices.astype(np.int32), G.indptr.astype(np.int32)), shape=G.shape
        )
    return G


def recurrent_classes(P: sp.sparray, start=None) -> list[np.ndarray]:
    """Closed communicating classes of the chain ``P`` (optionally: reachable from ``start``,
    one state or an array of states).

    Uses strongly connected components (``scipy.sparse.csgraph``); a component is closed
    when no transition leaves it. A dense ``P`` (a small model's) is read by its
    reachability matrix (:func:`secopt.mdp.dense.closed_classes`).
    """
    if isinstance(P, np.ndarray):
        return closed_classes(P, start)
    P = P if isinstance(P, sp.csr_array) else sp.csr_array(P)
    if P.nnz and not (P.data != 0).all():
        P = P.copy()  # the caller's matrix keeps its stored zeros
        P.eliminate_zeros()
    P = graph(P)
    n_comp, label = csg.connected_components(P, directed=True, connection="strong")
    if n_comp == 1:  # every state reaches every other: one closed class, reached from all
        return [np.arange(P.shape[0])]
    row = np.repeat(np.arange(P.shape[0]), np.diff(P.indptr))
    leaving = np.zeros(n_comp, dtype=bool)
    cross = label[row] != label[P.indices]
    leaving[label[row[cross]]] = True
    closed = ~leaving
    if start is not None:
        reach = reachable(P, start)
        ok = np.zeros(n_comp, dtype=bool)
        ok[np.unique(label[reach])] = True
        closed &= ok
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n_comp + 1))
    return [order[bounds[k] : bounds[k + 1]] for k in np.flatnonzero(closed)]


def reachable(P: sp.sparray, start) -> np.ndarray:
    """States reachable from ``start`` (one state, or an array of states) in the graph ``P``.

    Several starts are joined by a virtual root with an edge to each (one breadth-first
    search, no loop over the starts).
    """
    starts = np.atleast_1d(np.asarray(start, dtype=np.int64))
    if starts.size == 1:
        return csg.breadth_first_order(
            graph(P), int(starts[0]), directed=True, return_predecessors=False
        )
    S = P.shape[0]
    root = sp.csr_array(
        (np.ones(starts.size), (np.full(starts.size, S), starts)), shape=(S + 1, S + 1)
    )
    G = sp.csr_array(sp.block_diag([P, sp.csr_array((1, 1))])) + root
    order = csg.breadth_first_order(graph(G), S, directed=True, return_predecessors=False)
    return order[order < S]


def check_policy(model: MDP, policy, name: str = "policy") -> np.ndarray:
    """A valid ``(S, n_actions)`` stationary policy for ``model`` (a clean copy).

    For a two-action model a vector of transmit probabilities (shape ``(S,)``) is
    accepted too. Rows must be probability vectors over admissible actions.
    """
    try:
        pol = np.array(policy, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be an array of action probabilities, found {validate.describe(policy)}"
        ) from None
    S, A = model.n_states, model.n_actions
    if pol.ndim == 1 and A == 2 and pol.shape == (S,):
        pol = np.column_stack([1.0 - pol, pol])
    if pol.shape != (S, A):
        extra = f" or ({S},) transmit probabilities" if A == 2 else ""
        raise InputError(f"{name} must have shape ({S}, {A}){extra}, found {pol.shape}")
    if not np.all(np.isfinite(pol)) or pol.min() < -POLICY_ATOL or pol.max() > 1 + POLICY_ATOL:
        raise InputError(f"{name} must hold probabilities in [0, 1]")
    pidx = model.pair_index()
    if np.any(pol[pidx < 0] > 0):
        raise InputError(f"{name} puts probability on an inadmissible action")
    dev = np.abs(pol.sum(axis=1) - 1.0)
    if dev.max() > POLICY_ATOL:
        s = int(np.argmax(dev))
        raise InputError(f"{name} rows must sum to 1, found {pol[s].sum()!r} in state {s}")
    return np.clip(pol, 0.0, 1.0)


def check_weight(model: MDP, weight, name: str = "weight") -> np.ndarray:
    """Per-state scaling magnitudes: finite, positive, shape ``(S,)``."""
    try:
        w = np.asarray(weight, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be an array of numbers, found {validate.describe(weight)}"
        ) from None
    if w.shape != (model.n_states,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise InputError(
            f"{name} must be a finite positive array of shape ({model.n_states},), found "
            f"shape {w.shape}"
        )
    return w


def evaluate_policy(
    model: MDP, policy, objective: Objective | None = None, *, weight: np.ndarray | None = None
) -> Evaluation:
    """Exact long-run metrics of a stationary policy on ``model``.

    Parameters
    ----------
    model : MDP
    policy : (S, n_actions) array_like
        Action probabilities per state. For two actions a transmit-probability vector
        of shape ``(S,)`` is accepted too.
    objective : Objective, optional
        Used only to choose the scaling magnitudes (defaults to all metrics).
    weight : (S,) array, optional
        Precomputed magnitudes (:meth:`secopt.mdp.core.MDP.magnitude`), e.g. inside a loop.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), N=30)
    >>> ev = evaluate_policy(m, np.ones(m.n_states))       # always transmit
    >>> round(ev.metrics["transmission_rate"], 12)
    1.0
    """
    validate.instance(model, "model", MDP)
    pol = check_policy(model, policy)
    if objective is None:
        objective = Objective({m: 1.0 for m in model.metrics})
    validate.instance(objective, "objective", Objective)
    w = model.magnitude(objective) if weight is None else check_weight(model, weight)
    Ppi = model.policy_matrix(pol)
    support = model.start if model.initial is None else np.flatnonzero(model.initial > 0)
    classes = recurrent_classes(Ppi, support)
    dist = np.zeros(model.n_states)
    if len(classes) == 1:
        absorption = np.ones(1)
    else:
        absorption = _absorption(Ppi, classes, model.start_distribution)
    for a_k, cls in zip(absorption, classes, strict=True):
        if a_k > 0:
            dist[cls] += a_k * stationary_distribution(Ppi, cls, w, model.lu_ordering)
    metrics = {m: float(dist @ model.policy_average(pol, v)) for m, v in model.metrics.items()}
    return Evaluation(
        distribution=dist,
        metrics=metrics,
        recurrent_classes=classes,
        absorption=absorption,
    )


def law_evaluation(model: MDP, policy: np.ndarray, law: np.ndarray, cls: np.ndarray) -> Evaluation:
    """The :class:`Evaluation` of a ``policy`` whose chain has one closed class in all,
    ``cls``, with stationary law ``law`` (zero outside it): what :func:`evaluate_policy`
    computes, from a law already solved (policy iteration's unichain step,
    :func:`secopt.mdp.bias.unichain_step`, factors the system once for law and bias).
    ``policy`` is taken as checked.

    Examples
    --------
    >>> m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    >>> ev = law_evaluation(m, np.ones((2, 1)), np.array([2 / 7, 5 / 7]), np.arange(2))
    >>> round(ev.metrics["c"], 12), ev.closed_classes
    (0.285714285714, 1)
    """
    metrics = {m: float(law @ model.policy_average(policy, v)) for m, v in model.metrics.items()}
    return Evaluation(law, metrics, [cls], np.ones(1), closed_classes=1)


def _absorption(P: sp.sparray, classes: list[np.ndarray], p0: np.ndarray) -> np.ndarray:
    r"""Probability that the chain started with law ``p0`` ends in each closed class: the mass
    already in a class plus :math:`p_0(T)\, (I - P_{TT})^{-1} P_{T,C_k} 1` from the
    transient states ``T`` reachable from the start; by subtraction-free elimination
    (:mod:`secopt.mdp.gth`) where the expected time to absorption exceeds
    :data:`~secopt.mdp.gth.CAREFUL_TIME`."""
    P = sp.csr_array(P)
    S, K = P.shape[0], len(classes)
    in_class = -np.ones(S, dtype=np.int64)
    for k, c in enumerate(classes):
        in_class[c] = k
    member = in_class >= 0
    a = np.bincount(in_class[member], weights=p0[member], minlength=K)
    on = np.zeros(S, dtype=bool)
    on[reachable(P, np.flatnonzero(p0 > 0))] = True
    T = np.flatnonzero(on & ~member)
    if T.size and p0[T].sum() > 0:
        onehot = sp.csr_array(
            (np.ones(member.sum()), (np.flatnonzero(member), in_class[member])), shape=(S, K)
        )
        PT = P[T]
        rhs = np.column_stack([(PT @ onehot).toarray(), np.ones(T.size)])
        A = sp.csc_array(sp.eye_array(T.size) - PT[:, T])
        X = np.asarray(spla.spsolve(A, rhs)).reshape(T.size, K + 1)
        times = X[:, K]  # expected steps to absorption: past CAREFUL_TIME the LU lost digits
        if not (np.all(np.isfinite(times)) and times.min() >= 0 and times.max() <= CAREFUL_TIME):
            exits = np.asarray(PT[:, np.flatnonzero(member)].sum(axis=1)).ravel()
            careful = gth_solve(PT[:, T], exits, rhs[:, :K])
            if careful is not None:
                X[:, :K] = careful
        a += p0[T] @ X[:, :K]
    a = np.clip(a, 0.0, 1.0)
    return a / max(a.sum(), 1e-300)


#: state-steps (states x steps) a transient average runs at most (about a second)
MAX_TRANSIENT_WORK = 10**8


def transient_average(model: MDP, policy, steps: int) -> dict[str, float]:
    """Each metric's expected average over steps ``0..steps-1`` from the start (module
    docstring, "Averages over the first steps").

    Examples
    --------
    Two states that swap every step, cost 1 in state 1: the average over 3 steps from
    state 0 is (0 + 1 + 0)/3.

    >>> m = MDP.from_arrays([[[0.0, 1.0], [1.0, 0.0]]], {"cost": [[0.0], [1.0]]})
    >>> round(transient_average(m, np.ones((2, 1)), 3)["cost"], 12)
    0.333333333333
    """
    policy = check_policy(model, policy)
    K = validate.integer(steps, "steps", minimum=1)
    if K * model.n_states > MAX_TRANSIENT_WORK:
        raise InputError(
            f"steps x states must be at most {MAX_TRANSIENT_WORK:.0e} for a transient "
            f"average, found {K:,} x {model.n_states:,}"
        )
    weights = policy[model.state_of, model.action_of]
    per_state = np.stack(
        [np.bincount(model.state_of, weights * v, model.n_states) for v in model.metrics.values()],
        axis=1,
    )
    PT = sp.csr_array(model.policy_matrix(policy).T)
    p, total = model.start_distribution.astype(float), np.zeros(per_state.shape[1])
    for _ in range(K):
        total += p @ per_state
        p = PT @ p
    return {name: float(t / K) for name, t in zip(model.metrics, total, strict=True)}
