r"""Average-cost policy iteration, multichain (Puterman 1994, §9.2), exact at every step.

Each step evaluates the current policy exactly in every state: its gain :math:`g` and bias
:math:`h` from the multichain evaluation equations (:func:`secopt.mdp.bias.gain_and_bias`),
or for a unichain policy from one factorisation that gives the stationary law, the gain
and the bias together (:func:`secopt.mdp.bias.unichain_step`, whose law is the policy's
evaluation: :func:`~secopt.mdp.evaluate.law_evaluation`), then
improves in two stages,

.. math:: \pi'(s) \in \arg\min_{\nu \in G(s)}\; c(s,\nu) + \sum_{s'} P(s'|s,\nu)\, h(s'),
          \qquad G(s) = \arg\min_\nu \sum_{s'} P(s'|s,\nu)\, g(s'),

switching a state's action only if its gain term :math:`Pg` improves by more than
:data:`~secopt.base.tolerances.GAIN_RTOL` or, among the gain-optimal actions :math:`G(s)`,
its bias term by more than ``tie_tol`` (:data:`~secopt.base.tolerances.IMPROVE_RTOL`),
both relative. Keeping the current action otherwise makes the sequence of policies
lexicographically monotone in :math:`(g, h)` and guarantees termination (Puterman
Theorem 9.2.3); with a constant gain (a unichain policy) the first stage never switches
and this is Howard's algorithm. It stops when no state improves: the policy then
satisfies the multichain optimality equations :math:`\min_\nu Pg = g`,
:math:`\min_{\nu \in G} c + Ph = g + h` in every state, so its gain is optimal from every
start (eq. (24), Bellman_eqn, where the optimal gain is constant).

Termination in floating point
    The argument needs exact evaluations: where an LU's biases are off by their own size
    (a queue that leaves its low states once in 1e18 steps) the steps cycled. The
    evaluations are therefore accurate where a passage is long (:mod:`secopt.mdp.bias`,
    "Long passages"); and should a step return to a policy it left all the same, the
    loop stops with a :class:`~secopt.base.errors.SolverError` instead of cycling to
    its budget :data:`~secopt.base.tolerances.PI_MAX_ITER`. The bias step ranges over
    the actions whose :math:`Pg` is within ``GAIN_RTOL`` of the least; an action worse by
    less (4e-12 where the policy leaves a state with probability 1e-6) can raise the gain
    by that amount over the passage time (4e-6). A step whose gain rises anywhere is
    therefore undone and redone with the ties of the gain test at rounding level.
    A cycle whose policies share one gain to rounding is a tie, not an inaccuracy: two
    policies of a Lagrangian at its breakpoint, in a chain of two blocks coupled by 1e-9,
    whose biases (0.3 beside -1.1e8) the evaluation resolves only to 2e-8 while their
    Q-values differ by 1e-16. Each of them is optimal, and the loop stops at the one it
    returned to.

:func:`improve_policy` is also the LP's crossover step (:mod:`secopt.solvers.average.crossover`).
"""

from __future__ import annotations

import hashlib
import time

import numpy as np

from secopt.base.errors import SolverError
from secopt.base.tolerances import (
    GAIN_RTOL,
    IMPROVE_RTOL,
    PI_MAX_ITER,
    ROUNDING_KAPPA,
    UNIT_ROUNDOFF,
)
from secopt.mdp.bias import gain_and_bias, unichain_step
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, check_policy, evaluate_policy, law_evaluation
from secopt.mdp.objective import Objective
from secopt.solvers.result import SolverInfo, StationaryResult, stationary_result

__all__ = ["improve_policy", "is_optimal", "policy_iteration", "pi_result"]


