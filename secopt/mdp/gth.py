r"""Solves of :math:`(I - Q)\,x = b` without subtraction: GTH elimination with exits.

Why
    Let :math:`Q` be substochastic (a chain restricted to states it leaves, or with one
    reference state removed) and :math:`e = 1 - Q\mathbf 1 \ge 0` the probability of
    leaving in one step. Where leaving is rare (a queue that drifts away from its exit
    through 30 states, a state left with probability 1e-15) the expected time to leave,
    :math:`t = (I - Q)^{-1}\mathbf 1`, reaches 1e18 and more, and an LU of :math:`I - Q`
    computes its pivots as :math:`1 - (\ldots)`, losing every digit: the solution of
    ``splu`` can be off by its own size, even in sign (a bias of 6e18 where it is
    -2e18), and policy iteration on such values never ends.

How
    Write :math:`M = I - Q = \mathrm{diag}(e + N\mathbf 1) - N` with :math:`N \ge 0` the
    off-diagonal part of :math:`Q` (the diagonal of :math:`Q` is never used: it would be
    subtracted from one). Gaussian elimination of pivot :math:`k` keeps this form
    (Grassmann, Taksar and Heyman 1985; O'Cinneide 1993 for its entrywise accuracy):

    .. math:: d_k = e_k + \sum_{j > k} N_{kj}, \qquad
              N_{ij} \mathrel{+}= \frac{N_{ik}}{d_k} N_{kj}, \qquad
              e_i \mathrel{+}= \frac{N_{ik}}{d_k} e_k \qquad (i, j > k,\ i \ne j),

    so every pivot is a sum of non-negative numbers, computed to a few ulps however small
    it is. The solve is :math:`y_i = b_i + \sum_{k<i} (N_{ik}/d_k)\, y_k` forward and
    :math:`x_k = (y_k + \sum_{j>k} N_{kj} x_j)/d_k` backward: for :math:`b \ge 0` only
    additions of non-negative terms, hence every entry of :math:`x` to relative accuracy
    of a few :math:`n u`. A right-hand side of both signs is split,
    :math:`x = M^{-1}b^+ - M^{-1}b^-`, each part entrywise accurate.

Cost
    The states are ordered by reverse Cuthill-McKee, and the elimination runs on the
    band of that order (the fill of an LU without pivoting stays in the band): about
    :math:`n\,b_l b_u` operations. A narrow band (:data:`SCALAR_BAND`) is eliminated by a
    loop over Python floats, a wide one by one vectorised step per state: a birth-death
    queue (bandwidth 1) costs about 0.6 µs a state (18 µs vectorised, numpy's fixed cost
    per call), a dense block of 500 states about 0.1 s.
    :func:`gth_solve` refuses (returns ``None``) past :data:`GTH_SOLVE_MAX_WORK`, and the
    caller keeps its LU. Callers use it only where the LU is known to lose digits (a
    hitting time past :data:`CAREFUL_TIME`), so fast-mixing models never pay for it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee

__all__ = ["gth_solve", "gth_factor", "gth_law", "GTH_SOLVE_MAX_WORK", "CAREFUL_TIME"]

#: the most band operations (states x lower x upper bandwidth) :func:`gth_solve` takes on
#: (a few seconds); past it the caller's LU stands
GTH_SOLVE_MAX_WORK = 5 * 10**8
#: an expected time to leave (or to reach the reference) past this many steps makes an
#: LU's pivots lose more than ``CAREFUL_TIME * u`` (about 1e-10) of relative accuracy:
#: the solve is then done by :func:`gth_solve`
CAREFUL_TIME = 1e5
#: up to this many states the elimination runs on the dense matrix and the triangular
#: solves substitute row by row on the dense factors (the same additions of non-negative
#: terms, without the sparse factors' construction, which costs more at this size)
DENSE_TRIANGLES = 200


def gth_solve(Q: sp.sparray, exits: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    r"""Solve :math:`(I - Q)\,x = b` to entrywise accuracy (module docstring).

    Parameters
    ----------
    Q : (n, n) sparse, non-negative
        Substochastic; its diagonal is ignored (the self-loops are what is not left).
    exits : (n,) array, non-negative
        Each row's probability of leaving, :math:`1 - \sum_j Q_{ij}`, computed from the
        data as a sum (never as a difference from one).
    rhs : (n,) or (n, m) array

    Returns
    -------
    ndarray or None
        ``x`` of ``rhs``'s shape; ``None`` when the band is past
        :data:`GTH_SOLVE_MAX_WORK` (the caller keeps its own solve). A pivot of zero (a
        closed set that is never left, or a time to leave past the floating-point range)
        gives ``inf`` everywhere, which the caller checks.

    Examples
    --------
    A state left with probability 1e-17 towards the exit, else back and forth with a
    neighbour: the expected time to leave is exactly 1 + 2e17 from the first state.

    >>> eps = 1e-17
    >>> Q = sp.csr_array([[0.0, 1.0 - eps], [1.0, 0.0]])
    >>> t = gth_solve(Q, np.array([eps, 0.0]), np.ones(2))
    >>> [float(v / (2 / eps)) for v in t]  # relative to the exact times, to rounding
    [1.0, 1.0]
    """
    solve = gth_factor(Q, exits)
    return None if solve is None else solve(rhs)


def gth_factor(Q: sp.sparray, exits: np.ndarray):
    r"""The subtraction-free factors of :math:`I - Q` (:func:`gth_solve`), as a function
    ``solve(rhs, trans=False)`` of :math:`(I - Q)\,x = b` (``trans``: of
    :math:`(I - Q)^T x = b`, by the same factors transposed, again adding non-negative
    terms only); ``None`` past :data:`GTH_SOLVE_MAX_WORK`."""
    Q = sp.csr_array(Q)
    n = Q.shape[0]
    Qc = sp.coo_array(Q)
    off = (Qc.row != Qc.col) & (Qc.data != 0.0)
    rows, cols, vals = Qc.row[off], Qc.col[off], Qc.data[off]
    N = sp.csr_array((vals, (rows, cols)), shape=(n, n))
    order = reverse_cuthill_mckee(sp.csr_array(N + N.T), symmetric_mode=True)
    position = np.empty(n, dtype=np.int64)
    position[order] = np.arange(n)
    r, c = position[rows], position[cols]
    lower = int(np.max(r - c, initial=0))
    upper = int(np.max(c - r, initial=0))
    # a wide band, or a small matrix: eliminate on the dense matrix
    dense = 4 * (lower + upper) > n or n <= DENSE_TRIANGLES
    if (n**3 / 3 if dense else n * max(lower, 1) * max(upper, 1)) > GTH_SOLVE_MAX_WORK:
        return None
    e = np.asarray(exits, dtype=float)[order]
    if n == 0:
        L = U = None
    elif dense:
        L, U = _dense_factors(n, r, c, vals, e)
    else:
        L, U = _band_factors(n, lower, upper, r, c, vals, e)

    small = L is not None and n <= DENSE_TRIANGLES
    Ld, Ud = L, U

    def solve(rhs: np.ndarray, trans: bool = False) -> np.ndarray:
        b = np.asarray(rhs, dtype=float)
        if n == 0:
            return b.copy()
        if L is None:  # a closed set (or a time to leave past the floating-point range)
            return np.full(b.shape, np.inf)
        B = b.reshape(n, -1)[order]
        both = np.hstack([np.maximum(B, 0.0), np.maximum(-B, 0.0)])
        # a passage past the floating-point range overflows to inf (and inf - inf to NaN),
        # which the callers read as such: no numpy warning reaches the user
        with np.errstate(over="ignore", invalid="ignore"):
            if small and trans:  # M^T = U^T L^T: U^T lower, L^T unit upper
                x2 = _substitute(Ld.T, _substitute(Ud.T, both, lower=True), lower=False, unit=True)
            elif small:
                x2 = _substitute(Ud, _substitute(Ld, both, lower=True, unit=True), lower=False)
            elif trans:  # M^T = U^T L^T
                y = spla.spsolve_triangular(sp.csr_array(U.T), both, lower=True)
                x2 = spla.spsolve_triangular(sp.csr_array(L.T), y, lower=False, unit_diagonal=True)
            else:
                y = spla.spsolve_triangular(L, both, lower=True, unit_diagonal=True)
                x2 = spla.spsolve_triangular(U, y, lower=False)
            m = B.shape[1]
            out = np.empty((n, m))
            out[order] = x2[:, :m] - x2[:, m:]
        return out.reshape(b.shape)

    return solve


def gth_law(P: sp.sparray, reference: int) -> np.ndarray | None:
    r"""The stationary law of an irreducible stochastic ``P`` to entrywise accuracy: with
    :math:`Q` the chain without ``reference`` and each state's exit its probability of a
    move to ``reference``, the expected visits between two visits to ``reference`` solve
    :math:`(I - Q)^T x = P(r, \cdot)` (:func:`gth_factor`), and :math:`p \propto (1, x)`.
    ``None`` past :data:`GTH_SOLVE_MAX_WORK`.

    Examples
    --------
    Two blocks coupled by 1e-12 each way: the law is one half in each, exactly.

    >>> eps = 1e-12
    >>> P = sp.csr_array([[1 - eps, eps], [eps, 1 - eps]])
    >>> gth_law(P, 0).tolist()
    [0.5, 0.5]
    """
    P = sp.csr_array(P)
    n = P.shape[0]
    rest = np.flatnonzero(np.arange(n) != reference)
    Pr = P[rest]
    solve = gth_factor(Pr[:, rest], np.asarray(Pr[:, [reference]].sum(axis=1)).ravel())
    if solve is None:
        return None
    x = solve(P[[reference]][:, rest].toarray().ravel(), trans=True)
    p = np.empty(n)
    p[reference], p[rest] = 1.0, x
    if not np.all(np.isfinite(p)):
        return None
    return p / p.sum()


def _substitute(T: np.ndarray, b: np.ndarray, lower: bool, unit: bool = False) -> np.ndarray:
    """``T^{-1} b`` for a dense triangular ``T`` whose off-diagonal entries are
    non-positive: each row adds non-negative terms only (module docstring)."""
    n = T.shape[0]
    x = np.empty_like(b)
    for i in range(n) if lower else range(n - 1, -1, -1):
        known = slice(0, i) if lower else slice(i + 1, n)
        row = b[i] - T[i, known] @ x[known]
        x[i] = row if unit else row / T[i, i]
    return x


def _band_factors(n, lower, upper, r, c, vals, e_in):
    """GTH elimination on the band (module docstring): the sparse factors ``(L, U)``, or
    ``(None, None)`` if a pivot is zero."""
    band = np.zeros((n + lower + 1, lower + upper + 1))  # band[i, j - i + lower] = N[i, j]
    np.add.at(band, (r, c - r + lower), vals)
    e = np.zeros(n + lower + 1)
    e[:n] = e_in
    d = np.empty(n)
    below = np.arange(1, lower + 1)  # rows k + i below the pivot
    shear = np.arange(1, upper + 1)[None, :] - below[:, None] + lower  # band column of (k+i, k+j)
    right = slice(lower + 1, lower + 1 + upper)
    if lower * upper <= SCALAR_BAND:
        _scalar_elimination(n, lower, upper, band, e, d)
    # the band's diagonal (offset 0) is never read, so the updates need not skip it
    for k in range(n if lower * upper > SCALAR_BAND else 0):
        u_row = band[k, right]
        d[k] = e[k] + u_row.sum()
        if lower:
            rows = k + below
            col = band[rows, lower - below]  # N[k + i, k]
            if col.any():
                l_col = col / d[k]
                band[rows, lower - below] = l_col  # kept: the multipliers
                if upper:
                    band[rows[:, None], shear] += np.outer(l_col, u_row)
                e[k + 1 : k + 1 + lower] += l_col * e[k]
    if not np.all(d > 0.0):
        return None, None
    offsets = np.arange(-lower, upper + 1)[None, :]
    cols = np.arange(n)[:, None] + offsets
    rows = np.broadcast_to(np.arange(n)[:, None], cols.shape)
    valid = (cols >= 0) & (cols < n)
    return _triangles(n, band[:n], rows, cols, valid & (offsets < 0), valid & (offsets > 0), d)


#: a band of at most this many lower x upper updates a pivot is eliminated by a loop over
#: Python floats (about 0.5 µs a state at bandwidth one, against 18 µs for the vectorised
#: step, whose fixed cost is numpy's calls)
SCALAR_BAND = 64


def _scalar_elimination(n, lower, upper, band, e, d) -> None:
    """:func:`_band_factors`'s elimination, in place, one Python float at a time: the
    same operations in the same order (each multiplier ``N[k+i, k] / d_k``, each update
    ``l * N[k, k+j]`` added), without a numpy call per pivot."""
    if lower == 1 and upper == 1:  # tridiagonal: the updates fall on the unread diagonal
        a, u, E = band[:, 0].tolist(), band[:, 2].tolist(), e.tolist()
        for k in range(n):
            dk = E[k] + u[k]
            d[k] = dk
            if a[k + 1] != 0.0:
                a[k + 1] /= dk  # kept: the multipliers
                E[k + 1] += a[k + 1] * E[k]
        band[:, 0] = a
        return
    B, E = band.tolist(), e.tolist()
    for k in range(n):
        row = B[k]
        dk = E[k] + sum(row[lower + 1 : lower + 1 + upper])
        d[k] = dk
        for i in range(1, lower + 1):
            below = B[k + i]
            if below[lower - i] != 0.0:
                mult = below[lower - i] / dk
                below[lower - i] = mult  # kept: the multipliers
                for j in range(1, upper + 1):
                    below[j - i + lower] += mult * row[lower + j]
                E[k + i] += mult * E[k]
    band[:] = B


def _dense_factors(n, r, c, vals, e):
    """GTH elimination on the dense matrix (a wide band or a small matrix): ``(L, U)``,
    dense arrays up to :data:`DENSE_TRIANGLES` states, else sparse, or ``(None, None)``."""
    A = np.zeros((n, n))
    np.add.at(A, (r, c), vals)
    e = e.copy()
    d = np.empty(n)
    for k in range(n):  # the diagonal of A is never read (module docstring)
        d[k] = e[k] + A[k, k + 1 :].sum()
        col = A[k + 1 :, k]
        if col.any():
            col /= d[k]  # in place: the multipliers
            A[k + 1 :, k + 1 :] += np.outer(col, A[k, k + 1 :])
            e[k + 1 :] += col * e[k]
    if not np.all(d > 0.0):
        return None, None
    if n <= DENSE_TRIANGLES:  # kept dense for the row substitutions
        L = -np.tril(A, -1)
        L[np.diag_indices(n)] = 1.0
        U = -np.triu(A, 1)
        U[np.diag_indices(n)] = d
        return L, U
    rows, cols = np.indices((n, n))
    return _triangles(n, A, rows, cols, rows > cols, rows < cols, d)


def _triangles(n, stored, rows, cols, is_lower, is_upper, d):
    """The factors as sparse triangular matrices: unit lower ``L`` with the multipliers
    negated below the diagonal, ``U`` with the pivots ``d`` and ``-N`` right of it (so
    that the triangular solves add non-negative terms only)."""
    diag = np.arange(n)
    L = sp.csr_array(
        (
            np.r_[-stored[is_lower], np.ones(n)],
            (np.r_[rows[is_lower], diag], np.r_[cols[is_lower], diag]),
        ),
        shape=(n, n),
    )
    U = sp.csr_array(
        (np.r_[-stored[is_upper], d], (np.r_[rows[is_upper], diag], np.r_[cols[is_upper], diag])),
        shape=(n, n),
    )
    return L, U
