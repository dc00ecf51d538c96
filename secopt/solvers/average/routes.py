r"""How each average-cost method answers any finite model: the runs of the method table.

``pi``
    Multichain Howard policy iteration (:mod:`secopt.solvers.average.pi`), exact on every
    model, multichain included. Where a policy it reaches has a bias past the
    floating-point range (:class:`~secopt.base.errors.BiasOverflowError`: a queue whose
    chain drifts back from its top once in 1e400 steps), it starts again from the greedy
    policy of relative value iteration's sweeps, :data:`RESTART_SWEEPS` of them, then four
    times as many, until a start's iteration ends or the sweeps meet RVI's rule; a note
    says so. Near the optimum the biases are those of good policies, which drift back.
``rvi``
    Relative value iteration (:mod:`secopt.solvers.average.rvi`); it needs a constant
    optimal gain and refuses a model whose gain depends on the start, naming ``pi`` and
    ``lp``.
``lp``
    The unichain occupation LP (:mod:`secopt.solvers.average.lp`) minimises over every
    stationary occupation measure, so a closed set the start cannot reach (an absorbing
    corner) would give a value no policy attains from the start. Where some policy has a
    recurrent class among the states the start cannot reach
    (:func:`secopt.mdp.structure.closed_core`), it therefore runs on the states the start
    can reach under some policy, and its policy is extended to the others by multichain
    policy iteration with the reached states frozen. Where even there the exact value
    of its crossed-over policy lies above the LP's value (the start reaches several
    closed classes and cannot choose the best: two absorbing states it falls into with
    probability 1/2 each; or the LP's tolerance hides a coupling of 1e-9), that policy is
    the answer: the crossover polishes it by multichain policy iteration, so it satisfies
    the multichain optimality equations in every state and is optimal from the start
    (Puterman Theorem 9.2.6), and a note gives the LP's value. A constrained design
    whose unichain answer fails or whose duality certificate does goes to the multichain
    LP of Puterman §9.3 (:mod:`secopt.solvers.average.multichain_lp`). A model whose
    extension says no (hint ``multichain_lp = False``: the paper's counter models, whose
    costs span 1e40, which the unscaled multichain LP cannot resolve) keeps the unichain
    LP's error.
``all``
    The LP, policy iteration and, where the optimal gain is constant, RVI, required to
    agree (:func:`secopt.solvers.crosscheck.crosscheck`); where RVI refuses (a span still
    shrinking too slowly for its rule after its restart) the LP and PI, with RVI's reason in a note; with
    constraints the certified LP, whose duality certificate is the independent check.

Every answer carries the gain of its policy in every state (``gain``), which differs
across states where the optimal gain does.
"""

from __future__ import annotations

import numpy as np

from secopt.base.errors import BiasOverflowError, SolverError
from secopt.base.tolerances import DUALITY_GAP_TOL
from secopt.mdp.bias import gain_and_bias
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import reachable, recurrent_classes
from secopt.mdp.objective import Objective, bound_rows
from secopt.mdp.structure import closed_core
from secopt.solvers.average.cmdp.certify import bounds_of, duality_check
from secopt.solvers.average.lp import UnattainedValue, lp_result
from secopt.solvers.average.multichain_lp import solve_multichain_lp
from secopt.solvers.average.pi import improve_policy, pi_result
from secopt.solvers.average.rvi import TAU, bellman_q, relative_sweeps, rvi_result
from secopt.solvers.crosscheck import crosscheck
from secopt.solvers.parts import merge_equalities
from secopt.solvers.result import StationaryResult, stationary_result

__all__ = ["run_pi", "run_rvi", "run_lp", "run_all", "with_gain", "RESTART_SWEEPS"]

#: RVI sweeps before policy iteration's first restart (module docstring, ``pi``); each
#: further restart sweeps four times as far, at most :data:`RESTART_MAX_SWEEPS` in all
RESTART_SWEEPS = 64
RESTART_MAX_SWEEPS = 65_536


def run_pi(model: MDP, objective: Objective, constraints=(), **options) -> StationaryResult:
    """The ``pi`` method (module docstring)."""
    try:
        return with_gain(pi_result(model, objective, **options), objective)
    except BiasOverflowError as exc:
        first = exc
    cost = model.cost(objective)
    h, swept, target = np.zeros(model.n_states), 0, RESTART_SWEEPS
    converged = False
    while not converged and swept < RESTART_MAX_SWEEPS:
        h, spans, _, converged = relative_sweeps(model, cost, h, target - swept)  # transformed
        swept += len(spans)
        q = bellman_q(model, cost, (1.0 - TAU) * h)  # untransformed, as rvi_result's greedy
        start = model.deterministic(model.action_of[model.greedy_pairs(q)])
        try:
            res = pi_result(model, objective, **{**options, "initial": start})
        except BiasOverflowError:
            target *= 4
            continue
        note = (
            "policy iteration reached a policy whose bias is past the floating-point range, "
            f"so it started again from the greedy policy of {swept} RVI sweeps"
        )
        return with_gain(res.replace(notes=res.notes + (note,)), objective)
    raise first


def run_rvi(model: MDP, objective: Objective, constraints=(), **options) -> StationaryResult:
    """The ``rvi`` method (module docstring): its optimal gain is constant."""
    res = rvi_result(model, objective, **options)
    return res.replace(gain=np.full(model.n_states, res.truncated.objective))


