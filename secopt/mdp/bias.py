r"""Bias (relative values) of a stationary policy: the average-cost Poisson equation.

For a policy :math:`\pi` with gain :math:`g` the bias solves, on the *basin* :math:`B` of
the recurrent class reached from the start (states from which that class is reached with
probability one), with :math:`s_0` the smallest state of that class,

.. math:: h(s) = c_\pi(s) - g + \sum_{s'} P_\pi(s, s')\, h(s'), \qquad h(s_0) = 0.

As for the stationary equations (:mod:`secopt.mdp.stationary`) it is solved in scaled
unknowns :math:`h = w v`, i.e. :math:`v - D^{-1} P_\pi D\, v = (c_\pi - g)/w` with the
start row replaced by :math:`v(s_0) = 0`. States outside :math:`B` get :math:`h = +\infty`.

:func:`unichain_step` gets the stationary law, the gain and the bias of a unichain policy
from one factorisation, the one policy iteration makes per step. With the reference row
:math:`r` replaced, :math:`M = I - D^{-1} K P_\pi D` (:math:`K` zeroes row :math:`r`,
:math:`D = \mathrm{diag}(w)`) is the bias system; its transpose
:math:`M^T = I - D P_\pi^T K D^{-1}` lacks exactly the terms :math:`y(r) P_\pi(r, s)
w(s)/w(r)` of the scaled stationary equations in :math:`y = D p` with :math:`y(r) = 1`,
so :math:`M^T y = (w(s) P_\pi(r, s) / w(r))_s` gives the stationary law (its row
:math:`r` is the stationary equation at :math:`r`, and :math:`y(r) = 1` comes out as a
check). The gain is then :math:`g = p\,c_\pi` and the bias
:math:`h = D(z_c - g z_1)` from the two right-hand sides :math:`K c_\pi / w` and
:math:`K 1 / w` of :math:`M z = \cdot`. Where the class is nearly decomposable (the GTH
law of :mod:`secopt.mdp.stationary`) or the chain is multichain, it returns ``None`` and the
two-solve path runs.

:func:`gain_and_bias` solves the multichain evaluation equations instead (a gain and a
bias in every state, one reference per closed class); policy iteration, and with it the
LP's crossover, RVI's multichain check and ``secopt.solve``, use it. :func:`bias` is the
unichain special case on the start's basin.

Long passages
    Both solves also give the expected time to reach a reference state (the right-hand
    side ``keep``). Where it exceeds :data:`~secopt.mdp.gth.CAREFUL_TIME`, or comes out
    negative or non-finite, the LU's pivots have lost that many digits (a queue that
    leaves its low states once in 1e18 steps has biases of 1e18, and the LU's were off by
    their own size, sign included): the gain of the transient states and the bias are
    then solved again by subtraction-free elimination (:mod:`secopt.mdp.gth`), on the
    states other than the references, each left towards a reference with the
    probability of its moves there. :func:`unichain_step` returns ``None`` instead.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base.errors import BiasOverflowError, SolverError
from secopt.base.tolerances import LAW_CHECK_RTOL
from secopt.mdp.core import MDP
from secopt.mdp.dense import DENSE_MAX_STATES
from secopt.mdp.evaluate import recurrent_classes
from secopt.mdp.gth import CAREFUL_TIME, gth_solve
from secopt.mdp.krylov import poisson_bias, power_law
from secopt.mdp.linalg import factor_m_matrix, scaled_m_matrix, solve_m_matrix
from secopt.mdp.stationary import (
    LIGHT_REFERENCE,
    POWER_MAX_SPREAD,
    solved_by_gth,
    stationary_distribution,
)

__all__ = ["bias", "basin", "gain_and_bias", "unichain_step"]


def basin(model: MDP, Ppi: sp.sparray) -> tuple[np.ndarray, int]:
    """States reaching the start's recurrent class with probability one, and its reference.

    Raises :class:`SolverError` if more than one recurrent class is reachable from the
    start (a multichain policy, for which the gain is not a single number).
    """
    from_start = recurrent_classes(Ppi, model.start)
    if len(from_start) != 1:
        raise SolverError(
            f"bias: the policy has {len(from_start)} recurrent classes reachable from the "
            "start state (multichain); average-cost policy iteration needs one"
        )
    s0 = int(from_start[0].min())
    PT = sp.csr_array(Ppi.T)
    in_basin = np.zeros(model.n_states, dtype=bool)
    in_basin[csg.breadth_first_order(PT, s0, directed=True, return_predecessors=False)] = True
    for cls in recurrent_classes(Ppi):
        if s0 in cls:
            continue
        others = csg.breadth_first_order(PT, int(cls[0]), directed=True, return_predecessors=False)
        in_basin[others] = False
    return np.flatnonzero(in_basin), s0


def bias(
    model: MDP, policy: np.ndarray, cost: np.ndarray, gain: float, weight: np.ndarray
) -> np.ndarray:
    """Bias ``h`` of ``policy`` for pair costs ``cost`` (``+inf`` outside the basin).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective, evaluate_policy
    >>> m = known_model(System([[0.5]], [[1]], [[1]], [[1]]), Channel(0.6, 0.5), N=4)
    >>> pol = m.deterministic(np.ones(m.n_states, dtype=int))
    >>> c = m.cost(Objective({"estimation_error": 1.0}))
    >>> g = evaluate_policy(m, pol).metrics["estimation_error"]
    >>> h = bias(m, pol, c, g, np.ones(m.n_states))
    >>> bool(h[m.start] == 0), bool(np.all(np.isfinite(h)))
    (True, True)
    """
    Ppi = model.policy_matrix(policy)
    cpi = model.policy_average(policy, cost)
    B, s0 = basin(model, Ppi)
    h = np.full(model.n_states, np.inf)
    PB = Ppi[B][:, B]
    w = weight[B]
    r = int(np.searchsorted(B, s0))
    keep = np.ones(B.size)
    keep[r] = 0.0
    M = scaled_m_matrix(PB, keep / w, w)
    rhs = keep * (cpi[B] - gain) / w
    h[B] = w * solve_m_matrix(M, rhs, ordering=model.lu_ordering)
    return h


def gain_and_bias(
    model: MDP, policy: np.ndarray, cost: np.ndarray, weight: np.ndarray, evaluation=None
) -> tuple[np.ndarray, np.ndarray]:
    r"""Gain and bias of ``policy`` in every state, multichain policies included.

    Puterman (1994) §9.2, the multichain evaluation equations

    .. math:: g = P_\pi g, \qquad h = c_\pi - g + P_\pi h, \qquad h(r_k) = 0,

    with :math:`r_k` the likeliest state of the :math:`k`-th closed class (eliminated
    last: the last pivots are then return probabilities, not tiny escape probabilities
    lost to cancellation); a unichain policy's bias is then shifted to vanish at its
    class's smallest state, as :func:`bias` does. On a closed class
    the gain is the stationary average of the cost; on the transient states it solves
    :math:`(I - P_{TT}) g_T = P_{TR}\, g_R` (the absorption-weighted class gains). The bias
    system, one row per reference replaced, is block triangular with non-singular blocks;
    it is solved in the scaled unknowns of :func:`bias`.

    ``evaluation`` (:func:`secopt.mdp.evaluate.evaluate_policy` of the same policy) lends
    the stationary laws of the classes it absorbs into, which are then not solved again.

    Returns
    -------
    gain, bias : (S,) ndarrays
        Both finite in every state.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt.mdp.core import MDP
    >>> m = MDP.from_arrays([np.eye(2)], {"c": [[3.0], [1.0]]})     # two absorbing states
    >>> g, h = gain_and_bias(m, np.ones((2, 1)), m.metrics["c"], np.ones(2))
    >>> g.tolist(), h.tolist()
    ([3.0, 1.0], [0.0, 0.0])
    """
    ordering = model.lu_ordering
    Ppi = model.policy_matrix(policy)
    cpi = model.policy_average(policy, cost)
    S = model.n_states
    classes = recurrent_classes(Ppi)
    g = np.zeros(S)
    in_class = np.zeros(S, dtype=bool)
    refs = np.empty(len(classes), dtype=np.int64)
    known = {}
    if evaluation is not None:
        for a_k, cls in zip(evaluation.absorption, evaluation.recurrent_classes, strict=True):
            if a_k > 0:
                known[int(cls.min())] = evaluation.distribution[cls] / a_k
    for k, cls in enumerate(classes):
        p = known.get(int(cls.min()))
        if p is None or p.size != cls.size:
            p = stationary_distribution(Ppi, cls, weight, ordering)
        g[cls] = float(p @ cpi[cls])
        in_class[cls] = True
        refs[k] = cls[np.argmax(p)]
    T = np.flatnonzero(~in_class)
    times_T = None
    if T.size and len(classes) == 1:
        g[T] = g[refs[0]]
    elif T.size:
        R = np.flatnonzero(in_class)
        PT = Ppi[T]
        rhs = np.column_stack([PT[:, R] @ g[R], np.ones(T.size)])
        z = solve_m_matrix(sp.eye_array(T.size) - PT[:, T], rhs, ordering=ordering)
        g[T], times_T = z[:, 0], z[:, 1]
    keep = np.ones(S)
    keep[refs] = 0.0
    M = scaled_m_matrix(Ppi, keep / weight, weight)
    try:
        z = solve_m_matrix(
            M,
            np.column_stack([keep * (cpi - g), keep]) / weight[:, None],
            last=refs,
            ordering=ordering,
        )
        h, times = weight * z[:, 0], weight * z[:, 1]
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        h = times = np.full(S, np.nan)
    if _needs_care(times) or (times_T is not None and _needs_care(times_T)):
        g, h = _careful(Ppi, cpi, classes, refs, g, h)
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(h))):
        raise BiasOverflowError(
            "policy evaluation: the bias is not finite in double precision (a passage "
            "past the floating-point range: a queue that drifts back from a state once "
            "in 1e400 steps); use method 'rvi' or 'lp'"
        )
    if (
        len(classes) == 1
    ):  # the unichain convention of :func:`bias`: h = 0 at the class's first state
        h -= h[classes[0].min()]
    return g, h


def _needs_care(times: np.ndarray) -> bool:
    """Whether expected passage times ``times`` (from the LU) say the LU lost digits: one
    past :data:`~secopt.mdp.gth.CAREFUL_TIME`, or one that came out non-finite or
    negative (module docstring, "Long passages")."""
    return not (times.min() >= 0.0 and times.max() <= CAREFUL_TIME)  # NaN compares False


def _careful(Ppi, cpi, classes, refs, g, h):
    """Gain on the transient states and bias everywhere by subtraction-free elimination
    (:func:`~secopt.mdp.gth.gth_solve`): the class gains ``g`` (from the stationary laws)
    are kept; ``(g, h)`` from the LU where a system is past GTH's size."""
    S = Ppi.shape[0]
    g, h = g.copy(), h.copy()
    in_class = np.zeros(S, dtype=bool)
    for cls in classes:
        in_class[cls] = True
    T, R = np.flatnonzero(~in_class), np.flatnonzero(in_class)
    if T.size and len(classes) > 1:
        PT = Ppi[T]
        g_T = gth_solve(PT[:, T], np.asarray(PT[:, R].sum(axis=1)).ravel(), PT[:, R] @ g[R])
        if g_T is not None:
            g[T] = g_T
    free = np.ones(S, dtype=bool)
    free[refs] = False
    U = np.flatnonzero(free)
    PU = Ppi[U]
    h_U = gth_solve(PU[:, U], np.asarray(PU[:, refs].sum(axis=1)).ravel(), cpi[U] - g[U])
    if h_U is not None:
        h[U], h[refs] = h_U, 0.0
    return g, h


