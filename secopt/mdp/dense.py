r"""Small M-matrix systems factored densely by LAPACK, as accurately as the sparse path.

A policy-iteration step on a model of a handful of states factors a matrix of a handful
of rows, and there scipy.sparse's containers and SuperLU's setup cost more than the
factorisation itself (a 5-state system: about 150 µs through SuperLU, 2 µs by LAPACK's
``dgetrf``). Up to :data:`DENSE_MAX_STATES` states :func:`dense_factors` factors the
matrix densely in the same elimination order as the sparse path (the ``last`` states
last).

Why the factors are the same elimination
    The systems of :mod:`secopt.mdp.linalg` are diagonally scaled M-matrices, solved by
    elimination *without* pivoting, which is stable for them (the sign pattern of the
    factors makes :math:`|L||U| = |LU|`, so the backward error is componentwise).
    ``dgetrf`` pivots by partial pivoting: in column :math:`k` it takes the largest
    entry on or below the diagonal. Where it swaps no row, its factors are exactly those
    of elimination without pivoting in that order (a blocked elimination differs only in
    the order of its sums, which the bound does not depend on). The matrix is factored
    with row :math:`i` halved :math:`i` times, :math:`DB = LU` with :math:`D =
    \mathrm{diag}(2^{-i})`: powers of two scale without rounding (above the subnormal
    range), so these are the
    factors of :math:`B` itself, rescaled (:math:`D L D^{-1}` and :math:`D U`), and an
    entry below the diagonal now wins only if it is more than twice the diagonal's size
    in :math:`B`. On columns that are diagonally dominant (the transposed system
    :math:`I - P^T` of an unscaled chain, whose Schur complements stay dominant) it
    therefore never swaps, even on the exact ties of deterministic moves, which rounding
    would otherwise decide. Both :math:`M` and :math:`M^T` are tried, as the sparse
    path solves either way (the linalg docstring, "Transposed factors").

Where a scaling breaks the dominance
    Cost magnitudes that differ between states (:meth:`secopt.mdp.core.MDP.magnitude`)
    can make partial pivoting swap rows in both. Its factors are then used with a
    certificate per solve: what elimination without pivoting guarantees on an M-matrix
    is a componentwise backward error of rounding size, and that is what is checked,
    the Oettli-Prager test :math:`|b - My| \le \kappa u\,(|M||y| + |b|)` in every row
    (:data:`~secopt.base.tolerances.ROUNDING_KAPPA` ulps). One step of refinement in
    working precision is allowed before the test (Skeel 1980: partial pivoting plus one
    such step is componentwise stable); a solve that still fails it, and a zero pivot,
    go to the sparse factors.

Banded systems
    :func:`banded_solve` solves :math:`(I - \beta P)\,v = c` for a ``P`` whose moves
    reach at most :data:`BANDED_MAX_WIDTH` states away (a queue: one) by LAPACK's banded
    LU (``gbsv``, partial pivoting, as ``spsolve``): 1.3 ms against 9 ms at 10,000
    states, where SuperLU's setup is most of the cost.

Closed classes
    :func:`closed_classes` finds the closed communicating classes of a small chain from
    its reachability matrix :math:`R` (reflexive and transitive closure of the graph,
    by :math:`\lceil \log_2 n \rceil` Boolean squarings): state :math:`i` is recurrent
    when every state it reaches reaches it back (:math:`R_{ij} \Rightarrow R_{ji}`), and
    two recurrent states share a class when they reach each other.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla
import scipy.linalg.lapack as lapack

from secopt.base.tolerances import ROUNDING_KAPPA, UNIT_ROUNDOFF

__all__ = [
    "dense_factors",
    "dense_policy_rows",
    "closed_classes",
    "banded_solve",
    "DENSE_MAX_STATES",
    "BANDED_MAX_WIDTH",
]

#: the largest system factored densely (a dense LU of 128 rows costs about 80 µs, what
#: SuperLU's setup alone costs)
DENSE_MAX_STATES = 128


#: the widest band (lower + upper) :func:`banded_solve` takes
BANDED_MAX_WIDTH = 16


def banded_solve(P, beta: float, c: np.ndarray) -> np.ndarray | None:
    """``(I - beta P)^{-1} c`` for a canonical CSR ``P`` by LAPACK's banded LU (module
    docstring, "Banded systems"), or ``None`` where its band is wider than
    :data:`BANDED_MAX_WIDTH`.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> P = sp.csr_array([[0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])
    >>> banded_solve(P, 0.5, np.ones(3)).round(12).tolist()   # 1 / (1 - beta)
    [2.0, 2.0, 2.0]
    """
    n = P.shape[0]
    rows = np.repeat(np.arange(n), np.diff(P.indptr))
    offset = P.indices - rows
    lower, upper = int(max(0, -offset.min(initial=0))), int(max(0, offset.max(initial=0)))
    if lower + upper > BANDED_MAX_WIDTH:
        return None
    ab = np.zeros((lower + upper + 1, n))
    ab[upper - offset, P.indices] = -beta * P.data  # ab[u + i - j, j] = M[i, j]
    ab[upper] += 1.0
    return sla.solve_banded((lower, upper), ab, c, check_finite=False)


def dense_policy_rows(P: np.ndarray, starts: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The dense ``(S, S)`` matrix ``Σ_a π(a|s) P(pair(s, a), ·)`` of a dense ``(L, S)``
    ``P`` whose pairs are sorted by state (state ``s``'s from ``starts[s]``): the entries
    of :func:`secopt.mdp.linalg.policy_rows`.

    Examples
    --------
    >>> P = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])   # state 0: pairs 0, 1
    >>> dense_policy_rows(P, np.array([0, 2]), np.array([0.5, 0.5, 1.0])).tolist()
    [[0.75, 0.25], [0.0, 1.0]]
    """
    chosen = weights.nonzero()[0]
    if chosen.size == starts.size and (weights[chosen] == 1.0).all():
        return P[chosen]  # one pair per state with probability one (sorted by state)
    return np.add.reduceat(weights[:, None] * P, starts, axis=0)


def closed_classes(P: np.ndarray, start=None) -> list[np.ndarray]:
    """Closed communicating classes of the dense chain ``P``, each sorted, in the order of
    their smallest states (optionally only those reachable from ``start``, one state or
    an array of states): module docstring, "Closed classes".

    Examples
    --------
    >>> P = np.array([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    >>> [c.tolist() for c in closed_classes(P)], [c.tolist() for c in closed_classes(P, 0)]
    ([[1], [2]], [[1]])
    """
    n = P.shape[0]
    R = (P != 0.0).astype(np.float64)  # 0/1 entries: a product's entries count paths (<= n)
    R.flat[:: n + 1] = 1.0
    reached = np.count_nonzero(R)
    for _ in range(max(1, (n - 1).bit_length())):  # ceil(log2 n) squarings
        if reached == n * n:
            break
        R = np.minimum(R @ R, 1.0, out=np.empty_like(R))
        if reached == (reached := np.count_nonzero(R)):  # R only grows: unchanged
            break
    if reached == n * n:  # every state reaches every state: one class
        return [np.arange(n)]
    R = R > 0.0
    mutual = R & R.T
    recurrent = ~(R & ~R.T).any(axis=1)
    if start is not None:
        recurrent &= R[np.atleast_1d(np.asarray(start, dtype=np.int64))].any(axis=0)
    leader = mutual.argmax(axis=1)  # each state's smallest mutually reachable state
    return [
        np.flatnonzero(recurrent & (leader == s))
        for s in np.flatnonzero(recurrent & (leader == np.arange(n)))
    ]


def dense_factors(M, order: np.ndarray, sparse: Callable):
    """``solve(rhs, trans="N")`` of ``M y = rhs`` (``"T"``: ``M^T y = rhs``) from the
    dense LU of ``M`` (a sparse matrix or an array) with its states in ``order`` (module
    docstring): the elimination without pivoting where partial pivoting swaps no row of
    ``M`` or ``M^T``, else partial pivoting certified per solve, each system it does not
    certify solved by ``sparse()`` (the sparse factors, built at most once). A zero pivot
    returns ``sparse()`` at once, whose factorisation says whether ``M`` is singular.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> M = sp.csr_array([[1.0, -0.5], [0.0, 1.0]])
    >>> solve = dense_factors(M, np.arange(2), sparse=None)
    >>> solve(np.array([1.0, 2.0])).tolist(), solve(np.array([1.0, 2.0]), "T").tolist()
    ([2.0, 2.0], [1.0, 2.5])
    """
    A = (M if isinstance(M, np.ndarray) else M.toarray())[order[:, None], order]
    n = A.shape[0]
    unswapped, halving = _unswapped_halving(n)
    for transposed in (True, False):
        lu, piv, info = lapack.dgetrf(halving[:, None] * (A.T if transposed else A))
        if info == 0 and (piv == unswapped).all():
            return _solver(lu, piv, order, transposed, halving)
    lu, piv, info = lapack.dgetrf(A)  # partial pivoting, certified per solve
    if info > 0:
        return sparse()
    pivoted = _solver(lu, piv, order, False, np.ones(n))
    cache: dict = {}

    def solve(rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        b = np.asarray(rhs, dtype=float)
        op = A if trans == "N" else A.T
        y = pivoted(b, trans)
        for _ in range(2):  # up to one step of refinement (module docstring)
            x = y[order]
            residual = b[order] - op @ x
            size = np.abs(op) @ np.abs(x) + np.abs(b[order])
            if np.all(np.abs(residual) <= ROUNDING_KAPPA * UNIT_ROUNDOFF * size):
                return y
            y = y + pivoted(_unordered(residual, order), trans)
        if "sparse" not in cache:
            cache["sparse"] = sparse()
        return cache["sparse"](b, trans)

    return solve


@functools.lru_cache(maxsize=DENSE_MAX_STATES)
def _unswapped_halving(n: int) -> tuple[np.ndarray, np.ndarray]:
    """LAPACK's pivots of a factorisation that swaps no row of ``n``, and the row scales
    ``2^-i`` (module docstring), read-only: each system of ``n`` rows uses the same."""
    unswapped, halving = np.arange(n, dtype=np.int32), np.ldexp(1.0, -np.arange(n))
    unswapped.setflags(write=False)
    halving.setflags(write=False)
    return unswapped, halving


def _unordered(x: np.ndarray, order: np.ndarray) -> np.ndarray:
    y = np.empty_like(x)
    y[order] = x
    return y


def _solver(lu, piv, order: np.ndarray, transposed: bool, d: np.ndarray) -> Callable:
    """The solves of ``D B = L U`` (``lu``, ``piv`` of LAPACK), ``B`` the matrix in
    ``order`` or (``transposed``) its transpose, ``D = diag(d)``."""

    def solve(rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        b = np.asarray(rhs, dtype=float)
        flip = (trans == "T") != transposed  # the factored matrix's own system, or its transpose
        # B y = b is L U y = D b; B^T y = b is (L U)^T z = b with y = D z
        if b.ndim == 1:
            x, _ = lapack.dgetrs(lu, piv, b[order] if flip else d * b[order], trans=int(flip))
            return _unordered(d * x if flip else x, order)
        columns = b[order] if flip else d[:, None] * b[order]
        out = np.empty(columns.shape)
        for k in range(columns.shape[1]):  # column by column: OpenBLAS threads a solve of
            # two columns already, and its threads then spin through every later operation
            x, _ = lapack.dgetrs(lu, piv, columns[:, k], trans=int(flip))
            out[order, k] = d * x if flip else x
        return out

    return solve
