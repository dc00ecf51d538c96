r"""The scaled average-cost LP that every LP adapter solves: its primal and dual, the
scaling that keeps it sound, the states and coefficients it leaves out.

Primal (occupation measure :math:`x(s,\nu) \ge 0`, Puterman §8.8):

.. math::
    \min_x \sum_l c_l x_l \quad\text{s.t.}\quad
    \sum_\nu x(s',\nu) = \sum_l P(s'|l)\, x_l \;\; \forall s', \qquad
    \sum_l x_l = 1, \qquad \sum_l \sigma_k m_{k,l}\, x_l \le \sigma_k b_k \;\; (k = 1..K),

with :math:`\sigma_k = -1` for an ``at_least`` bound. Its dual is the value-function LP

.. math::
    \max_{g, h, \mu \ge 0}\; g - \sum_k \mu_k \sigma_k b_k \quad\text{s.t.}\quad
    g + h(s) - \sum_{s'} P(s'|l)\, h(s') \le c_l + \sum_k \mu_k \sigma_k m_{k,l} \;\; \forall l,

with :math:`h(s_0) = 0`; :math:`\mu_k` are the Lagrange multipliers of the metric
constraints and the primal :math:`x` is returned as the multipliers of the pair rows.

Numerical soundness
-------------------
Costs reach :math:`\rho(A)^{2N}` (1e47 at N = 200) while occupation masses fall like
:math:`(1-\lambda)^n`. The plain LP is therefore badly scaled in both spaces: cvxpy +
Clarabel returns ``optimal_inaccurate`` at N = 10 and fails at N >= 60. secopt solves
the dual in scaled variables. With the per-state magnitude :math:`w(s) \ge 1` of the
costs that matter (:meth:`secopt.mdp.core.MDP.magnitude`):

* unknowns :math:`h(s) = w(s)\,u(s)` (relative values grow like the costs), and
* each pair row is divided by :math:`w(s)\,\bar c` (:math:`\bar c` the largest scaled cost),

so the row of pair :math:`l` reads
:math:`g'/w(s) + u(s) - \sum_{s'} P(s'|l)\,\tfrac{w(s')}{w(s)}\,u(s') \le c_l / (w(s)\bar c)`:
all coefficients are ratios of neighbouring magnitudes (at most :math:`\rho(A)^2` on the
paper's example) and the multipliers of these rows are the cost-weighted masses
:math:`w(s)\,x_l`, i.e. each pair's contribution to the objective. Solving the dual (S + 1
unknowns, L rows) rather than the primal also halves the KKT system. States that no cycle
reaches carry zero occupation under every policy (:func:`stationary_support`) and are
removed; for the unknown eavesdropper that halves the LP.

Negligible coefficients
-----------------------
After scaling, a transmit row of a far-out state couples it to the reset states
:math:`(0, n_e+1)` with coefficient :math:`P\,w(0, n_e+1)/w(s)`, which is below 1e-40 at
:math:`n = 200` on the paper's example, and :math:`g` enters with :math:`1/w(s)`. Such
entries change the row by less than one rounding error of its other terms (the scaled
unknowns are all of order one), yet they are what ties every row of the grid to every
column of it and fills the KKT factors. Entries below ``drop_tol`` (machine epsilon,
:data:`DROP_TOL`) times the row's largest entry are therefore dropped, as LP presolvers
do (HiGHS treats entries below ``small_matrix_value`` = 1e-9 as zero). At N = 200 this
removes a quarter of the non-zeros and halves the factorization work (about 84 to 45
Mflop per iteration) with the same iterations and the same solution; the exact
evaluation and the crossover use the model as it is.

Adapters
--------
:func:`secopt.solvers.backends.adapters.solve_scaled_dual` builds the LP once per model (:func:`scaled_dual`: the matrix
does not depend on the costs or the bounds) and hands it to one adapter per route:
Clarabel directly (:mod:`secopt.solvers.backends.clarabel`, ``solver = "CLARABEL"``, the
default) and any other cvxpy solver through cvxpy (:mod:`secopt.solvers.backends.cvxpy_lp`). Each
reports the dual's status in cvxpy's words, which :data:`LP_STATUS` maps to the original
problem; anything but ``optimal`` is returned to the caller, which raises.
"""

from __future__ import annotations

import dataclasses
import weakref
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from secopt.mdp.core import MDP
from secopt.mdp.objective import BoundRow

__all__ = [
    "DROP_TOL",
    "LP_STATUS",
    "LPSolution",
    "RawLP",
    "ScaledDual",
    "scaled_dual",
    "stationary_support",
    "drop_negligible",
]

#: status of the *dual* LP, in cvxpy's words (every adapter reports these) -> meaning for
#: the original problem
LP_STATUS = {
    "optimal": "optimal",
    "unbounded": "infeasible",  # dual unbounded <=> primal (constraints) infeasible
    "infeasible": "unbounded",  # cannot happen for a finite MDP
    "optimal_inaccurate": "inaccurate",
    "unbounded_inaccurate": "infeasible_inaccurate",
    "infeasible_inaccurate": "unbounded_inaccurate",
    "user_limit": "iteration limit",
    "solver_error": "solver error",
}

#: entries of a scaled LP row below this fraction of the row's largest are dropped
DROP_TOL: float = float(np.finfo(float).eps)


@dataclasses.dataclass(frozen=True, eq=False)
class LPSolution:
    """The LP's answer in the model's units (``x`` is ``None`` unless ``status == "optimal"``).

    Attributes
    ----------
    status : str
        The status of the dual (:data:`LP_STATUS`).
    x : (L,) ndarray
        Occupation measure over pairs (clipped at zero).
    h : (S,) ndarray
        Relative values (zero outside the stationary support and at the reference).
    value : float
        Optimal value of the LP.
    mu : (K,) ndarray
        Multipliers of the bound rows (clipped at zero).
    stats : dict
        Solver name, times, iterations, LP size, dropped coefficients.
    """

    status: str
    x: np.ndarray | None
    h: np.ndarray | None
    value: float
    mu: np.ndarray
    stats: dict