def improve_policy(
    model: MDP,
    policy: np.ndarray,
    cost: np.ndarray,
    objective: Objective,
    *,
    frozen: np.ndarray | None = None,
    tie_tol: float = IMPROVE_RTOL,
    max_iter: int = PI_MAX_ITER,
) -> tuple[np.ndarray, Evaluation, np.ndarray, int, np.ndarray]:
    """Howard iterations from ``policy`` until no state improves.

    Parameters
    ----------
    cost : (L,) ndarray
        Pair costs to minimise (e.g. a Lagrangian); ``objective`` only scales the solves.
    frozen : (S,) bool array, optional
        States whose action distribution must not change.

    Returns
    -------
    policy, evaluation, h, iterations, changed_states
    """
    pol = np.array(policy, dtype=float)
    weight = model.magnitude(objective)
    changed = np.zeros(model.n_states, dtype=bool)
    reference = None
    seen: dict[bytes, int] = {}  # each policy's step
    gains: list[tuple[float, float]] = []  # each step's (least, largest) gain
    last = None  # the previous policy and its (gain, bias, evaluation)
    for it in range(1, max_iter + 1):
        g, h, ev, reference = _gain_and_bias(model, pol, cost, objective, weight, reference)
        tight = False
        if last is not None and np.any(g > last[1] + GAIN_RTOL * _gain_scale(last[1], cost)):
            # the gain rose: the bias step took an action tied in gain only within
            # GAIN_RTOL (module docstring, "Termination"); redo the step with exact ties
            pol, (g, h, ev), tight = last[0], last[1:], True
        key = hashlib.blake2b(pol.tobytes(), digest_size=16).digest()
        if key in seen and not tight:  # exact steps never return to a policy (docstring)
            if _tied(gains[seen[key] :]):  # a cycle of tied policies: this one is optimal
                return pol, ev, h, it, changed
            raise SolverError(
                f"policy iteration returned to a policy it had left (step {it}): the "
                "evaluations of this model are not accurate enough to order its policies; "
                "use method 'lp'"
            )
        seen.setdefault(key, len(gains))
        gains.append((float(g.min()), float(g.max())))
        better, q = _improvable(model, pol, cost, g, h, tie_tol, tight)
        if frozen is not None:
            better &= ~frozen
        if not better.any():
            return pol, ev, h, it, changed
        last = (pol.copy(), g, h, ev)
        idx = np.flatnonzero(better)
        first = model.greedy_pairs(q)
        pol[idx] = 0.0
        pol[idx, model.action_of[first[idx]]] = 1.0
        changed[idx] = True
    raise SolverError(f"policy iteration did not terminate within {max_iter} iterations")


def _tied(cycle: list[tuple[float, float]]) -> bool:
    """Whether the policies of a cycle have one gain to rounding (``ROUNDING_KAPPA``
    ulps of the largest): a Lagrangian at its breakpoint, whose biases differ by less
    than the evaluation resolves (module docstring, "Termination")."""
    lo = min(g[0] for g in cycle)
    hi = max(g[1] for g in cycle)
    return hi - lo <= ROUNDING_KAPPA * UNIT_ROUNDOFF * max(1.0, abs(lo), abs(hi))


def _gain_and_bias(model: MDP, pol, cost, objective: Objective, weight, reference):
    """``(gain, bias, evaluation, likeliest state)`` of ``pol``: one factorisation for a
    unichain policy (:func:`~secopt.mdp.bias.unichain_step`, ``reference`` eliminated
    last, its law the evaluation), else the multichain equations with the standard
    evaluation."""
    step = unichain_step(model, pol, cost, weight, reference)
    if step is None:  # multichain, or a law that needs the careful path
        ev = evaluate_policy(model, pol, objective, weight=weight)
        g, h = gain_and_bias(model, pol, cost, weight, ev)
        return g, h, ev, reference
    law, gain, h, cls = step
    ev = law_evaluation(model, pol, law, cls)
    return np.full(model.n_states, gain), h, ev, int(law.argmax())


def _gain_scale(g: np.ndarray, cost: np.ndarray) -> float:
    """What a gain difference is relative to (``GAIN_RTOL``): the largest gain, and at
    least the evaluation's rounding of the costs in it (``ROUNDING_KAPPA`` ulps of the
    largest cost, in units of ``GAIN_RTOL``). A cheap class the other states reach
    rarely has gains far below the costs: 1e-4 beside costs of 100, where reaching it
    through an exit of 1e-6 improves ``P g`` by 1e-10, which a scale of ``max(1, |g|)``
    hid (hypothesis found it)."""
    floor = ROUNDING_KAPPA * UNIT_ROUNDOFF / GAIN_RTOL * float(np.max(np.abs(cost), initial=0.0))
    return max(float(np.max(np.abs(g))), floor)