def run_lp(model: MDP, objective: Objective, constraints=(), **options) -> StationaryResult:
    """The ``lp`` method (module docstring)."""
    support = model.start if model.initial is None else np.flatnonzero(model.initial > 0)
    seen = np.zeros(model.n_states, dtype=bool)
    seen[reachable(model.P_states, support)] = True
    if seen.all() or not closed_core(model, ~seen).any():  # no class the start cannot reach
        return with_gain(_lp(model, objective, constraints, options), objective)
    res = _lp(_restricted(model, seen), objective, constraints, options)
    pol = np.zeros((model.n_states, model.n_actions))
    pol[seen] = res.policy
    cost = model.cost(objective)
    greedy = model.deterministic(model.action_of[model.greedy_pairs(cost)])
    pol[~seen] = greedy[~seen]
    pol, ev, h, steps, _ = improve_policy(model, pol, cost, objective, frozen=seen)
    note = (
        f"the LP ran on the {int(seen.sum())} of {model.n_states} states the start can reach; "
        "the others take the actions of multichain policy iteration"
    )
    full = stationary_result(
        model=model,
        policy=pol,
        evaluation=ev,
        objective=objective,
        method=res.method,
        solver=res.solver,
        status=res.status,
        iterations=res.iterations + steps,
        values=h,
        bounds=res.bounds,
        basis=res.basis,
        certificate=res.certificate,
        notes=res.notes + (note,),
    )
    return with_gain(full, objective)


def _lp(model: MDP, objective: Objective, cons, options) -> StationaryResult:
    """The unichain LP, or the multichain LP where its answer is not attained from the
    start or (with bounds) fails or is not certified (module docstring)."""
    allowed = model.hint("multichain_lp", True)
    try:
        res = lp_result(model, objective, cons, **options)
        if not cons or not allowed or res.certificate is None:
            return res
        if res.certificate.gap <= DUALITY_GAP_TOL:
            return res
        why = f"its duality gap is {res.certificate.gap:.2g}"
    except UnattainedValue as exc:
        if not allowed or exc.result is None:
            raise
        return _unattained(exc)
    except SolverError as exc:
        if not cons or not allowed:
            raise
        why = str(exc)
    rows = bound_rows(cons)
    try:
        res, mu = solve_multichain_lp(model, objective, rows)
    except SolverError as exc:
        raise SolverError(f"{exc} (the unichain LP: {why})") from None
    cert = duality_check(model, objective, rows, res.truncated.objective, mu)
    bounds = bounds_of(rows, mu, res.truncated.metrics, res.metrics, res.truncated.objective)
    return res.replace(bounds=merge_equalities(bounds), certificate=cert)


def _unattained(exc: UnattainedValue) -> StationaryResult:
    """The crossed-over policy when the unichain LP's value lies below it: that policy
    satisfies the multichain optimality equations in every state (the crossover polishes
    by multichain PI), so it is optimal from the start; the LP's value was the least gain
    over the classes, or its tolerance on the slowest passages."""
    note = f"{exc}; that policy, polished by multichain PI, is the answer"
    return exc.result.replace(notes=exc.result.notes + (note,))


def _restricted(model: MDP, keep: np.ndarray) -> MDP:
    """The model on the states ``keep`` (closed under every action), renumbered."""
    index = -np.ones(model.n_states, dtype=np.int64)
    index[keep] = np.arange(int(keep.sum()))
    pairs = keep[model.state_of]
    P = model.P[np.flatnonzero(pairs)][:, np.flatnonzero(keep)]
    initial = None if model.initial is None else model.initial[keep]
    return MDP(
        n_states=int(keep.sum()),
        state_of=index[model.state_of[pairs]],
        action_of=model.action_of[pairs],
        P=P,
        metrics={m: v[pairs] for m, v in model.metrics.items()},
        start=int(index[model.start]),
        actions=model.actions,
        initial=initial,
    )


def run_all(model: MDP, objective: Objective, constraints=()) -> StationaryResult:
    """The ``all`` method (module docstring)."""
    lp = run_lp(model, objective, constraints)
    if constraints:
        note = "RVI and PI do not apply to constraints; the duality certificate is the check"
        return lp.replace(method="all", notes=lp.notes + (note,))
    pi = run_pi(model, objective)
    others, notes = (pi,), ()
    if np.ptp(pi.gain) > 1e-9 * max(1.0, float(np.max(np.abs(pi.gain)))):
        notes = ("the optimal gain depends on the start (multichain): RVI does not apply",)
    else:
        try:
            others = (run_rvi(model, objective), pi)
        except SolverError as exc:  # a chain too slow for its rule: it says why
            notes = (f"RVI refused, so LP and PI are cross-checked: {exc}",)
    return lp.replace(
        method="all",
        crosscheck=crosscheck(lp, *others, objective=objective),
        notes=lp.notes + notes,
    )


def with_gain(res: StationaryResult, objective: Objective) -> StationaryResult:
    """``res`` with the gain of its policy in every state: one number where the policy's
    chain has one closed class, else the multichain evaluation equations. A randomized
    constrained policy keeps its gain from the start (its ``objective``); a result whose
    method found it (policy iteration's unichain evaluation) keeps it."""
    if res.bounds or res.gain is not None:
        return res
    model = res.model
    if len(recurrent_classes(model.policy_matrix(res.policy))) == 1:
        return res.replace(gain=np.full(model.n_states, res.truncated.objective))
    cost, weight = model.cost(objective), model.magnitude(objective)
    g, _ = gain_and_bias(model, res.policy, cost, weight)
    return res.replace(gain=g)
