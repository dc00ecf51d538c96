r"""The stationary law of a closed class of a finite Markov chain, to full relative precision.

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

Nearly decomposable chains
--------------------------
Where a state of a class is left with probability below :data:`NEARLY_DECOMPOSABLE`
(a truncation corner that a randomized policy leaves with probability 1e-10), the LU
solve loses the digits of that escape probability; such classes up to
:data:`GTH_MAX_STATES` states are solved by GTH state reduction
(:func:`secopt.mdp.linalg.gth_stationary`), which has no subtractions. A state left
with a probability :math:`e` below :data:`STICKY_ESCAPE` still costs the LU about
:math:`u/e` of relative accuracy where the rest of the chain also reaches it rarely
(nearly decomposable both ways: on the paper's model at N = 8, always transmitting but
at the corner, which transmits with probability 2e-6, every metric came out 1.3e-10
off), so sticky classes up to :data:`STICKY_GTH_MAX_STATES` states are solved by GTH
too (:func:`solved_by_gth`); a larger one keeps the LU and its :math:`u/e`.

Slowly mixing classes
---------------------
A class may have no sticky state and still mix slowly: two blocks coupled by 1e-9 each
way leave every state with probability about one half, yet the LU pivots of the coupling
lose about :math:`u\,\tau` of relative accuracy, with :math:`\tau` the expected time to
reach the reference state. The same factors give :math:`\tau` (one more solve,
:math:`(I - Q)\,\tau = 1` with the transposed factors); past
:data:`~secopt.mdp.gth.CAREFUL_TIME` the law is taken from the subtraction-free
elimination of :func:`secopt.mdp.gth.gth_law` (the expected visits between two returns
to the reference), or from dense GTH where the band is too wide; past both sizes the LU
stands.

Fast-mixing graphs
------------------
A class whose factors would fill in (:func:`secopt.mdp.krylov.fills_in`: a random sparse
graph) and whose magnitudes span at most :data:`POWER_MAX_SPREAD` (the scaling changes
the backward error by no more) gets its law by damped power iteration first
(:func:`secopt.mdp.krylov.power_law`), accepted at the backward error of the Krylov
solves; a class that does not meet it within its sweeps goes on to the scaled solve
(GMRES, then the direct factors).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from secopt.base.errors import SolverError
from secopt.mdp.gth import CAREFUL_TIME, gth_law
from secopt.mdp.krylov import fills_in, power_law
from secopt.mdp.linalg import factor_m_matrix, gth_stationary, scaled_m_matrix

__all__ = [
    "stationary_distribution",
    "solved_by_gth",
    "NEARLY_DECOMPOSABLE",
    "GTH_MAX_STATES",
    "STICKY_ESCAPE",
    "STICKY_GTH_MAX_STATES",
    "LIGHT_REFERENCE",
]


def stationary_distribution(
    P: sp.sparray, cls: np.ndarray, weight: np.ndarray | None = None, ordering: str = "natural"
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
    ordering : str
        Elimination order of the sparse solve (:mod:`secopt.mdp.linalg`, "Orderings").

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
    Pc = P if isinstance(P, sp.csr_array) else sp.csr_array(P)
    if m < Pc.shape[0]:  # a class is sorted: all states are the class in index order
        Pc = Pc[cls][:, cls]
    if solved_by_gth(float(np.min(1.0 - Pc.diagonal())), m):
        return gth_stationary(Pc)  # a state left with tiny probability (module docstring)
    if w.max() <= POWER_MAX_SPREAD * w.min() and ordering != "rcm" and fills_in(Pc, np.arange(m)):
        p = power_law(Pc)  # a graph with no order that mixes fast (module docstring)
        if p is not None:
            return p
    r = int(np.argmin(w))
    p = _scaled_stationary(Pc, w, r, ordering=ordering)
    if p is None or p.min() < -1e-10 * p[r] or p[r] < LIGHT_REFERENCE * p.max():
        # the reference state is light (or the solve failed): the last pivots are
        # escape probabilities to it, lost to cancellation. Solve again with the
        # likeliest state as the reference, eliminated last (module docstring).
        guess = p if p is not None and np.all(p >= 0) else _pivoted_stationary(Pc)
        p = _scaled_stationary(Pc, w, int(np.argmax(guess)), last=True, ordering=ordering)
    if p is None:
        raise SolverError("stationary distribution: singular system (class not closed?)")
    neg = p.min()
    if neg < -1e-10:
        raise SolverError(f"stationary distribution has negative mass {neg:.3g}")
    p = np.clip(p, 0.0, None)
    return p / p.sum()


#: the largest spread of magnitudes max w / min w whose law may come from power
#: iteration (module docstring, "Fast-mixing graphs")
POWER_MAX_SPREAD = 1e3
#: a class with a state left with probability below this is nearly decomposable: its law
#: comes from GTH state reduction (module docstring, "Nearly decomposable chains")
NEARLY_DECOMPOSABLE = 1e-6
#: the largest such class solved densely by GTH (O(n^3): about 0.5 s at 1,000 states)
GTH_MAX_STATES = 2_000
#: a class with a state left with probability below this is *sticky*: where the rest of
#: the chain also reaches that state rarely, the LU keeps about ``u`` / (that probability)
#: of relative accuracy (module docstring)
STICKY_ESCAPE = 1e-3
#: the largest sticky class solved by GTH (about 20 ms at 300 states)
STICKY_GTH_MAX_STATES = 300


def solved_by_gth(escape: float, size: int) -> bool:
    """Whether a closed class of ``size`` states whose stickiest state is left with
    probability ``escape`` gets its law from GTH rather than the LU (module docstring,
    "Nearly decomposable chains").

    Examples
    --------
    >>> solved_by_gth(1e-8, 1_500), solved_by_gth(1e-4, 200), solved_by_gth(1e-4, 1_500)
    (True, True, False)
    """
    if size <= 1:
        return False
    if escape < NEARLY_DECOMPOSABLE:
        return size <= GTH_MAX_STATES
    return escape < STICKY_ESCAPE and size <= STICKY_GTH_MAX_STATES


#: the stationary solve is repeated with another reference state when the first one
#: carries less than this fraction of the largest mass
LIGHT_REFERENCE = 1e-3


def _scaled_stationary(
    Pc, w: np.ndarray, r: int, last: bool = False, ordering: str = "natural"
) -> np.ndarray | None:
    """``p`` from the scaled stationary equations with ``y(r) = 1`` (``None`` if singular);
    by subtraction-free elimination where the time to reach ``r`` is long (module
    docstring, "Slowly mixing classes")."""
    m = w.size
    # M = I - D Pc^T D^{-1}; one (redundant) equation is replaced by y(r) = 1, which
    # keeps M sparse (a dense normalisation row would fill the LU factors).
    keep = np.ones(m)
    keep[r] = 0.0
    M = scaled_m_matrix(Pc.T, keep * w, 1.0 / w)
    rhs = np.zeros(m)
    rhs[r] = 1.0
    try:
        solve = factor_m_matrix(M, last=r if last else None, ordering=ordering)
        y = solve(rhs)
        if getattr(solve, "iterative", False):  # a fast-mixing graph (secopt.mdp.krylov):
            return y / w if np.all(np.isfinite(y)) else None  # no passage-time check
        # M^T x = 1/w  <=>  t = w x solves t(s) = 1 + sum_{s' != r} P(s, s') t(s'):
        # the expected time to reach r
        times = w * solve(1.0 / w, "T")
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        return None
    if not (np.all(np.isfinite(times)) and times.min() >= 0.0) or times.max() > CAREFUL_TIME:
        p = gth_law(Pc, r)
        if p is None and np.any(np.isfinite(y)):
            # the visits to the heavy states overflowed: the reference is light (a queue
            # that drifts to its full buffer, referred to its empty one); the likeliest
            # state of the LU's answer, however rough, is a heavy one
            rough = np.where(np.isfinite(y), np.abs(y) / w, 0.0)
            p = gth_law(Pc, int(np.argmax(rough)))
        if p is None and m <= GTH_MAX_STATES:
            p = gth_stationary(Pc)
        if p is not None:
            return p
    if not np.all(np.isfinite(y)):
        return None
    return y / w


def _pivoted_stationary(Pc) -> np.ndarray:
    """A rough stationary law by LU with partial pivoting (to locate the likeliest state)."""
    m = Pc.shape[0]
    M = sp.lil_array(sp.eye_array(m) - Pc.T)
    M[0, :] = np.ones(m)
    rhs = np.zeros(m)
    rhs[0] = 1.0
    p = spla.spsolve(sp.csc_array(M), rhs)
    return np.where(np.isfinite(p), np.abs(p), 0.0)
