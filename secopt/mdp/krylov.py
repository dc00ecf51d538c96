r"""Iterative solves for large M-matrices whose direct factors would fill in.

:func:`secopt.mdp.linalg.factor_m_matrix` eliminates in index order ("natural", hubs
last), which leaves nearly triangular factors on counter grids, queues and grid worlds.
On a random sparse graph (a user's 10,000-state model with six successors per pair) the
same elimination fills the factors completely: :math:`n^3/3` operations, minutes per
policy-iteration step. This module decides before any factorisation and solves such
systems by restarted GMRES preconditioned by an incomplete LU.

When (:func:`fills_in`)
    Without pivoting, the factors of an elimination in a given order stay inside the
    matrix's envelope: row :math:`i` of :math:`L` from its first non-zero column
    :math:`f_i` (of the symmetrised pattern) to :math:`i`. :math:`W = \sum_i (i - f_i)^2`
    bounds the operations. Both are estimated from :data:`SAMPLE` rows spread evenly over
    the order (the check runs before every factorisation, so it costs a gather of those
    rows and columns, not a pass over the matrix); a hub's long column widens only its
    own row. A matrix of at least :data:`ITERATIVE_MIN_STATES` rows whose
    :math:`W` exceeds :data:`DIRECT_WORK` and whose median width exceeds
    :data:`WIDE_FRACTION` of its size (a graph with no order, unlike a counter grid or a
    lattice, whose widths are a small fraction of :math:`n`) is solved iteratively.
How (:func:`iterative_solver`)
    Restarted GMRES (scipy), first without a preconditioner (a chain that mixes fast: 50
    iterations at 5,000 states) and refined on its residual up to :data:`REFINEMENTS`
    times, then from there with the incomplete LU of scipy's
    ``spilu`` (COLAMD order, drop tolerance :data:`ILU_DROP_TOL`, fill at most
    :data:`ILU_FILL` times the matrix). Each answer is accepted only if its residual
    :math:`\|b - My\|_\infty` is at most :data:`KRYLOV_RTOL`
    :math:`(\|M\|_\infty\|y\|_\infty + \|b\|_\infty)`, a backward error of about a
    few hundred ulps, about the direct factors'. A system that fails both is solved by
    the direct factors after all (correct, if slow): an iterative solve never returns an
    unchecked answer.
Discounted evaluations (:func:`discounted_sweeps`)
    A discounted policy's values on such a graph come first from sweeps
    :math:`v \leftarrow c + \beta P v` with MacQueen's bounds (Puterman §6.6.3): with
    :math:`d = Tv - v`, :math:`v_\pi` lies between :math:`Tv + \frac{\beta}{1-\beta}
    \min d` and :math:`Tv + \frac{\beta}{1-\beta} \max d` in every state, so the
    midpoint's error is at most :math:`\frac{\beta}{1-\beta}\,\mathrm{span}(d)/2`. The
    span contracts at the chain's mixing rate, not at :math:`\beta` (about 40 sweeps on a
    random sparse graph at :math:`\beta = 0.99`, a fifth of GMRES's cost), and the answer
    is accepted when that forward bound is at most :data:`KRYLOV_RTOL` of :math:`2\|v\|
    + \|c\|`, below what the Krylov backward error guarantees forward. Where the bounds
    narrow too slowly (a periodic or slowly mixing chain, or a horizon whose rounding
    floor :math:`\frac{\beta}{1-\beta}` ulps is past the tolerance) GMRES solves it.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = [
    "fills_in",
    "would_fill",
    "envelope_work",
    "iterative_solver",
    "power_law",
    "sparse_solve",
    "discounted_sweeps",
    "poisson_bias",
    "median_of",
    "ITERATIVE_MIN_STATES",
    "DIRECT_WORK",
    "WIDE_FRACTION",
    "KRYLOV_RTOL",
]

#: smaller systems are always factored (the dense and direct paths are exact and fast)
ITERATIVE_MIN_STATES = 500
#: the envelope bound on the direct factorisation's operations past which it may fill in
#: (5e7: about 25 ms)
DIRECT_WORK = 5e7
#: ... if the median envelope width is also above this fraction of the size
WIDE_FRACTION = 0.05
#: rows whose envelope widths estimate the work and the median (evenly spread)
SAMPLE = 512
#: an answer is accepted when its residual is below this, relative to ||M|| ||y|| + ||b||
#: (sup norms): a backward error of a few hundred ulps
KRYLOV_RTOL = 1e-13
#: GMRES's own stopping rule (relative to ||b||, 2-norm) and its restart length
GMRES_RTOL = 1e-12
GMRES_RESTART = 100
#: rounds of GMRES on the residual before the preconditioner is built
REFINEMENTS = 3
#: damped power iteration for a fast-mixing law (:func:`power_law`): sweeps at most,
#: the residual checked every POWER_CHECK sweeps, and the damping weight
POWER_SWEEPS = 300
POWER_CHECK = 4
POWER_DAMPING = 0.1
#: power-iteration sweeps before the damping starts (a fast-mixing chain converges at its
#: own rate, several times the damped one; a periodic one only oscillates through them)
POWER_UNDAMPED = 8
#: the incomplete LU preconditioner: drop tolerance and fill factor
ILU_DROP_TOL = 1e-5
ILU_FILL = 4.0


def fills_in(M: sp.sparray, order: np.ndarray) -> bool:
    """Whether eliminating ``M`` in ``order`` would fill in (module docstring, "When").

    Examples
    --------
    >>> n = 3000
    >>> tridiagonal = sp.diags_array([-0.5, 1.0, -0.5], offsets=[-1, 0, 1], shape=(n, n))
    >>> fills_in(sp.csr_array(tridiagonal), np.arange(n))
    False
    """
    n = M.shape[0]
    return n >= ITERATIVE_MIN_STATES and would_fill(n, *envelope_work(M, order))


def would_fill(n: int, work: float, width: float) -> bool:
    """The rule of :func:`fills_in` on an envelope estimate (:func:`envelope_work`): work
    past :data:`DIRECT_WORK` and a median width past :data:`WIDE_FRACTION` of ``n``."""
    return work > DIRECT_WORK and width > WIDE_FRACTION * n


def envelope_work(M: sp.sparray, order: np.ndarray) -> tuple[float, float]:
    """The envelope bound ``W`` on the operations of eliminating ``M`` in ``order``, and
    the median envelope width, both estimated from :data:`SAMPLE` rows (module
    docstring, "When").

    Examples
    --------
    >>> n = 1000
    >>> tridiagonal = sp.diags_array([-0.5, 1.0, -0.5], offsets=[-1, 0, 1], shape=(n, n))
    >>> [round(x) for x in envelope_work(sp.csr_array(tridiagonal), np.arange(n))]
    [998, 1]
    """
    n = M.shape[0]
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    A = sp.csr_array(M) if M.format not in ("csr", "csc") else M
    # the envelope widths of SAMPLE states spread evenly over the order, each the
    # distance to its first entry in its row or its column (the symmetrised pattern). A
    # compressed matrix stores one of the two by state: those segments are gathered;
    # the other is read from the entries whose index is a sampled state (one pass of
    # a mask over the indices, about a product's cost; the check runs before every
    # factorisation)
    positions = _sample_positions(n)
    rows = np.asarray(order)[positions]
    first = positions.copy()
    starts, lengths = A.indptr[rows], A.indptr[rows + 1] - A.indptr[rows]
    filled = lengths > 0
    if filled.any():  # the stored segments of the sampled states
        seg = np.concatenate(([0], np.cumsum(lengths)[:-1]))
        gather = np.repeat(starts - seg, lengths) + np.arange(int(lengths.sum()))
        least = np.minimum.reduceat(rank[A.indices[gather]], seg[filled])
        first[filled] = np.minimum(first[filled], least)
    sample_of = np.full(n, -1, dtype=np.int64)
    open_ = first > 0  # a state already reaching the first in the order needs no more
    sample_of[rows[open_]] = np.flatnonzero(open_)
    # entries in a sampled state's other line (none to read where every sampled state
    # already reaches the first in the order: a dense model's)
    hits = np.flatnonzero(sample_of[A.indices] >= 0) if open_.any() else np.empty(0, np.int64)
    if hits.size:
        owner = np.searchsorted(A.indptr, hits, side="right") - 1
        np.minimum.at(first, sample_of[A.indices[hits]], rank[owner])
    width = (positions - first).astype(float)
    return n * float(width @ width) / width.size, median_of(width)


@functools.lru_cache(maxsize=64)
def _sample_positions(n: int) -> np.ndarray:
    """The :data:`SAMPLE` positions of :func:`envelope_work` in an order of ``n`` states,
    spread evenly, read-only (one array per size: each route and each solve checks)."""
    positions = np.unique(np.linspace(0, n - 1, SAMPLE).astype(np.int64))
    positions.setflags(write=False)
    return positions


def iterative_solver(M: sp.sparray, direct):
    """``solve(rhs, trans="N")`` of ``M y = rhs`` (``"T"``: ``M^T y = rhs``) by GMRES,
    plain and then with an incomplete-LU preconditioner, each answer checked by its
    residual; ``direct()`` gives the direct solver for a system both fail (module
    docstring, "How")."""
    A = sp.csc_array(M)
    norm = float(abs(A).sum(axis=1).max())
    cache: dict = {}

    def solve(rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        b = np.asarray(rhs, dtype=float)
        if b.ndim == 2:  # several right-hand sides: one by one
            return np.column_stack([solve(b[:, k], trans) for k in range(b.shape[1])])
        op = A if trans == "N" else A.T
        y, ok = _refined_gmres(op, b, norm)
        if ok:
            return y
        if "ilu" not in cache:
            cache["ilu"] = spla.spilu(A, drop_tol=ILU_DROP_TOL, fill_factor=ILU_FILL)
        ilu = cache["ilu"]
        pre = spla.LinearOperator(A.shape, lambda x: ilu.solve(x, trans=trans))
        y, _ = spla.gmres(op, b, x0=y if np.all(np.isfinite(y)) else None, M=pre,
                          rtol=GMRES_RTOL, atol=0.0, restart=GMRES_RESTART, maxiter=10)  # fmt: skip
        if _accepted(op, b, y, norm):
            return y
        if "direct" not in cache:
            cache["direct"] = direct()
        return cache["direct"](rhs, trans)

    solve.iterative = True  # callers skip what only the direct factors give cheaply
    return solve


def power_law(P: sp.sparray, max_sweeps: int = POWER_SWEEPS) -> np.ndarray | None:
    r"""The stationary law of an irreducible ``P`` by power iteration from the uniform
    law, :math:`p \leftarrow p P` for :data:`POWER_UNDAMPED` sweeps and then damped,
    :math:`p \leftarrow p\,(\tau I + (1 - \tau) P)` (``tau`` =
    :data:`POWER_DAMPING`, for periodic chains), accepted only at the backward error of
    the Krylov solves: :math:`\|p P - p\|_\infty \le` :data:`KRYLOV_RTOL`
    :math:`\cdot 2\|p\|_\infty`. A chain that mixes fast (a random sparse graph: its
    error halves every sweep) meets it in a few dozen products with :math:`P`, several
    times cheaper than GMRES's orthogonalisations; ``None`` if ``max_sweeps`` do not.

    Examples
    --------
    >>> P = sp.csr_array([[0.5, 0.5], [0.2, 0.8]])
    >>> np.round(power_law(P) * 7, 10).tolist()   # accepted at a backward error of 1e-13
    [2.0, 5.0]
    """
    PT = sp.csr_array(P).T  # CSC, no conversion: its products are faster than a CSR copy's
    n = PT.shape[0]
    p = np.full(n, 1.0 / n)
    for sweep in range(1, max_sweeps + 1):
        q = PT @ p
        if sweep % POWER_CHECK == 0:
            if np.max(np.abs(q - p)) <= KRYLOV_RTOL * 2.0 * np.max(p):
                return p / p.sum()
        if sweep > POWER_UNDAMPED:
            q *= 1.0 - POWER_DAMPING
            q += POWER_DAMPING * p
        p = q / q.sum()
    return None


def _accepted(op, b: np.ndarray, y: np.ndarray, norm: float) -> bool:
    r"""The Krylov acceptance (module docstring, "How"): ``y`` finite and
    :math:`\|b - \mathrm{op}\,y\|_\infty \le` :data:`KRYLOV_RTOL`
    :math:`(\mathrm{norm}\,\|y\|_\infty + \|b\|_\infty)`, ``norm`` bounding
    :math:`\|\mathrm{op}\|_\infty`."""
    if not np.all(np.isfinite(y)):
        return False
    residual = float(np.max(np.abs(b - op @ y), initial=0.0))
    size = norm * float(np.max(np.abs(y), initial=0.0)) + float(np.max(np.abs(b), initial=0.0))
    return residual <= KRYLOV_RTOL * size


def _refined_gmres(op, b: np.ndarray, norm: float) -> tuple[np.ndarray, bool]:
    """Unpreconditioned GMRES refined on its residual up to :data:`REFINEMENTS` times:
    ``(y, accepted)`` (:func:`_accepted`)."""
    y = np.zeros_like(b)
    for _ in range(REFINEMENTS):
        step, _ = spla.gmres(op, b - op @ y, rtol=GMRES_RTOL, atol=0.0,
                             restart=GMRES_RESTART, maxiter=10)  # fmt: skip
        y = y + step
        if _accepted(op, b, y, norm):
            return y, True
    return y, False


def discounted_sweeps(
    P: sp.sparray, c: np.ndarray, beta: float, initial: np.ndarray | None = None
) -> np.ndarray | None:
    r""":math:`v = (I - \beta P)^{-1} c` for a stochastic ``P`` (``c`` one column or
    several) by successive approximation with MacQueen's bounds (module docstring,
    "Discounted evaluations"), or ``None`` where the bounds do not close. The sweeps
    start from ``initial`` (a guess of ``v``, such as value iteration's values: the
    bounds hold from any start), else from ``c``.

    Examples
    --------
    >>> P = sp.csr_array([[0.5, 0.5], [0.5, 0.5]])
    >>> discounted_sweeps(P, np.array([1.0, 0.0]), 0.9).round(12).tolist()   # 1 + 0.9 * 4.5
    [5.5, 4.5]
    """
    c = np.asarray(c, dtype=float)
    reach = beta / (1.0 - beta)
    v = c.copy() if initial is None else np.array(initial, dtype=float).reshape(c.shape)
    spans: list[float] = []
    c_size = np.abs(c).max(axis=0)
    for _ in range(SWEEP_MAX):
        new = c + beta * (P @ v)
        step = new - v
        lo, hi = step.min(axis=0), step.max(axis=0)
        extrapolated = new + reach * 0.5 * (lo + hi)
        size = 2.0 * np.abs(extrapolated).max(axis=0) + c_size
        if (reach * 0.5 * (hi - lo) <= KRYLOV_RTOL * size).all():
            return extrapolated
        spans.append(float((hi - lo).max()))
        if len(spans) > SWEEP_WINDOW and spans[-1] > SWEEP_SHRINK * spans[-1 - SWEEP_WINDOW]:
            return None  # slow mixing: the Krylov solves take it
        v = new
    return None


def _bias_sweeps(P: sp.csr_array, excess: np.ndarray) -> np.ndarray | None:
    r"""A solution of :math:`(I - P)x = b` (``b = excess``, summing to zero under the law)
    by the damped sweeps of :func:`poisson_bias`, whose fixed point is :math:`x / (1 -
    \tau)`; accepted where :math:`\|b - (I - P)x\|_\infty \le` :data:`KRYLOV_RTOL`
    :math:`(2\|x\|_\infty + \|b\|_\infty)` (checked every :data:`POWER_CHECK` sweeps);
    ``None`` where the residual stops shrinking (a slowly mixing chain) or
    :data:`SWEEP_MAX` sweeps do not meet it."""
    tau = POWER_DAMPING
    h, residuals = excess.copy(), []
    for sweep in range(1, SWEEP_MAX + 1):
        Ph = P @ h
        if sweep % POWER_CHECK == 0:
            x = (1.0 - tau) * h
            r = float(np.max(np.abs(excess - (x - (1.0 - tau) * Ph))))
            size = 2.0 * float(np.max(np.abs(x))) + float(np.max(np.abs(excess)))
            if r <= KRYLOV_RTOL * size:
                return x
            residuals.append(r)
            window = SWEEP_WINDOW // POWER_CHECK
            if len(residuals) > window and r > SWEEP_SHRINK * residuals[-1 - window]:
                return None
        h = excess + tau * h + (1.0 - tau) * Ph
    return None


#: sweeps of :func:`discounted_sweeps` at most; it gives up when its bounds narrow by
#: less than SWEEP_SHRINK over SWEEP_WINDOW sweeps
SWEEP_MAX = 200
SWEEP_WINDOW = 10
SWEEP_SHRINK = 0.1


def sparse_solve(M: sp.sparray, b: np.ndarray, fill: bool | None = None) -> np.ndarray:
    """``M^{-1} b`` for a non-singular M-matrix: scipy's ``spsolve`` (COLAMD, partial
    pivoting), or GMRES where elimination in index order would fill in (:func:`fills_in`,
    or ``fill`` where the caller has tested it), checked by its residual and falling back
    to ``spsolve``.

    Examples
    --------
    >>> sparse_solve(sp.csc_array([[2.0, -1.0], [0.0, 1.0]]), np.array([1.0, 1.0])).tolist()
    [1.0, 1.0]
    """
    A = sp.csc_array(M)

    def direct():
        return lambda rhs, trans="N": np.atleast_1d(
            spla.spsolve(A if trans == "N" else sp.csc_array(A.T), rhs)
        )

    if fills_in(A, np.arange(A.shape[0])) if fill is None else fill:
        return iterative_solver(A, direct)(np.asarray(b, dtype=float))
    return direct()(np.asarray(b, dtype=float))


def poisson_bias(Ppi: sp.sparray, law: np.ndarray, excess: np.ndarray) -> np.ndarray | None:
    r"""The bias :math:`h` of a unichain policy from the Poisson equation
    :math:`(I - P_\pi)h = c_\pi - g` with :math:`p\,h = 0`, solved as
    :math:`(I - P_\pi + \mathbf 1 p)h = c_\pi - g` by GMRES (matrix-free: the rank-one term
    is never formed). Its eigenvalues are 1 and :math:`1 - \lambda_i(P_\pi)`, so a chain
    that mixes fast converges in a few dozen iterations whatever its size, where the
    expected times to reach one state (the direct route's second column) grow with the
    size. Damped sweeps :math:`h \leftarrow (c_\pi - g) + (\tau I + (1 - \tau)P_\pi)h`
    come first (:func:`_bias_sweeps`: no orthogonalisations, about a tenth of GMRES's
    cost on a random sparse graph), under the same residual test. ``None`` if the
    residual check fails (the caller then takes the careful path).

    Examples
    --------
    >>> P = sp.csr_array([[0.5, 0.5], [0.2, 0.8]])
    >>> p = np.array([2.0, 5.0]) / 7
    >>> h = poisson_bias(P, p, np.array([1.0, 0.0]) - 2 / 7)
    >>> np.round(h - h[0], 12).tolist()
    [0.0, -1.428571428571]
    """
    P = sp.csr_array(Ppi)
    n = P.shape[0]
    h = _bias_sweeps(P, np.asarray(excess, dtype=float))
    if h is not None:
        return h - float(law @ h)
    op = spla.LinearOperator((n, n), lambda x: x - P @ x + float(law @ x), dtype=float)
    # ||I - P + 1 p||_inf <= 3 bounds the operator in the acceptance
    h, ok = _refined_gmres(op, np.asarray(excess, dtype=float), 3.0)
    return h if ok else None


def median_of(values: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-D array, without its dispatch (a tenth of the time)."""
    ordered = np.sort(values)
    half = ordered.size // 2
    return (
        float(ordered[half]) if ordered.size % 2 else 0.5 * float(ordered[half - 1] + ordered[half])
    )
