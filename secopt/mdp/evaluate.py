r"""Exact evaluation of a stationary policy on a finite model.

For a stationary (possibly randomized) policy :math:`\pi(\nu|s)` the state chain has
matrix :math:`P_\pi`. Started at ``model.start`` its Cesàro-limit distribution is

.. math:: \bar p = \sum_k a_k\, p_k,

where :math:`p_k` is the stationary distribution of the :math:`k`-th closed (recurrent)
class reachable from the start and :math:`a_k` the probability of absorption in it. Every
long-run metric is then :math:`\bar m = \sum_s \bar p(s) \sum_\nu \pi(\nu|s) m(s,\nu)`.

Scaled stationary equations
---------------------------
Costs grow like :math:`\rho(A)^{2n}` while masses fall like :math:`(1-\lambda)^n`, so an
unscaled solve of :math:`p = p P_\pi` loses the tail (absolute errors of 1e-16 in a mass
multiply costs of 1e40). With the per-state magnitude :math:`w(s) \ge 1` of
:meth:`secopt.mdp.core.MDP.magnitude` we solve for the cost-weighted masses
:math:`y(s) = w(s)\,p(s)`:

.. math:: y(s') - \sum_s \frac{w(s')}{w(s)}\,P_\pi(s, s')\, y(s) = 0, \qquad \sum_s y(s)/w(s) = 1,

whose entries stay moderate (ratios of neighbouring magnitudes), so a backward-stable
sparse LU gives each cost contribution :math:`c(s)p(s)` to full relative precision.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from secopt.base.errors import InputError, SolverError
from secopt.mdp.core import MDP
from secopt.plant.objective import METRICS, Objective

__all__ = [
    "Evaluation",
    "evaluate_policy",
    "recurrent_classes",
    "stationary_distribution",
    "chain_structure",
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
    boundary_mass : float
        Long-run mass of the truncation boundary.
    """

    distribution: np.ndarray
    metrics: dict
    recurrent_classes: list
    absorption: np.ndarray
    boundary_mass: float

    def value(self, objective: Objective) -> float:
        """Long-run average of ``objective``."""
        return float(sum(w * self.metrics[m] for m, w in objective.weights.items()))

    @property
    def unichain(self) -> bool:
        return len(self.recurrent_classes) == 1


def recurrent_classes(P: sp.sparray, start: int | None = None) -> list[np.ndarray]:
    """Closed communicating classes of the chain ``P`` (optionally: reachable from ``start``).

    Uses strongly connected components (``scipy.sparse.csgraph``); a component is closed
    when no transition leaves it.
    """
    P = sp.csr_array(P)
    P.eliminate_zeros()
    n_comp, label = csg.connected_components(P, directed=True, connection="strong")
    coo = P.tocoo()
    leaving = np.zeros(n_comp, dtype=bool)
    cross = label[coo.row] != label[coo.col]
    leaving[label[coo.row[cross]]] = True
    closed = ~leaving
    if start is not None:
        reach = csg.breadth_first_order(P, start, directed=True, return_predecessors=False)
        ok = np.zeros(n_comp, dtype=bool)
        ok[np.unique(label[reach])] = True
        closed &= ok
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n_comp + 1))
    return [order[bounds[k] : bounds[k + 1]] for k in np.flatnonzero(closed)]


def stationary_distribution(
    P: sp.sparray, cls: np.ndarray, weight: np.ndarray | None = None
) -> np.ndarray:
    """Stationary distribution of ``P`` restricted to the closed class ``cls``.

    Parameters
    ----------
    P : (S, S) sparse
        Row-stochastic matrix.
    cls : int array
        States of one closed class.
    weight : (S,) array, optional
        Per-state magnitudes ``w >= 1`` for the scaled solve (module docstring).

    Returns
    -------
    (len(cls),) ndarray
        Probabilities summing to one.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> P = sp.csr_array([[0.5, 0.5], [0.2, 0.8]])
    >>> stationary_distribution(P, np.array([0, 1])).round(6).tolist()
    [0.285714, 0.714286]
    """
    cls = np.asarray(cls)
    m = cls.size
    if m == 1:
        return np.ones(1)
    w = np.ones(m) if weight is None else np.asarray(weight, dtype=float)[cls]
    Pc = sp.csr_array(P)[cls][:, cls]
    # M = I - D Pc^T D^{-1}; one (redundant) equation is replaced by y(r) = 1, which
    # keeps M sparse (a dense normalisation row would fill the LU factors).
    r = int(np.argmin(w))
    keep = np.ones(m)
    keep[r] = 0.0
    K = sp.diags_array(keep)
    M = sp.eye_array(m) - K @ sp.diags_array(w) @ Pc.T @ sp.diags_array(1.0 / w)
    y = _solve_hub_last(sp.csr_array(M), r)
    if not np.all(np.isfinite(y)):
        raise SolverError("stationary distribution: singular system (class not closed?)")
    p = y / w
    neg = p.min()
    if neg < -1e-10:
        raise SolverError(f"stationary distribution has negative mass {neg:.3g}")
    p = np.clip(p, 0.0, None)
    return p / p.sum()


