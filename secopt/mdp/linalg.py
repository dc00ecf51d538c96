"""Sparse solves for the chains of counter models (stationary laws, biases, passage sums).

The matrices solved here are diagonally scaled non-singular M-matrices ``I - D P D^{-1}``
(``P`` substochastic or stochastic with one row replaced). Elimination without pivoting
is stable for them, and the ordering decides the fill: reset targets such as ``(0, n_e)``
have a predecessor in every row of the grid, so eliminating them first fills the factors
(COLAMD: 7.5e7 non-zeros at N = 200). Ordering these "hub" states last, with the rest in
index order, leaves an almost triangular factor (4e5 non-zeros).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["solve_m_matrix"]

#: a state with more than this many non-zeros in its row and column is a hub
HUB_DEGREE = 16


def solve_m_matrix(M: sp.sparray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``M y = rhs`` for a scaled M-matrix ``M`` by sparse LU, hub states last.

    ``rhs`` may be ``(m,)`` or ``(m, k)`` (several right-hand sides, one factorisation).

    Examples
    --------
    >>> M = sp.csr_array([[1.0, -0.5], [0.0, 1.0]])
    >>> solve_m_matrix(M, np.array([1.0, 2.0])).tolist()
    [2.0, 2.0]
    """
    M = sp.csr_array(M)
    m = M.shape[0]
    degree = np.diff(M.indptr) + np.diff(sp.csc_array(M).indptr)
    order = np.lexsort((np.arange(m), degree > HUB_DEGREE))
    Mp = sp.csc_array(M[order][:, order])
    lu = spla.splu(Mp, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    rhs = np.asarray(rhs)
    y = np.empty(rhs.shape, dtype=np.result_type(rhs.dtype, float))
    y[order] = lu.solve(rhs[order])
    return y
