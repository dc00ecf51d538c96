r"""The multichain LP of a constrained average-cost MDP (Puterman §9.3; Kallenberg 1983).

Where different policies reach different closed classes from the start, the unichain
occupation LP (:mod:`secopt.solvers.average.lp`) may mix closed classes in proportions no policy
reaches from the start, and its policy is undetermined where it puts no mass. The
multichain LP adds transient frequencies :math:`y` to the long-run frequencies
:math:`x`, both over state-action pairs, with :math:`\alpha` the initial distribution:

.. math::

    \min_{x, y \ge 0} \; c^\top x \quad\text{s.t.}\quad
    \sum_a x(j,a) - \sum_{s,a} p(j \mid s,a)\, x(s,a) = 0, \qquad
    \sum_a x(j,a) + \sum_a y(j,a) - \sum_{s,a} p(j \mid s,a)\, y(s,a) = \alpha_j,

and :math:`d_k^\top x \le b_k` for each bound. Its value is the least long-run average
from :math:`\alpha` over *all* policies (Kallenberg 1983). The stationary policy takes :math:`x(s,\cdot)/\sum_a x(s,a)` where
:math:`\sum_a x(s,a) > 0` and :math:`y(s,\cdot)/\sum_a y(s,a)` where only :math:`y` has
mass. In a multichain CMDP a stationary policy need not be optimal (Altman 1999):
the policy is evaluated exactly and returned only if it attains the LP's value and meets
every bound; otherwise the LP value is reported in a :class:`SolverError`, never a
wrong answer, unless it lies below the unconstrained optimum (exact policy iteration):
then the LP's tolerances could not resolve the chain, and the error says that instead. HiGHS's dual simplex solves the LP (small models: :data:`MAX_PAIRS`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from secopt.base.errors import InfeasibleError, InputError, SolverError
from secopt.base.tolerances import ACTIVE_RTOL, MASS_TOL
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import BoundRow, Objective
from secopt.solvers.average.pi import policy_iteration
from secopt.solvers.parts import SolverInfo
from secopt.solvers.result import StationaryResult, stationary_result

__all__ = ["solve_multichain_lp", "MAX_PAIRS"]

#: the largest model (state-action pairs) the dense-bound HiGHS LP is built for
MAX_PAIRS = 200_000


def solve_multichain_lp(
    model: MDP, objective: Objective, rows: Sequence[BoundRow]
) -> tuple[StationaryResult, np.ndarray]:
    """The constrained multichain LP's stationary answer and the bound multipliers.

    Returns the result (status ``optimal``, method ``lp``; bounds, basis and certificate
    are the caller's) and ``mu``, one multiplier per row of ``rows``. Raises
    :class:`InfeasibleError` if no policy meets the bounds and :class:`SolverError` if
    no stationary policy attains the optimum (module docstring).

    Examples
    --------
    Two absorbing traps reached from state 0, cost 3 and 1 per step, "bad" 1 in the
    cheap one; at most half the time in it: go to either trap with probability 1/2.

    >>> from secopt import MDP, Objective
    >>> from secopt.mdp.objective import bound_rows, Constraint
    >>> P = np.zeros((2, 3, 3)); P[0, 0, 1] = P[1, 0, 2] = 1; P[:, 1, 1] = P[:, 2, 2] = 1
    >>> m = MDP.from_arrays(P, {"cost": [[0, 0], [3, 3], [1, 1]], "bad": [[0, 0], [0, 0], [1, 1]]})
    >>> r, mu = solve_multichain_lp(m, Objective({"cost": 1}), bound_rows(Constraint("bad", at_most=0.5)))
    >>> round(r.objective, 12), r.policy[0].round(12).tolist(), mu.round(12).tolist()
    (2.0, [0.5, 0.5], [2.0])
    """
    from scipy.optimize import linprog  # HiGHS; imported when the LP runs

    S, L = model.n_states, model.n_pairs
    if L > MAX_PAIRS:
        raise InputError(
            f"the multichain LP is built for at most {MAX_PAIRS:,} state-action pairs, the "
            f"model has {L:,}"
        )
    t0 = time.perf_counter()
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    flow = sp.csr_array(E - model.P.T)
    zero = sp.csr_array((S, L))
    A_eq = sp.vstack([sp.hstack([flow, zero]), sp.hstack([E, flow])]).tocsr()
    b_eq = np.r_[np.zeros(S), model.start_distribution]
    cost = np.r_[model.cost(objective), np.zeros(L)]
    A_ub = b_ub = None
    if rows:
        A_ub = np.array([np.r_[r.sign * model.metrics[r.metric], np.zeros(L)] for r in rows])
        b_ub = np.array([r.sign * r.bound for r in rows])
    res = linprog(
        cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs-ds"
    )
    if res.status == 2:
        raise InfeasibleError("constraints are infeasible (multichain LP)")
    if res.status != 0:
        raise SolverError(f"multichain LP: HiGHS failed ({res.message})")
    x, y = np.asarray(res.x[:L]), np.asarray(res.x[L:])
    policy = _policy(model, x, y)
    ev = evaluate_policy(model, policy, objective)
    value, lp_value = ev.value(objective), float(res.fun)
    scale = max(1.0, abs(lp_value))
    missed = [
        r
        for r in rows
        if r.sign * (ev.metrics[r.metric] - r.bound) > ACTIVE_RTOL * max(1.0, abs(r.bound))
    ]
    if abs(value - lp_value) > 1e-9 * scale or missed:
        _check_lower_bound(model, objective, lp_value)
        raise SolverError(
            f"multichain CMDP: the least long-run average over all policies is {lp_value:.12g} "
            f"(the multichain LP), but the stationary policy it gives has {value:.12g}"
            + (f" and misses {', '.join(r.metric for r in missed)}" if missed else "")
            + ": no stationary policy attains the optimum here (Altman 1999)"
        )
    mu = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0) if rows else np.zeros(0)
    result = stationary_result(
        model=model,
        policy=policy,
        evaluation=ev,
        objective=objective,
        method="lp",
        solver=SolverInfo("highs-ds", "optimal", 0.0, time.perf_counter() - t0),
        iterations=int(getattr(res, "nit", 0)),
        occupation=x,
        notes=(
            "solved by the multichain LP (Puterman §9.3): the start reaches more than one "
            "closed class",
        ),
    )
    return result, mu


def _check_lower_bound(model: MDP, objective: Objective, lp_value: float) -> None:
    """Refuse an LP value below the unconstrained optimum from the start (exact policy
    iteration, which no bound can undercut): HiGHS's tolerances (1e-7) have then merged
    classes that the chain couples more weakly (by 1e-9), and the LP says nothing about
    the model, neither its value nor that no stationary policy attains it."""
    free = policy_iteration(model, objective)[1].value(objective)
    if lp_value < free - 1e-9 * max(1.0, abs(free)):
        raise SolverError(
            f"multichain CMDP: the multichain LP's value {lp_value:.12g} lies below the "
            f"unconstrained optimum {free:.12g} (policy iteration): its tolerances cannot "
            "resolve this chain's slowest passages, and no answer is certified"
        )


def _policy(model: MDP, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x's action frequencies where x has mass, y's where only y has, else action 0."""
    S, A = model.n_states, model.n_actions
    X, Y = np.zeros((S, A)), np.zeros((S, A))
    X[model.state_of, model.action_of] = x
    Y[model.state_of, model.action_of] = y
    pol = np.zeros((S, A))
    pol[np.arange(S), model.action_of[np.searchsorted(model.state_of, np.arange(S))]] = 1.0
    for F in (Y, X):  # x overrides y where both have mass
        mass = F.sum(axis=1)
        on = mass > MASS_TOL * max(1.0, float(mass.max(initial=0.0)))
        pol[on] = F[on] / mass[on, None]
    pol[pol < MASS_TOL] = 0.0
    return pol / pol.sum(axis=1, keepdims=True)