def _solve_hub_last(M: sp.csr_array, r: int, rhs: np.ndarray | None = None) -> np.ndarray:
    """Solve ``M y = rhs`` (default ``e_r``) by sparse LU with "hub" states (many predecessors) last.

    Reset targets such as ``(0, n_e)`` have a predecessor in every row of the grid;
    eliminating them first fills the factors (COLAMD: 7.5e7 non-zeros at N = 200).
    Ordering them last, with the rest in index order, leaves an almost triangular
    factor (4e5 non-zeros). ``M`` is a diagonally scaled non-singular M-matrix, for
    which elimination without pivoting is stable, so pivoting is switched off.
    """
    m = M.shape[0]
    degree = np.diff(M.indptr) + np.diff(sp.csc_array(M).indptr)
    order = np.lexsort((np.arange(m), degree > 16))
    Mp = sp.csc_array(M[order][:, order])
    lu = spla.splu(Mp, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    if rhs is None:
        rhs = np.zeros(m)
        rhs[r] = 1.0
    y = np.empty(m)
    y[order] = lu.solve(rhs[order])
    return y


def _check_policy(model: MDP, policy) -> np.ndarray:
    pol = np.asarray(policy, dtype=float)
    shape = (model.n_states, model.n_actions)
    if pol.shape != shape:
        raise InputError(f"policy must have shape {shape}, found {pol.shape}")
    if not np.all(np.isfinite(pol)) or pol.min() < -1e-12:
        raise InputError("policy must have finite non-negative probabilities")
    pidx = model.pair_index()
    if np.any(pol[pidx < 0] > 0):
        raise InputError("policy puts probability on an inadmissible action")
    if np.max(np.abs(pol.sum(axis=1) - 1.0)) > 1e-9:
        raise InputError("policy rows must sum to 1")
    return np.clip(pol, 0.0, None)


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
    pol = np.asarray(policy, dtype=float)
    if pol.ndim == 1 and model.n_actions == 2:
        pol = np.column_stack([1.0 - pol, pol])
    pol = _check_policy(model, pol)
    if objective is None:
        objective = Objective({m: 1.0 for m in METRICS})
    w = model.magnitude(objective) if weight is None else weight
    Ppi = model.policy_matrix(pol)
    classes = recurrent_classes(Ppi, model.start)
    dist = np.zeros(model.n_states)
    if len(classes) == 1:
        absorption = np.ones(1)
    else:
        absorption = _absorption(Ppi, classes, model.start)
    for a_k, cls in zip(absorption, classes, strict=True):
        if a_k > 0:
            dist[cls] += a_k * stationary_distribution(Ppi, cls, w)
    metrics = {m: float(dist @ model.policy_average(pol, model.metrics[m])) for m in METRICS}
    return Evaluation(
        distribution=dist,
        metrics=metrics,
        recurrent_classes=classes,
        absorption=absorption,
        boundary_mass=float(dist @ np.asarray(model.boundary, dtype=float)),
    )


def _absorption(P: sp.sparray, classes: list[np.ndarray], start: int) -> np.ndarray:
    """Probability that the chain from ``start`` ends in each closed class."""
    S = P.shape[0]
    in_class = -np.ones(S, dtype=np.int64)
    for k, c in enumerate(classes):
        in_class[c] = k
    if in_class[start] >= 0:
        a = np.zeros(len(classes))
        a[in_class[start]] = 1.0
        return a
    reach = csg.breadth_first_order(P, start, directed=True, return_predecessors=False)
    T = np.array(sorted(s for s in reach if in_class[s] < 0))
    P = sp.csr_array(P)
    PTT = P[T][:, T]
    B = np.column_stack([np.asarray(P[T][:, c].sum(axis=1)).ravel() for c in classes])
    A = sp.csc_array(sp.eye_array(T.size) - PTT)
    X = spla.spsolve(A, B)
    X = X.reshape(T.size, len(classes))
    row = X[np.searchsorted(T, start)]
    return np.clip(row, 0.0, 1.0) / max(row.sum(), 1e-300)


def chain_structure(model: MDP, policy) -> dict:
    """Graph structure of the chain of ``policy`` from the start state (networkx).

    Returns the number of reachable states, the recurrent (closed) classes with their
    sizes and periods, and the number of transient states. This is an independent
    diagnostic beside :func:`recurrent_classes` (scipy's strongly connected components,
    used on the hot path because it is faster); a period above 1 is why RVI uses the
    aperiodicity transform.
    """
    import networkx as nx

    pol = np.asarray(policy, dtype=float)
    if pol.ndim == 1 and model.n_actions == 2:
        pol = np.column_stack([1.0 - pol, pol])
    Ppi = model.policy_matrix(_check_policy(model, pol))
    G = nx.from_scipy_sparse_array(Ppi, create_using=nx.DiGraph)
    reach = nx.descendants(G, model.start) | {model.start}
    H = G.subgraph(reach)
    classes = [sorted(c) for c in nx.attracting_components(H)]
    periods = [1 if nx.is_aperiodic(H.subgraph(c)) else _period(H.subgraph(c)) for c in classes]
    return {
        "reachable": len(reach),
        "recurrent_classes": len(classes),
        "class_sizes": [len(c) for c in classes],
        "periods": periods,
        "transient": len(reach) - sum(len(c) for c in classes),
    }


def _period(G) -> int:
    """Period of a strongly connected digraph (gcd of level differences along edges)."""
    import math

    import networkx as nx

    root = next(iter(G.nodes))
    level = nx.single_source_shortest_path_length(G, root)
    g = 0
    for u, v in G.edges:
        g = math.gcd(g, level[u] + 1 - level[v])
    return abs(g) or 1
