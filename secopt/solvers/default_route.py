r"""The average-cost default on a model that prefers no method: chosen by structure and size.

A Howard step factors :math:`I - P_\pi`; a relative-value-iteration sweep multiplies by
:math:`P` once. Which is cheaper depends on the model, and is estimated before either
runs (:func:`average_route`):

1. **Small** (at most :data:`~secopt.mdp.krylov.ITERATIVE_MIN_STATES` states): policy
   iteration. Its dense or sparse factors cost microseconds to milliseconds, and it ends
   in a handful of steps with an exact evaluation.
2. **Factors that stay sparse**: the envelope of :math:`I - P_\pi` for the greedy policy
   of the costs, estimated from sampled rows (:func:`secopt.mdp.krylov.envelope_work`),
   bounds the elimination's operations. Counter grids, queues and grid worlds, whose
   envelopes are narrow, keep policy iteration: each direct step is about as cheap as a
   few sweeps.
3. **Factors that would fill in** (a graph with no order: a user's random sparse model):
   :data:`PROBE_SWEEPS` sweeps of RVI measure how fast its span contracts (fewer where
   the span meets RVI's rule first: a dense random model's takes 14). If the sweeps
   still needed to meet the span rule (:data:`~secopt.base.tolerances.RVI_TOL`) cost fewer
   operations than :data:`PI_STEPS` iterative evaluations (each about
   :data:`EVALUATION_SWEEPS` products with :math:`P_\pi`), RVI runs on from the probe's
   values; otherwise policy iteration with GMRES evaluations
   (:mod:`secopt.mdp.krylov`). A model whose optimal gain RVI finds not constant
   (multichain) falls back to policy iteration, which answers it; policy iteration
   that reaches a policy whose bias passes the floating-point range starts again from
   RVI's sweeps (:func:`secopt.solvers.average.routes.run_pi`), and where that fails
   too the default falls back to RVI.

Discounted
    The same test of the factors decides between policy iteration and value iteration
    with the span rule (:func:`discounted_route`), whose MacQueen bounds contract at the
    chain's mixing rate, not at :math:`\beta`: 32 sweeps on a random sparse model at
    :math:`\beta = 0.99`.

Warm starts
    Where policy iteration keeps its direct steps but one step costs many sweeps (a grid
    world: an envelope of width :math:`k` on :math:`k^2` states), its start is the
    greedy policy of value-iteration sweeps from zero (transformed RVI's; discounted,
    VI's), as many as one step's envelope work buys, at most :data:`WARM_MAX_SWEEPS`,
    ended once no state's action has improved past ties (``IMPROVE_RTOL``, as policy
    iteration's own test) for :data:`WARM_STABLE` sweeps. From the costs' greedy policy
    a grid's steps only move the frontier of good actions a few cells each (55 steps on
    a 100 x 100 grid, 15 s); after 262 sweeps it takes 17 (1.7 s), and the discounted
    solve 4 instead of 32. A queue, whose step costs less than a sweep, is not warmed.

Either way the answer is certified: RVI's gain by the span bracket of its last Bellman
step, which the exact evaluation of its greedy policy must meet
(:mod:`secopt.solvers.average.rvi`), PI's by the optimality test of its last step.
``result.solver.route`` says which route ran and why; ``method=`` forces one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base.errors import SolverError
from secopt.base.tolerances import IMPROVE_RTOL, RVI_TOL
from secopt.mdp.core import MDP
from secopt.mdp.krylov import ITERATIVE_MIN_STATES, envelope_work, would_fill
from secopt.mdp.objective import Objective
from secopt.solvers.average.rvi import TAU, relative_sweeps

__all__ = [
    "Route",
    "average_route",
    "discounted_route",
    "run_chosen",
    "run_default",
    "PROBE_SWEEPS",
]

#: RVI sweeps that measure the span's contraction before the route is chosen
PROBE_SWEEPS = 24
#: policy-iteration steps assumed by the cost comparison (random models take 4 to 6)
PI_STEPS = 5
#: products with P_pi per iterative evaluation (GMRES with its refinements, and the law)
EVALUATION_SWEEPS = 150


@dataclasses.dataclass(frozen=True)
class Route:
    """The method the default runs, why, and the options it runs with."""

    method: str
    why: str
    options: dict = dataclasses.field(default_factory=dict)


def average_route(model: MDP, objective: Objective) -> Route:
    """The route of an unconstrained average-cost solve (module docstring).

    Examples
    --------
    >>> from secopt import MDP, Objective
    >>> m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    >>> average_route(m, Objective({"c": 1.0})).method
    'pi'
    """
    direct, Ppi, work, cost = _direct_route(model, objective, "I - P_pi")
    if direct is not None:
        return _warmed(model, cost, direct, work)
    h, rate, span, probed = _probe(model, cost)
    target = RVI_TOL * max(1.0, abs(span[1]))
    if span[0] <= target:  # the probe met RVI's rule already (a fast-mixing model)
        needed = 0.0
    else:
        needed = np.inf if not 0.0 < rate < 1.0 else np.log(target / span[0]) / np.log(rate)
        needed = max(float(needed), 0.0)
    rvi_ops = needed * model.P.nnz
    pi_ops = PI_STEPS * EVALUATION_SWEEPS * Ppi.nnz
    fill = f"the factors of I - P_pi would fill in (envelope work about {work:.2g})"
    if rvi_ops <= pi_ops:
        return Route(
            "rvi",
            f"{fill}, and RVI's span contracts by {rate:.3g} per sweep: about "
            f"{probed + needed:.0f} sweeps",
            {"initial": h},
        )
    return Route(
        "pi",
        f"{fill}, and RVI's span contracts only by {rate:.6g} per sweep (about "
        f"{needed:.3g} more sweeps): policy iteration with iterative (GMRES) evaluations",
    )


def _direct_route(model: MDP, objective: Objective, system: str):
    """``(route, P_pi, work, cost)``: policy iteration's route where its direct factors
    of ``system`` are cheap (a small model, or factors that stay sparse for the greedy
    policy of the costs: :func:`secopt.mdp.krylov.would_fill`), else ``None`` with the
    greedy policy's matrix and the envelope work estimated; ``cost`` the pair costs
    (``None`` for a small model, which needs none to choose)."""
    S = model.n_states
    if S <= ITERATIVE_MIN_STATES:
        why = f"{S:,} states: direct policy-iteration steps are cheap"
        return Route("pi", why), None, 0.0, None
    cost = model.cost(objective)
    greedy = model.deterministic(model.action_of[model.greedy_pairs(cost)])
    Ppi = model.policy_matrix(greedy)
    work, width = envelope_work(Ppi, np.arange(S))  # I - P_pi's pattern: P_pi's and the diagonal
    if would_fill(S, work, width):
        return None, Ppi, work, cost
    why = (
        f"the factors of {system} stay sparse (envelope work about {work:.2g}, median "
        f"width {width:.0f} of {S:,}): direct policy-iteration steps"
    )
    return Route("pi", why), Ppi, work, cost


#: value-iteration sweeps that warm policy iteration's start at most (module docstring,
#: "Warm starts"), and the sweeps its greedy policy must stay unchanged to end them
WARM_MAX_SWEEPS = 2000
WARM_STABLE = 8


def _warmed(model: MDP, cost: np.ndarray, route: Route, work: float, beta=None) -> Route:
    """``route`` (policy iteration) from the greedy policy of value-iteration sweeps
    (transformed RVI's, or with ``beta`` discounted), as many as one Howard step's
    operations ``work`` buy (at most :data:`WARM_MAX_SWEEPS`), ended once the greedy
    policy has not changed for :data:`WARM_STABLE` sweeps (module docstring, "Warm
    starts"); ``route`` itself where a Howard step costs less than that."""
    # a small model's work is 0: its P (built on first use) is not read
    budget = min(WARM_MAX_SWEEPS, int(work / max(model.P.nnz, 1))) if work > 0 else 0
    if budget <= WARM_STABLE:
        return route
    h, pairs, stable, sweeps = np.zeros(model.n_states), None, 0, 0
    while sweeps < budget and stable < WARM_STABLE:
        sweeps += 1
        q = model.expected(h)
        q *= 1.0 - TAU if beta is None else beta
        q += cost
        Th = model.state_min(q)
        if pairs is None:
            pairs = model.greedy_pairs(q)
        else:  # a state keeps its action unless another is better past ties (as PI's steps)
            better = q[pairs] > Th + IMPROVE_RTOL * np.maximum(1.0, np.abs(Th))
            stable = 0 if better.any() else stable + 1
            if not stable:
                pairs = np.where(better, model.greedy_pairs(q), pairs)
        if beta is None:  # the transformed step, referred to the start (secopt.solvers.average.rvi)
            Th += TAU * h
            Th -= Th[model.start]
        h = Th
    start = model.deterministic(model.action_of[pairs])
    why = f"{route.why}, from the greedy policy of {sweeps} value-iteration sweeps"
    return Route(route.method, why, {**route.options, "initial": start})


def _probe(model: MDP, cost: np.ndarray):
    """:data:`PROBE_SWEEPS` transformed RVI sweeps from zero, fewer where the span meets
    RVI's rule (:data:`~secopt.base.tolerances.RVI_TOL`) before: the relative values
    reached (untransformed), the span's contraction per sweep over the second half, the
    last span with the gain estimate ``(span, gain)``, and the sweeps run."""
    # where the span meets the rule first, RVI runs on from here: no rate is needed
    h, spans, gain, _ = relative_sweeps(model, cost, np.zeros(model.n_states), PROBE_SWEEPS)
    n, half = len(spans), len(spans) // 2
    if spans[-1] <= 0.0:
        rate = 0.0
    elif spans[half] <= 0.0 or n - 1 == half:
        rate = 1.0
    else:
        rate = (spans[-1] / spans[half]) ** (1.0 / (n - 1 - half))
    return (1.0 - TAU) * h, min(rate, 1.0), (spans[-1], gain), n


def discounted_route(model: MDP, objective: Objective, beta: float) -> Route:
    """The route of an unconstrained discounted solve (module docstring, "Discounted"):
    policy iteration where its direct factors are cheap, else value iteration with the
    span rule, at most :data:`VI_ROUTE_SWEEPS` sweeps before policy iteration takes over.

    Examples
    --------
    >>> from secopt import MDP, Objective
    >>> m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    >>> discounted_route(m, Objective({"c": 1.0}), 0.9).method
    'pi'
    """
    direct, _, work, cost = _direct_route(model, objective, "I - beta P_pi")
    if direct is not None:
        return _warmed(model, cost, direct, work, beta)
    return Route(
        "vi",
        f"the factors of I - beta P_pi would fill in (envelope work about {work:.2g}): value "
        f"iteration with the span rule (at most {VI_ROUTE_SWEEPS} sweeps)",
        {"max_iter": VI_ROUTE_SWEEPS},  # read at call time (a test lowers it)
    )


#: sweeps the discounted route gives value iteration before policy iteration takes over
#: (about the products with P of policy iteration's iterative evaluations)
VI_ROUTE_SWEEPS = 400


def run_default(model: MDP, objective: Objective, route: Route, runs: dict, **kwargs):
    """Run ``route`` by ``runs[route.method]`` (the table's runs, two of them), with the
    route in ``result.solver.route``. Either method's failure falls back to the other,
    which says so: RVI refuses a multichain or slowly mixing model, which policy
    iteration answers; policy iteration fails where a policy's bias passes the
    floating-point range (a queue that drifts back from its top once in 1e400 steps)
    from every start it tries, which RVI does not need; value iteration that has not met
    its rule within its sweeps leaves the discounted model to policy iteration."""
    other = next(name for name in runs if name != route.method)
    try:
        res = runs[route.method](model, objective, **route.options, **kwargs)
    except SolverError as exc:
        why = f"{route.why}; {route.method} failed ({exc}), so {other} answered"
        res = runs[other](model, objective, **kwargs)
        return res.replace(solver=res.solver.with_route(why))
    return res.replace(solver=res.solver.with_route(route.why))


def run_chosen(model: MDP, objective: Objective, discount: float | None = None):
    """The unconstrained solve by the route of the model's structure and size: average
    cost (``discount`` ``None``) or discounted (module docstring)."""
    if discount is None:
        from secopt.solvers.average.routes import run_pi, run_rvi

        route = average_route(model, objective)
        return run_default(model, objective, route, {"pi": run_pi, "rvi": run_rvi})
    from secopt.solvers.discounted.methods import run_pi, run_vi

    route = discounted_route(model, objective, discount)
    return run_default(model, objective, route, {"pi": run_pi, "vi": run_vi}, discount=discount)
