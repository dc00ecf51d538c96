r"""Bias (relative values) of a stationary policy: the average-cost Poisson equation.

For a policy :math:`\pi` with gain :math:`g` the bias solves, on the *basin* :math:`B` of
the recurrent class reached from the start (states from which that class is reached with
probability one), with :math:`s_0` the smallest state of that class,

.. math:: h(s) = c_\pi(s) - g + \sum_{s'} P_\pi(s, s')\, h(s'), \qquad h(s_0) = 0.

As for the stationary equations (:mod:`secopt.mdp.evaluate`) it is solved in scaled
unknowns :math:`h = w v`, i.e. :math:`v - D^{-1} P_\pi D\, v = (c_\pi - g)/w` with the
start row replaced by :math:`v(s_0) = 0`. States outside :math:`B` get :math:`h = +\infty`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base.errors import SolverError
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import recurrent_classes
from secopt.mdp.linalg import solve_m_matrix

__all__ = ["bias", "basin"]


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
    M = sp.eye_array(B.size) - sp.diags_array(keep / w) @ PB @ sp.diags_array(w)
    rhs = keep * (cpi[B] - gain) / w
    h[B] = w * solve_m_matrix(M, rhs)
    return h