def _improvable(model: MDP, pol, cost, g, h, tie_tol: float, tight: bool = False):
    """The states a Howard step improves (Puterman §9.2: first the gain, then among the
    gain-optimal actions the bias), and the pair Q-values of the bias step. The bias step
    takes the actions whose ``P g`` is within ``GAIN_RTOL`` of the least, or with ``tight``
    within its rounding only (``ROUNDING_KAPPA`` ulps)."""
    q = cost + model.expected(h)
    if g.min() == g.max():
        # one gain g (a unichain policy): every row of P sums to one within ROW_SUM_ATOL,
        # far inside GAIN_RTOL, so P g = g for every action and the gain test passes all
        better = np.zeros(model.n_states, dtype=bool)
        cur = model.policy_average(pol, q)  # q is finite: no action is masked
    else:
        pg = model.expected(g)
        best_g = model.state_min(pg)
        slack_g = GAIN_RTOL * _gain_scale(g, cost)
        better = best_g < model.policy_average(pol, pg) - slack_g
        if tight:
            slack_g = ROUNDING_KAPPA * UNIT_ROUNDOFF * max(1.0, float(np.max(np.abs(g))))
        q = np.where(pg <= best_g[model.state_of] + slack_g, q, np.inf)
        cur = model.policy_average(pol, np.where(np.isfinite(q), q, 0.0))
    best = model.state_min(q)
    scale = np.maximum(np.abs(cur), np.maximum(np.abs(best), 1.0))
    return better | (best < cur - tie_tol * scale), q


def is_optimal(
    model: MDP,
    policy: np.ndarray,
    objective: Objective,
    *,
    reference: int | None = None,
    tie_tol: float = IMPROVE_RTOL,
) -> bool:
    """Whether ``policy`` satisfies the average-cost optimality equations in every state:
    one Howard step (:func:`improve_policy`'s test) improves no state. One factorisation
    for a unichain policy (``reference``, a likely state, is eliminated last:
    :func:`~secopt.mdp.bias.unichain_step`); no evaluation of the untruncated model.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m, obj = known_model(s, Channel(0.6, 0.5), N=6), Objective.information_tradeoff(0.7)
    >>> is_optimal(m, pi_result(m, obj).policy, obj), is_optimal(m, m.deterministic(np.zeros(m.n_states, int)), obj)
    (True, False)
    """
    pol = check_policy(model, policy)
    cost = model.cost(objective)
    g, h, _, _ = _gain_and_bias(model, pol, cost, objective, model.magnitude(objective), reference)
    return not np.any(_improvable(model, pol, cost, g, h, tie_tol)[0])


def policy_iteration(
    model: MDP,
    objective: Objective,
    *,
    initial: np.ndarray | None = None,
    max_iter: int = PI_MAX_ITER,
) -> tuple[np.ndarray, Evaluation, np.ndarray, int]:
    """Howard policy iteration on the model: ``(policy, evaluation, bias, steps)``.

    The building block of :func:`pi_result` and of the loops that need many optima
    (frontiers, multiplier searches); it asks no extension for the model's values.
    ``initial`` defaults to the actions of the model's hint ``initial_actions`` (a
    domain's unichain start) or, for a model without one, to the greedy policy of the
    costs.
    """
    hinted = model.hint("initial_actions") if initial is None else None
    cost = model.cost(objective)
    if initial is None and hinted is None:
        start = model.deterministic(model.action_of[model.greedy_pairs(cost)])
    elif initial is None:
        start = model.deterministic(hinted)
    else:
        start = check_policy(model, initial, "initial")
    pol, ev, h, it, _ = improve_policy(model, start, cost, objective, max_iter=max_iter)
    return pol, ev, h, it


def pi_result(
    model: MDP,
    objective: Objective,
    *,
    initial: np.ndarray | None = None,
    max_iter: int = PI_MAX_ITER,
) -> StationaryResult:
    """The average-cost answer of policy iteration (:func:`policy_iteration`): the
    ``pi`` method of :mod:`secopt.solvers.table`.

    Parameters
    ----------
    initial : (S, n_actions) array, optional
        Starting policy (default: the model's hint ``initial_actions`` where it offers
        one, else the greedy policy of the costs).
    max_iter : int
        Howard-step budget (default :data:`~secopt.base.tolerances.PI_MAX_ITER`); exceeding it raises
        :class:`SolverError`.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> r = pi_result(known_model(s, Channel(0.6, 0.5), N=10), Objective.information_tradeoff(0.7))
    >>> r.status, r.converged
    ('optimal', True)
    """
    t0 = time.perf_counter()
    pol, ev, h, it = policy_iteration(model, objective, initial=initial, max_iter=max_iter)
    one_class = ev.closed_classes == 1  # the gain is one number: no multichain equations
    return stationary_result(
        model=model,
        policy=pol,
        evaluation=ev,
        objective=objective,
        method="pi",
        solver=SolverInfo("pi", "converged", 0.0, time.perf_counter() - t0),
        converged=True,
        iterations=it,
        values=h,
        gain=np.full(model.n_states, ev.value(objective)) if one_class else None,
    )