def stationary_support(model: MDP) -> np.ndarray:
    """States that can carry stationary mass under some policy (bool mask).

    A state that no cycle of the transition graph reaches is visited at most finitely
    often under every policy (e.g. the unknown model's short-history beliefs, whose start
    state has no predecessor), so every occupation measure vanishes on it. Such states are
    peeled off layer by layer (repeatedly removing states without predecessors).
    """
    S = model.n_states
    G = model.P_states.copy()  # state -> state: the moves some action allows (cached)
    G.data[:] = 1.0
    alive = np.ones(S, dtype=bool)
    indeg = np.asarray(G.sum(axis=0)).ravel()
    while True:
        src = alive & (indeg <= 0.5)
        if not src.any():
            return alive
        alive &= ~src
        indeg = indeg - G.T @ src.astype(float)


def drop_negligible(A: sp.csr_array, drop_tol: float) -> tuple[sp.csr_array, int]:
    """Zero the entries of each row below ``drop_tol`` times the row's largest entry.

    Examples
    --------
    >>> A, n = drop_negligible(sp.csr_array([[1.0, 1e-20], [2.0, 3.0]]), 1e-16)
    >>> A.toarray().tolist(), n
    ([[1.0, 0.0], [2.0, 3.0]], 1)
    """
    if drop_tol <= 0.0 or A.nnz == 0:
        return A, 0
    absA = abs(A)
    rowmax = absA.max(axis=1).toarray().ravel()
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    small = absA.data < drop_tol * rowmax[rows]
    n_small = int(small.sum())
    if n_small:
        A = A.copy()
        A.data[small] = 0.0
        A.eliminate_zeros()
    return A, n_small


@dataclasses.dataclass(eq=False)
class ScaledDual:
    """The scaled dual of one model, weight and set of bound rows (module docstring):
    maximise :math:`g - b^T \\mu` over :math:`z = (u, g, \\mu)` subject to
    ``A @ z <= rhs`` (one row per pair of the stationary support) and :math:`\\mu \\ge 0`;
    the costs (``rhs``) and bounds (``b``) change per solve, ``A`` does not.

    Attributes
    ----------
    A : (m, nu + 1 + K) csr_array
        The pair rows ``[G, 1/w, -M]``, negligible coefficients dropped.
    support, keep : (S,) bool ndarray
        The stationary support; its states other than the reference (the unknowns ``u``).
    pair_ok : (L,) bool ndarray
        The pairs of the support (the rows).
    ws : (m,) ndarray
        The rows' magnitudes :math:`w(s)`.
    nu, K, n_dropped : int
        Number of ``u`` unknowns, of bound rows, of dropped coefficients.
    compiled : dict
        Each adapter's own compiled form of the LP, by adapter name.
    """

    A: sp.csr_array
    support: np.ndarray
    keep: np.ndarray
    pair_ok: np.ndarray
    ws: np.ndarray
    nu: int
    K: int
    n_dropped: int
    compiled: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True, eq=False)
class RawLP:
    """An adapter's answer: ``status`` (:data:`LP_STATUS`), the unknowns ``z``, the
    multipliers ``y`` of the pair rows, the LP's value, the solver's own time and
    iterations (``z`` and ``y`` are ``None`` without a solution)."""

    status: str
    z: np.ndarray | None
    y: np.ndarray | None
    value: float
    solve_time: float | None
    iterations: int


#: scaled duals per model (dropped with the model), at most :data:`DUALS_PER_MODEL` each
_DUALS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
DUALS_PER_MODEL = 4


def scaled_dual(
    model: MDP, rows: Sequence[BoundRow], weight: np.ndarray, drop_tol: float = DROP_TOL
) -> ScaledDual:
    """The scaled dual of ``model`` (module docstring), built once per model, bounded
    metrics, weight and ``drop_tol``, so that a new objective or budget reuses it and the
    adapters' compiled forms."""
    key = (tuple((r.metric, r.sign) for r in rows), weight.tobytes(), float(drop_tol))
    per_model = _DUALS.setdefault(model, {})
    if key in per_model:
        return per_model[key]
    S, L = model.n_states, model.n_pairs
    support = stationary_support(model)
    ref = model.start if support[model.start] else int(np.flatnonzero(support)[0])
    pair_ok = support[model.state_of]
    ws_all = weight[model.state_of]
    E = sp.csr_array((np.ones(L), (np.arange(L), model.state_of)), shape=(L, S))
    G = sp.diags_array(1.0 / ws_all) @ (E - model.P) @ sp.diags_array(weight)
    keep = support & (np.arange(S) != ref)
    G = sp.csc_array(sp.csr_array(G)[pair_ok])[:, keep]
    ws = ws_all[pair_ok]
    # one matrix [G, 1/w, -M] for the unknowns z = (u, g, mu)
    blocks = [G, sp.csc_array((1.0 / ws)[:, None])]
    if rows:
        Mk = np.column_stack([r.sign * model.metrics[r.metric][pair_ok] / ws for r in rows])
        blocks.append(sp.csc_array(-Mk))
    A, n_dropped = drop_negligible(sp.csr_array(sp.hstack(blocks)), drop_tol)
    dual = ScaledDual(A, support, keep, pair_ok, ws, int(keep.sum()), len(rows), n_dropped)
    if len(per_model) >= DUALS_PER_MODEL:
        per_model.pop(next(iter(per_model)))
    per_model[key] = dual
    return dual
