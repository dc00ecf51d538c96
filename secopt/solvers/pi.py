r"""Average-cost policy iteration (Howard) and the exact bias of a policy.

For a policy :math:`\pi` with gain :math:`g` (from :func:`secopt.mdp.evaluate.evaluate_policy`)
the bias solves the Poisson equation on the *basin* :math:`B` of the recurrent class
reached from the start (states from which it is reached with probability one), with
:math:`s_0` the smallest state of that class:

.. math:: h(s) = c_\pi(s) - g + \sum_{s'} P_\pi(s, s')\, h(s'), \qquad h(s_0) = 0.

As for the stationary equations it is solved in scaled unknowns :math:`h = w v`, i.e.
:math:`v - D^{-1} P_\pi D\, v = (c_\pi - g)/w` with the start row replaced by
:math:`v(s_0) = 0`. States outside :math:`B` get :math:`h = +\infty`.

Improvement picks :math:`\arg\min_\nu c(s,\nu) + \sum_{s'} P(s'|s,\nu) h(s')` and keeps
the current action unless another is better by more than ``tie_tol`` (relative), which
guarantees termination. :func:`improve_policy` is also the LP's crossover step
(:mod:`secopt.solvers.lp`): it completes the policy on states whose mass is below the LP's
resolution.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base.errors import SolverError
from secopt.mdp.evaluate import _solve_hub_last, evaluate_policy, recurrent_classes
from secopt.mdp.core import MDP
from secopt.plant.objective import Objective

__all__ = ["bias", "improve_policy", "solve_pi"]


def bias(
    model: MDP, policy: np.ndarray, cost: np.ndarray, gain: float, weight: np.ndarray
) -> np.ndarray:
    """Bias ``h`` of ``policy`` (``+inf`` outside the start's basin); see module docstring."""
    S = model.n_states
    Ppi = model.policy_matrix(policy)
    cpi = model.policy_average(policy, cost)
    # reference: a state of the recurrent class reached from the start; basin: states
    # that reach that class with probability one (they reach it and no other class)
    classes = recurrent_classes(Ppi)
    from_start = recurrent_classes(Ppi, model.start)
    if len(from_start) != 1:
        raise SolverError(
            f"bias: the policy has {len(from_start)} recurrent classes reachable from the "
            "start state (multichain); average-cost policy iteration needs one"
        )
    target = from_start[0]
    s0 = int(target.min())
    PT = sp.csr_array(Ppi.T)
    in_basin = np.zeros(S, dtype=bool)
    in_basin[csg.breadth_first_order(PT, s0, directed=True, return_predecessors=False)] = True
    for cls in classes:
        if s0 in cls:
            continue
        others = csg.breadth_first_order(PT, int(cls[0]), directed=True, return_predecessors=False)
        in_basin[others] = False
    B = np.flatnonzero(in_basin)
    h = np.full(S, np.inf)
    PB = Ppi[B][:, B]
    w = weight[B]
    r = int(np.searchsorted(B, s0))
    keep = np.ones(B.size)
    keep[r] = 0.0
    M = sp.eye_array(B.size) - sp.diags_array(keep / w) @ PB @ sp.diags_array(w)
    rhs = keep * (cpi[B] - gain) / w
    v = _solve_hub_last(sp.csr_array(M), r, rhs)
    h[B] = w * v
    return h


def improve_policy(
    model: MDP,
    policy: np.ndarray,
    cost: np.ndarray,
    objective: Objective,
    *,
    frozen: np.ndarray | None = None,
    tie_tol: float = 1e-10,
    max_iter: int = 200,
):
    """Howard iterations from ``policy`` until no state improves.

    Parameters
    ----------
    frozen : (S,) bool array, optional
        States whose action distribution must not change.

    Returns
    -------
    policy, evaluation, h, iterations, changed_states
    """
    pol = np.array(policy, dtype=float)
    S = model.n_states
    weight = model.magnitude(objective)
    starts = model.state_starts
    changed = np.zeros(S, dtype=bool)
    for it in range(1, max_iter + 1):
        ev = evaluate_policy(model, pol, objective, weight=weight)
        g = float(ev.distribution @ model.policy_average(pol, cost))
        h = bias(model, pol, cost, g, weight)
        hf = np.where(np.isfinite(h), h, np.finfo(float).max / 4)
        q = cost + model.P @ hf
        cur = model.policy_average(pol, q)
        best = np.minimum.reduceat(q, starts)
        scale = np.maximum(np.abs(cur), np.maximum(np.abs(best), 1.0))
        better = best < cur - tie_tol * scale
        if frozen is not None:
            better &= ~frozen
        if not np.any(better):
            return pol, ev, h, it, changed
        idx = np.flatnonzero(better)
        first = model.greedy_pairs(q)
        pol[idx] = 0.0
        pol[idx, model.action_of[first[idx]]] = 1.0
        changed[idx] = True
    raise SolverError(f"policy iteration did not terminate within {max_iter} iterations")


def solve_pi(model: MDP, objective: Objective, *, initial: np.ndarray | None = None):
    """Solve the average-cost problem by policy iteration (default start: always transmit).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> r = solve_pi(known_model(s, Channel(0.6, 0.6), N=10), Objective.information_tradeoff(0.7))
    >>> r.status
    'optimal'
    """
    from secopt.solvers.result import SolveResult

    t0 = time.perf_counter()
    if initial is None:
        initial = np.zeros((model.n_states, model.n_actions))
        initial[:, -1] = 1.0
    cost = model.cost(objective)
    pol, ev, h, it, _ = improve_policy(model, initial, cost, objective)
    return SolveResult(
        status="optimal",
        method="pi",
        objective=ev.value(objective),
        metrics=ev.metrics,
        policy=pol,
        occupation=None,
        values=h,
        converged=True,
        iterations=it,
        randomized_states=0,
        boundary_mass=ev.boundary_mass,
        distribution=ev.distribution,
        solver_stats={
            "name": "pi",
            "status": "converged",
            "setup_time_s": 0.0,
            "solve_time_s": time.perf_counter() - t0,
        },
        model=model,
    )
