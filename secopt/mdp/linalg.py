r"""Sparse solves for the chains of counter models (stationary laws, biases, passage sums).

The matrices solved here are diagonally scaled non-singular M-matrices ``I - D P D^{-1}``
(``P`` substochastic or stochastic with one row replaced). Elimination without pivoting is
stable for them, and the ordering decides the fill: reset targets such as ``(0, n_e)`` have
a predecessor in every row of the grid, so eliminating them first fills the factors (COLAMD:
7.5e7 non-zeros at N = 200). Ordering these "hub" states last, with the rest in index order,
leaves an almost triangular factor (4e5 non-zeros).

Orderings
    ``"natural"`` (the default): the states in index order, hubs last. ``"rcm"``: the non-hub
    states in reverse Cuthill-McKee order of the symmetrised pattern, then the hubs. A model
    says which suits it (:meth:`secopt.mdp.core.MDP.hint` ``"lu_ordering"``): a counter
    grid's index order already follows its moves, while the states of a belief chain jump
    across the index (the belief's successor is its history shifted), where index order
    fills the factors (an unknown-eavesdropper model on a Gilbert-Elliott link, 15,302
    states: fill 275 and 4.2 s against 1.1 s). Either way the ``last`` states are eliminated
    last. A large natural-order system whose elimination would fill in (a random sparse
    graph) is solved iteratively instead (:mod:`secopt.mdp.krylov`). ``"auto"`` (a bare
    model's) is ``"natural"`` but past :data:`LATTICE_WORK` takes SuperLU's minimum degree
    (a 100,000-state grid world: 0.5 s and 4e6 non-zeros, against 6.1 s and 4.5e7),
    unpivoted (a symmetric order keeps an M-matrix one; a replaced reference row is an
    identity row, which updates nothing); the paper's counter grids, whose estimate
    (4.8e11 at N = 200) is far above their hub-last factors, keep ``"natural"``.

Supernodes
    SuperLU groups columns into supernodes (dense blocks for BLAS), and by default also
    *relaxes* them, merging small neighbouring subtrees into one block. The factors of these
    nearly triangular orderings have few wide blocks, and relaxed blocks only add work: with
    ``relax = 1`` and ``panel_size = 1`` the same factors (the same non-zeros) take 18.6 ms
    against 34.0 ms at 40,401 states (the paper's model at N = 200), 17.0 against 23.5 ms on
    a Gilbert-Elliott link at N = 100, and 0.15 against 0.25 ms at 441 states (the
    convergence check of N = 10).

Transposed factors
    SuperLU factors a matrix in CSC. A CSR matrix's arrays are the CSC arrays of its transpose,
    so :func:`factor_m_matrix` factors :math:`M^T` for a CSR :math:`M` (no conversion: at
    121 states one costs 46 µs, nearly SuperLU's 56 µs factorisation) and solves :math:`M y
    = b` as :math:`(M^T)^T y = b`. The pivots are the same: the LU of :math:`M^T` in the
    same order is :math:`(U^T D^{-1})(D L^T)`, and its rounding is that of the same
    elimination of a diagonally dominant M-matrix, by columns instead of rows.

Spectral radius tests
    Whether a counter's tail is finite asks whether :math:`\rho(T) < \ell` for a non-negative
    survival matrix :math:`T` (:mod:`secopt.models.tails`), and a bracket often decides it
    without the eigenvalues (:func:`spectral_radius_below`): for :math:`y_k = T^k \mathbf
    1`, :math:`\rho(T) \le \|T^k\|_\infty^{1/k} = (\max_i y_{k,i})^{1/k}` (an induced norm
    bounds the spectral radius), and the Collatz-Wielandt bounds: :math:`\rho(T) \ge \alpha`
    whenever :math:`Ty \ge \alpha y` for some :math:`y \ge 0`, :math:`y \ne 0`, so
    :math:`\min_{y_i > 0} (Ty)_i / y_i \le \rho(T)`, and :math:`\rho(T) \le \max_i (Ty)_i /
    y_i` when :math:`y > 0` (Horn and Johnson, *Matrix Analysis*, ch. 8). Up to
    :data:`RADIUS_BRACKET_STEPS` products decide when the bracket clears :math:`\ell` by
    :data:`RADIUS_MARGIN` relative; otherwise the eigenvalues do (:func:`spectral_radius`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee

from secopt.base.errors import InputError
from secopt.mdp.dense import DENSE_MAX_STATES, dense_factors
from secopt.mdp.krylov import (
    ITERATIVE_MIN_STATES,
    envelope_work,
    iterative_solver,
    median_of,
    would_fill,
)

__all__ = [
    "factor_m_matrix",
    "policy_rows",
    "scaled_m_matrix",
    "solve_m_matrix",
    "spectral_radius",
    "spectral_radius_below",
    "gth_stationary",
    "ORDERINGS",
]

#: the elimination orders of :func:`factor_m_matrix` (module docstring, "Orderings")
ORDERINGS = ("natural", "rcm", "auto")

#: a state with more non-zeros in its row and column than this, and than HUB_FACTOR times the
#: median state's, is a hub (a Markov channel multiplies every state's degree by its number of
#: channel states, so the threshold scales with the median). On a 21 x 21 grid (the convergence
#: check of N = 10) a reset target has 25 non-zeros against a median of 7: at 4 times the median
#: it was no hub and the factor filled in completely (98,001 non-zeros, 1.8 ms; 4,691 and 0.7 ms
#: at 3 times). On the 11 x 11 grid of N = 10 itself it has 15 against 7, and the stationary law's
#: factor held 6,307 non-zeros of 14,641 at 3 times the median and 16 (0.30 ms); 1,079 at twice
#: the median and 10 (0.06 ms), the same factors from N = 20 on and on a Gilbert-Elliott link
#: at N = 60
HUB_DEGREE = 10
HUB_FACTOR = 2


def scaled_m_matrix(P: sp.sparray, left: np.ndarray, right: np.ndarray) -> sp.sparray:
    """``I - diag(left) P diag(right)`` in ``P``'s compressed format (CSC for a CSC ``P``,
    such as the transpose of a CSR matrix; else CSR), canonical, its exact zeros dropped:
    the same matrix, bit for bit, as ``sp.eye_array(m) - sp.diags_array(left) @ P @
    sp.diags_array(right)``, from the compressed arrays directly (a small solve's fixed
    cost is mostly scipy.sparse's constructions; a COO conversion costs 0.1 ms at 121
    states).

    Examples
    --------
    >>> P = sp.csr_array([[0.5, 0.5], [0.2, 0.8]])
    >>> scaled_m_matrix(P, np.array([1.0, 0.0]), np.ones(2)).toarray().tolist()
    [[0.5, -0.5], [0.0, 1.0]]

    A dense ``P`` gives the dense matrix, the same entries.
    """
    if isinstance(P, np.ndarray):
        left, right = np.asarray(left, dtype=float), np.asarray(right, dtype=float)
        return np.eye(P.shape[0]) - (left[:, None] * P) * right[None, :]
    by_column = sp.issparse(P) and P.format == "csc"
    P = P if by_column else sp.csr_array(P)
    if not P.has_canonical_format:
        P = P.copy()
        P.sum_duplicates()
    m = P.shape[0]
    indptr, minor = P.indptr, P.indices  # compressed rows (CSR) or columns (CSC)
    major = np.repeat(np.arange(m, dtype=minor.dtype), np.diff(indptr))
    rows, cols = (minor, major) if by_column else (major, minor)
    scaled = (np.asarray(left, dtype=float)[rows] * P.data) * np.asarray(right, dtype=float)[cols]
    on_diagonal = minor == major
    value = -scaled
    value[on_diagonal] = 1.0 - scaled[on_diagonal]
    kept = value != 0.0
    # each missing diagonal entry goes before the first entry past the diagonal in its
    # row (column): at old index ``at``; then one scatter of the kept and the new entries
    missing = np.ones(m, dtype=bool)
    missing[major[on_diagonal]] = False
    at = (indptr[:-1] + np.bincount(major[minor < major], minlength=m))[missing]
    kept_before = np.concatenate(([0], np.cumsum(kept)))
    old_slot = (kept_before[:-1] + np.searchsorted(at, np.arange(minor.size), side="right"))[kept]
    new_slot = kept_before[at] + np.arange(at.size)
    size = int(kept_before[-1]) + at.size
    data, index = np.empty(size), np.empty(size, dtype=minor.dtype)
    data[old_slot], data[new_slot] = value[kept], 1.0
    index[old_slot], index[new_slot] = minor[kept], np.flatnonzero(missing)
    indptr = (kept_before[indptr] + np.concatenate(([0], np.cumsum(missing)))).astype(indptr.dtype)
    build = sp.csc_array if by_column else sp.csr_array
    return build((data, index, indptr), shape=(m, m))


def factor_m_matrix(M: sp.sparray, last=None, ordering: str = "natural"):
    """The sparse LU of a scaled M-matrix ``M``, hub states last (:func:`solve_m_matrix`),
    as a function ``solve(rhs, trans="N")`` of ``M y = rhs`` (``"T"``: ``M^T y = rhs``),
    the states in ``ordering`` (module docstring).

    Examples
    --------
    >>> M = sp.csr_array([[1.0, -0.5], [0.0, 1.0]])
    >>> solve = factor_m_matrix(M)
    >>> solve(np.array([1.0, 2.0])).tolist(), solve(np.array([1.0, 2.0]), "T").tolist()
    ([2.0, 2.0], [1.0, 2.5])
    """
    if ordering not in ORDERINGS:
        raise InputError(f"ordering must be one of {', '.join(ORDERINGS)}, found {ordering!r}")
    m = M.shape[0]
    if m <= DENSE_MAX_STATES:  # a small system: LAPACK's factors (secopt.mdp.dense)
        tail = np.zeros(m, dtype=bool)
        tail[np.asarray([] if last is None else last, dtype=np.int64)] = True
        order = np.argsort(tail, kind="stable")
        return dense_factors(M, order, lambda: _sparse_factors(M, last, ordering))
    return _sparse_factors(M, last, ordering)


def _sparse_factors(M, last, ordering: str):
    """:func:`factor_m_matrix` by SuperLU, or by GMRES where the factors would fill in."""
    m = M.shape[0]
    if not (sp.issparse(M) and M.format in ("csr", "csc")):
        M = sp.csr_array(M)
    # SuperLU takes CSC: a CSR M's arrays are the CSC of M^T, so M^T is factored (no
    # conversion) and each solve transposed (module docstring, "Transposed factors")
    transposed = M.format == "csr"
    if transposed:
        M = M.T
    degree = np.diff(M.indptr) + np.bincount(M.indices, minlength=m)
    hub = degree > max(HUB_DEGREE, HUB_FACTOR * median_of(degree))
    tail = np.zeros(m, dtype=bool)
    if last is not None:
        tail[last] = True
    if ordering == "rcm":  # the body in RCM order, then the hubs, then ``last``
        body = np.flatnonzero(~(hub | tail))
        pattern = sp.csr_array(sp.csr_array(abs(M) + abs(M.T))[body][:, body])
        rank = np.full(m, body.size)
        rank[body[reverse_cuthill_mckee(pattern, symmetric_mode=True)]] = np.arange(body.size)
        order = np.lexsort((np.arange(m), rank, hub, tail))
    else:  # natural
        order = np.lexsort((np.arange(m), hub, tail))

    measured = ordering != "rcm" and m >= ITERATIVE_MIN_STATES
    work, width = envelope_work(M, order) if measured else (0.0, 0.0)
    if measured and would_fill(m, work, width):  # a graph without order (secopt.mdp.krylov)
        return iterative_solver(M.T if transposed else M, lambda: _direct(M, order, transposed))
    if ordering == "auto" and work > LATTICE_WORK:  # a lattice (docstring, "Orderings")
        return _direct(M, np.arange(m), transposed, spec="MMD_AT_PLUS_A")
    return _direct(M, order, transposed)


#: natural-order envelope work past which "auto" factors by minimum degree (docstring)
LATTICE_WORK = 1e9


def _direct(M, order: np.ndarray, transposed: bool, spec: str = "NATURAL"):
    """SuperLU's factors of the CSC ``M``, unpivoted, in ``order`` or by its own ``spec``."""
    lu = spla.splu(
        _permuted_csc(M, order) if spec == "NATURAL" else M,
        permc_spec=spec,
        diag_pivot_thresh=0.0,
        relax=1,  # no relaxed supernodes (module docstring, "Supernodes")
        panel_size=1,
        options={"SymmetricMode": True},
    )

    def solve(rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        rhs = np.asarray(rhs)
        y = np.empty(rhs.shape, dtype=np.result_type(rhs.dtype, float))
        y[order] = lu.solve(rhs[order], trans={"N": "T", "T": "N"}[trans] if transposed else trans)
        return y

    return solve


def policy_rows(P: sp.csr_array, starts: np.ndarray, weights: np.ndarray) -> sp.csr_array:
    """The ``(S, S)`` transition matrix ``Σ_a π(a|s) P(pair(s, a), ·)`` of a stationary
    policy, canonical CSR: ``P`` is ``(pairs, S)`` CSR with the pairs sorted by state
    (state ``s``'s from ``starts[s]``) and ``weights`` each pair's probability. A
    deterministic policy's rows are gathered from ``P`` (a tenth of the time of the
    product, which a randomized policy takes); either way the matrix of ``W @ P``.

    Examples
    --------
    >>> P = sp.csr_array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])   # state 0: pairs 0, 1
    >>> starts = np.array([0, 2])
    >>> policy_rows(P, starts, np.array([0.0, 1.0, 1.0])).toarray().tolist()
    [[0.5, 0.5], [0.0, 1.0]]
    >>> policy_rows(P, starts, np.array([0.5, 0.5, 1.0])).toarray().tolist()
    [[0.75, 0.25], [0.0, 1.0]]
    """
    S, n_pairs = starts.size, P.shape[0]
    chosen = weights.nonzero()[0]
    if (
        chosen.size == S
        and P.has_canonical_format
        and (weights[chosen] == 1.0).all()
        and (chosen < np.append(starts[1:], n_pairs)).all()
        and (chosen >= starts).all()
    ):  # one pair per state, with probability one: its row of P
        indptr, source = _gathered(P.indptr, chosen)
        Ppi = sp.csr_array((P.data[source], P.indices[source], indptr), shape=(S, P.shape[1]))
        if not (Ppi.data != 0.0).all():
            Ppi.eliminate_zeros()  # as the product drops them
    else:
        W = sp.csr_array(
            (weights, np.arange(n_pairs), np.append(starts, n_pairs)), shape=(S, n_pairs)
        )
        Ppi = sp.csr_array(W @ P)
        Ppi.sort_indices()
    if Ppi.indices.dtype != np.int32 and max(Ppi.nnz, S, P.shape[1]) < 2**31:
        # 32-bit indices, which scipy.sparse.csgraph takes without a copy
        Ppi.indices, Ppi.indptr = Ppi.indices.astype(np.int32), Ppi.indptr.astype(np.int32)
    return Ppi


def _gathered(indptr: np.ndarray, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The compressed rows (or columns) ``chosen`` of a matrix with pointers ``indptr``,
    in that order: the new pointers and, for each stored entry, its index in the old
    arrays (``data[source]``, ``indices[source]``)."""
    lo = indptr[chosen]
    lengths = indptr[chosen + 1] - lo
    gathered = np.zeros(chosen.size + 1, dtype=indptr.dtype)
    np.cumsum(lengths, out=gathered[1:])
    source = np.repeat(lo - gathered[:-1], lengths) + np.arange(gathered[-1], dtype=lo.dtype)
    return gathered, source


def _permuted_csc(M: sp.csc_array, order: np.ndarray) -> sp.csc_array:
    """``M[order][:, order]`` as canonical CSC from ``M``'s CSC arrays: the columns
    gathered in ``order``, the rows relabelled and sorted in place; no COO. The same
    arrays as scipy's indexing."""
    m = M.shape[0]
    position = np.empty(m, dtype=M.indices.dtype)
    position[order] = np.arange(m, dtype=M.indices.dtype)
    indptr, source = _gathered(M.indptr, order)
    Mp = sp.csc_array((M.data[source], position[M.indices[source]], indptr), shape=(m, m))
    Mp.sort_indices()
    return Mp


def solve_m_matrix(
    M: sp.sparray, rhs: np.ndarray, last=None, ordering: str = "natural"
) -> np.ndarray:
    """Solve ``M y = rhs`` for a scaled M-matrix ``M`` by sparse LU, hub states last.

    ``rhs`` may be ``(m,)`` or ``(m, k)`` (several right-hand sides, one factorisation).
    ``last`` (an index or indices) is eliminated after all others: replaced reference rows,
    whose states should be likely ones (:mod:`secopt.mdp.stationary`).

    Examples
    --------
    >>> M = sp.csr_array([[1.0, -0.5], [0.0, 1.0]])
    >>> solve_m_matrix(M, np.array([1.0, 2.0])).tolist()
    [2.0, 2.0]
    """
    return factor_m_matrix(M, last, ordering)(rhs)


def spectral_radius(T) -> float:
    """Largest eigenvalue magnitude of a square (sparse or dense) non-negative matrix: dense
    eigenvalues up to 2000 rows, ARPACK beyond (power iteration if it does not converge).

    Examples
    --------
    >>> spectral_radius(np.array([[0.5, 0.5], [0.0, 0.9]]))
    0.9
    """
    n = T.shape[0]
    if n <= 2000:
        dense = T.toarray() if sp.issparse(T) else np.asarray(T, dtype=float)
        return float(np.max(np.abs(np.linalg.eigvals(dense)))) if n else 0.0
    try:
        val = spla.eigs(
            sp.csr_array(T, dtype=float), k=1, which="LM", return_eigenvectors=False, maxiter=5000
        )
        return float(np.abs(val[0]))
    except spla.ArpackNoConvergence:  # pragma: no cover - power iteration as a fallback
        x = np.ones(n)
        for _ in range(20000):
            y = T.T @ x
            r = np.abs(y).sum()
            x = y / r
        return float(r)


#: matrix-vector products of the bracket in :func:`spectral_radius_below`
RADIUS_BRACKET_STEPS = 60
#: the bracket decides when it clears the limit by this much, relative (rounding of the
#: products stays far below it; the eigenvalues decide closer cases)
RADIUS_MARGIN = 1e-6


def spectral_radius_below(T, limit: float) -> bool:
    """``spectral_radius(T) < limit`` for a non-negative square ``T``, by the bracket of
    the module docstring ("Spectral radius tests") where it decides.

    Examples
    --------
    >>> T = sp.csr_array([[0.5, 0.5], [0.0, 0.9]])
    >>> spectral_radius_below(T, 0.95), spectral_radius_below(T, 0.85)
    (True, False)
    """
    T = sp.csr_array(T, dtype=float)
    n = T.shape[0]
    if n == 0:
        return 0.0 < limit
    y, log_norm = np.ones(n), 0.0
    for k in range(1, RADIUS_BRACKET_STEPS + 1):
        z = T @ y
        top = float(z.max())
        if top <= 0.0:  # T^k = 0: nilpotent, rho = 0
            return 0.0 < limit
        pos = y > 0.0
        ratio = z[pos] / y[pos]
        lower = float(ratio.min())
        upper = float(ratio.max()) if pos.all() else np.inf
        log_norm += np.log(top)  # y is scaled to max 1, so max(T^k 1) = prod of the tops
        upper = min(upper, float(np.exp(log_norm / k)))
        if upper < limit * (1.0 - RADIUS_MARGIN):
            return True
        if lower > limit * (1.0 + RADIUS_MARGIN):
            return False
        y = z / top
    return spectral_radius(T) < limit


def gth_stationary(P) -> np.ndarray:
    """Stationary law of an irreducible stochastic matrix by GTH state reduction
    (Grassmann, Taksar and Heyman 1985): Gaussian elimination in which every pivot is a
    sum of off-diagonal probabilities, so no subtraction occurs and every entry keeps
    relative accuracy of a few ``n * eps`` however nearly decomposable the chain is (a
    state left with probability 1e-10, where an LU solve of ``p (I - P) = 0`` loses the
    digits of the escape probability). Dense, :math:`O(n^3)`.

    Examples
    --------
    >>> eps = 1e-12
    >>> p = gth_stationary([[1 - eps, eps], [0.5, 0.5]])
    >>> float(p[1] / (eps / (0.5 + eps)))  # the exact law, to rounding
    1.0
    """
    A = np.array(P.toarray() if sp.issparse(P) else P, dtype=float)
    n = A.shape[0]
    for k in range(n - 1, 0, -1):
        s = A[k, :k].sum()
        if not s > 0.0:
            raise ValueError("gth_stationary: the chain is not irreducible")
        A[:k, k] /= s
        A[:k, :k] += np.outer(A[:k, k], A[k, :k])
    x = np.zeros(n)
    x[0] = 1.0
    with np.errstate(under="ignore"):  # masses below 1e-308 of the largest are zero
        for k in range(1, n):
            x[k] = x[:k] @ A[:k, k]
            if x[k] > GTH_RESCALE:  # masses spanning past the floating-point range
                x[: k + 1] /= x[k]
    return x / x.sum()


#: :func:`gth_stationary` rescales its unnormalised masses when one passes this (a queue
#: whose law falls by 1e400 over its states would otherwise overflow to inf)
GTH_RESCALE = 1e250
