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
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from secopt.mdp.core import MDP

__all__ = ["DROP_TOL", "LPSolution", "stationary_support", "drop_negligible"]

#: entries of a scaled LP row below this fraction of the row's largest are dropped
DROP_TOL: float = float(np.finfo(float).eps)


@dataclasses.dataclass(frozen=True, eq=False)
class LPSolution:
    """The LP's answer in the model's units (``x`` is ``None`` unless ``status == "optimal"``).

    Attributes
    ----------
    status : str
        cvxpy's status of the dual.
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
    A = sp.csr_array((np.ones(model.P.nnz), model.P.indices, model.P.indptr), shape=model.P.shape)
    E = sp.csr_array(
        (np.ones(model.n_pairs), (model.state_of, np.arange(model.n_pairs))),
        shape=(S, model.n_pairs),
    )
    G = sp.csr_array(E @ A)  # state -> state support graph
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