def _power(Ppi, in_class: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """The law by damped power iteration (:func:`secopt.mdp.krylov.power_law`, accepted at
    the Krylov backward error) where the magnitudes of the class span at most
    ``POWER_MAX_SPREAD``, as :func:`~secopt.mdp.stationary.stationary_distribution`
    takes it; ``None`` otherwise, or where it does not converge."""
    if w[in_class].max() > POWER_MAX_SPREAD * w[in_class].min():
        return None
    p = power_law(Ppi)
    if p is None:
        return None
    p = np.where(in_class, np.clip(p, 0.0, None), 0.0)
    return p / p.sum()


def _row(Ppi, r: int) -> np.ndarray:
    """Row ``r`` of ``Ppi`` as a dense vector (of a sparse one without a row extraction)."""
    if isinstance(Ppi, np.ndarray):
        return Ppi[r].copy()
    row = np.zeros(Ppi.shape[1])
    at = slice(Ppi.indptr[r], Ppi.indptr[r + 1])
    np.add.at(row, Ppi.indices[at], Ppi.data[at])
    return row


def unichain_step(
    model: MDP, policy: np.ndarray, cost: np.ndarray, weight: np.ndarray, reference=None
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray] | None:
    """``(law, gain, bias, class)`` of a unichain ``policy`` from one factorisation (module
    docstring), or ``None`` where the two-solve path must run (multichain, nearly
    decomposable, or a reference that turns out light twice). ``class`` holds the states
    of the chain's one closed class.

    ``reference`` (a likely state, e.g. the previous step's likeliest) is eliminated last;
    default the state of least magnitude in the closed class. ``law`` is the stationary
    law, zero outside the class; the bias vanishes at the class's smallest state.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt.mdp.core import MDP
    >>> m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    >>> p, g, h, cls = unichain_step(m, np.ones((2, 1)), m.metrics["c"], np.ones(2))
    >>> np.round(p, 12).tolist(), round(g, 12), np.round(h, 12).tolist()
    ([0.285714285714, 0.714285714286], 0.285714285714, [0.0, -1.428571428571])
    """
    S = model.n_states
    Ppi = model.policy_matrix(policy, dense=S <= DENSE_MAX_STATES)  # secopt.mdp.dense
    classes = recurrent_classes(Ppi)
    if len(classes) != 1:
        return None
    cls = classes[0]
    if solved_by_gth(1.0 - float(Ppi.diagonal()[cls].max()), cls.size):
        return None  # the law needs GTH (secopt.mdp.stationary)
    in_class = np.zeros(S, dtype=bool)
    in_class[cls] = True
    w = np.asarray(weight, dtype=float)
    cpi = model.policy_average(policy, cost)
    r = int(reference) if reference is not None and in_class[reference] else None
    if r is None:
        r = int(cls[w[cls].argmin()])
    for _ in range(2):
        keep = np.ones(S)
        keep[r] = 0.0
        M = scaled_m_matrix(Ppi, keep / w, w)
        try:
            solve = factor_m_matrix(M, last=r, ordering=model.lu_ordering)
        except RuntimeError:  # SuperLU: "Factor is exactly singular"
            return None
        if getattr(solve, "iterative", False) and (p := _power(Ppi, in_class, w)) is not None:
            break  # a fast-mixing graph's law by power iteration (secopt.mdp.stationary)
        row_r = _row(Ppi, r)
        y = solve(w * row_r / w[r], "T")
        if not (np.isfinite(y).all() and abs(y[r] - 1.0) <= LAW_CHECK_RTOL):
            return None
        p = np.where(in_class, y / w, 0.0)
        if p.min() < -1e-10 * p.max():
            return None
        p = np.maximum(p, 0.0)
        p /= p.sum()
        if p[r] >= LIGHT_REFERENCE * p.max():
            break
        r = int(np.argmax(p))  # a light reference: again with the likeliest one
    else:
        return None
    g = float(p @ cpi)
    if getattr(solve, "iterative", False):  # a graph without order (secopt.mdp.krylov)
        h = poisson_bias(Ppi, p, cpi - g)
        return None if h is None else (p, g, h - h[cls.min()], cls)
    z_cost, z_time = solve(keep * cpi / w), solve(keep / w)  # z_time: scaled times to reach r
    if _needs_care(w * z_time):
        return None
    h = w * (z_cost - g * z_time)
    if not np.isfinite(h).all():
        return None
    return p, g, h - h[cls.min()], cls
