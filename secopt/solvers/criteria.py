r"""One entry point for any finite MDP or CMDP and each criterion: :func:`solve`.

=================  ============================  ==========================  ==============
criterion          chosen by                     methods (default first)     constraints
=================  ============================  ==========================  ==============
average cost       neither keyword (default)     ``pi``, ``lp``, ``rvi``,    ``lp`` (default
                                                 ``all``                     with them)
discounted         ``discount=β``, 0 ≤ β < 1     ``pi``, ``lp``, ``vi``      ``lp``
finite horizon     ``horizon=K``                 ``dp``                      no
=================  ============================  ==========================  ==============

Average cost
    The default is multichain policy iteration (:mod:`secopt.solvers.average.pi`), exact on any
    model, multichain included: the result's ``gain`` holds the optimal gain of every state
    (different across states when the model is multichain) and ``objective`` the gain from
    the initial distribution. ``lp`` is the occupation-measure LP with Howard crossover
    (:mod:`secopt.solvers.average.lp`), restricted to the states the initial distribution can reach
    (where its value is the optimal gain from the start); with constraints it is the only
    method, giving the basic constrained optimum with its multipliers and duality
    certificate. ``rvi`` needs a constant optimal gain and says so otherwise. ``all`` runs
    LP, RVI and PI and requires them to agree (multichain models: LP and PI).
Discounted
    :mod:`secopt.solvers.discounted.methods`: discounted totals from the initial distribution.
Finite horizon
    Backward induction over ``K`` decisions (:mod:`secopt.solvers.finite.dp`), any action sets.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from secopt.base import validate
from secopt.base.errors import InfeasibleError, InputError, SolverError
from secopt.base.tolerances import DUALITY_GAP_TOL
from secopt.mdp.bias import gain_and_bias
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import reachable
from secopt.mdp.objective import Constraint, Objective, bound_rows
from secopt.solvers.average.cmdp.certify import bounds_of, duality_check
from secopt.solvers.average.lp import solve_lp
from secopt.solvers.average.multichain_lp import solve_multichain_lp
from secopt.solvers.average.pi import improve_policy, solve_pi
from secopt.solvers.average.rvi import solve_rvi
from secopt.solvers.crosscheck import check_forward, crosscheck
from secopt.solvers.discounted.methods import DISCOUNTED_METHODS, solve_discounted
from secopt.solvers.finish import finishes, model_objective_constraints
from secopt.solvers.finite.dp import solve_dp
from secopt.solvers.parts import merge_equalities
from secopt.solvers.result import InfeasibleResult, Result, StationaryResult, stationary_result

__all__ = ["solve", "AVERAGE_METHODS"]

#: the methods of the average-cost criterion
AVERAGE_METHODS = ("pi", "lp", "rvi", "all")


@finishes(model_objective_constraints)
def solve(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] | Constraint = (),
    *,
    discount: float | None = None,
    horizon: int | None = None,
    method: str | None = None,
    **options,
) -> Result:
    """Solve ``model`` for ``objective`` under ``constraints`` (module docstring).

    Parameters
    ----------
    model : MDP
        Any finite model (:meth:`MDP.from_arrays`, :meth:`MDP.from_pairs`, or the paper's).
    objective : Objective
        Weights of the model's metrics (any names the model has).
    constraints : Constraint or sequence of them
        Bounds on the model's metrics (average or discounted criterion).
    discount : float in [0, 1), optional
        The discounted criterion.
    horizon : int, optional
        The finite-horizon criterion with ``horizon`` decisions.
    method : str, optional
        A method of the criterion (module docstring); ``None`` picks the exact default.
    **options
        The method's options (``solve_lp``'s, ``solve_rvi``'s ...).

    Returns
    -------
    Result
        A :class:`StationaryResult` (average cost), :class:`DiscountedResult` or
        :class:`FiniteResult`; bounds no policy meets give an :class:`InfeasibleResult`
        (status ``infeasible``, each constrained metric's achievable range), returned
        rather than raised.

    Examples
    --------
    Machine replacement: wear 0..2, "keep" wears the machine (cost 0, 1, 4 per step),
    "repair" costs 2.5 and restores wear 0. Repairing at wear 1 visits wear 0 and 1 with
    probabilities 2/3 and 1/3, so the gain is 2.5/3 (repairing only at wear 2 gives 0.9):

    >>> from secopt import MDP, Objective
    >>> keep = [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]
    >>> repair = [[1.0, 0.0, 0.0]] * 3
    >>> m = MDP.from_arrays([keep, repair], {"cost": [[0, 2.5], [1, 2.5], [4, 2.5]]},
    ...                     actions=("keep", "repair"))
    >>> r = solve(m, Objective({"cost": 1.0}))
    >>> r.status, round(r.objective, 12), [m.actions[a] for a in r.policy.argmax(axis=1)]
    ('optimal', 0.833333333333, ['keep', 'repair', 'repair'])
    """
    validate.instance(model, "model", MDP)
    validate.instance(objective, "objective", Objective)
    rows = bound_rows(constraints)
    cons = (constraints,) if isinstance(constraints, Constraint) else tuple(constraints)
    model.check_metrics(list(objective.weights) + [r.metric for r in rows])
    if discount is not None and horizon is not None:
        raise InputError("give discount or horizon, not both (found both)")
    if horizon is not None:
        K = validate.integer(horizon, "horizon", minimum=1)
        if rows:
            raise InputError("constraints are supported with the average and discounted criteria")
        if method not in (None, "dp"):
            raise InputError(f"method must be 'dp' with a horizon, found {method!r}")
        return check_forward(solve_dp(model, objective, K))
    if discount is not None:
        if method is not None:
            validate.choice(method, "method", DISCOUNTED_METHODS)
        try:
            return solve_discounted(model, objective, cons, discount=discount, method=method)
        except InfeasibleError as exc:
            return InfeasibleResult.of(exc, method or "lp")
    name = validate.choice(method or ("lp" if rows else "pi"), "method", AVERAGE_METHODS)
    if rows and name != "lp":
        raise InputError(f"method {name!r} cannot handle constraints; use 'lp'")
    if rows:
        try:
            return _with_gain(_lp_on_reachable(model, objective, cons, options), objective)
        except InfeasibleError as exc:
            return InfeasibleResult.of(exc, "lp")
    if name == "pi":
        res = solve_pi(model, objective, **options)
    elif name == "rvi":
        res = solve_rvi(model, objective, **options)
    elif name == "lp":
        res = _lp_on_reachable(model, objective, cons, options)
    else:
        res = _all(model, objective)
    return _with_gain(res, objective)


def _lp_on_reachable(model: MDP, objective: Objective, cons, options) -> StationaryResult:
    """The LP on the states the start can reach under some policy, its policy extended to
    the others by multichain policy iteration with the reached states frozen.

    The unichain LP minimises over every stationary occupation measure, so a closed set the
    start cannot reach (an absorbing corner) would give a value no policy attains from the
    start. On the reachable states every recurrent class of every policy is reachable, and
    the LP's value is the optimal gain from the start (module docstring).
    """
    support = model.start if model.initial is None else np.flatnonzero(model.initial > 0)
    seen = np.zeros(model.n_states, dtype=bool)
    seen[reachable(model.P_states, support)] = True
    if seen.all() or model.tails:
        return _constrained_lp(model, objective, cons, options)
    sub = _restricted(model, seen)
    res = _constrained_lp(sub, objective, cons, options)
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
    return stationary_result(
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


def _constrained_lp(model: MDP, objective: Objective, cons, options) -> StationaryResult:
    """The occupation LP; with bounds, where its answer fails or its duality certificate
    does (a start that reaches several closed classes), the multichain LP
    (:mod:`secopt.solvers.average.multichain_lp`)."""
    try:
        res = solve_lp(model, objective, cons, **options)
        if not cons or model.tails or res.certificate is None:
            return res
        if res.certificate.gap <= DUALITY_GAP_TOL:
            return res
        unichain = f"its duality gap is {res.certificate.gap:.2g}"
    except SolverError as exc:
        if not cons or model.tails:
            raise
        unichain = str(exc)
    try:
        res, mu = solve_multichain_lp(model, objective, bound_rows(cons))
    except SolverError as exc:
        raise SolverError(f"{exc} (the unichain LP: {unichain})") from None
    rows = bound_rows(cons)
    cert = duality_check(model, objective, rows, res.truncated.objective, mu)
    bounds = bounds_of(rows, mu, res.truncated.metrics, res.metrics, res.truncated.objective)
    return res.replace(bounds=merge_equalities(bounds), certificate=cert)


def _restricted(model: MDP, keep: np.ndarray) -> MDP:
    """The model on the states ``keep`` (closed under every action), renumbered."""
    index = -np.ones(model.n_states, dtype=np.int64)
    index[keep] = np.arange(int(keep.sum()))
    pairs = keep[model.state_of]
    P = model.P[np.flatnonzero(pairs)][:, np.flatnonzero(keep)]
    initial = None if model.initial is None else model.initial[keep]
    sub = MDP(
        n_states=int(keep.sum()),
        state_of=index[model.state_of[pairs]],
        action_of=model.action_of[pairs],
        P=P,
        metrics={m: v[pairs] for m, v in model.metrics.items()},
        start=int(index[model.start]),
        actions=model.actions,
        initial=initial,
    )
    return sub


def _all(model: MDP, objective: Objective) -> StationaryResult:
    lp, pi = _lp_on_reachable(model, objective, (), {}), solve_pi(model, objective)
    g, _ = gain_and_bias(model, pi.policy, model.cost(objective), model.magnitude(objective))
    multichain = np.ptp(g) > 1e-9 * max(1.0, float(np.max(np.abs(g))))
    others = (pi,) if multichain else (solve_rvi(model, objective), pi)
    note = ("the optimal gain depends on the start (multichain): RVI does not apply",)
    return lp.replace(
        method="all",
        crosscheck=crosscheck(lp, *others, objective=objective),
        notes=lp.notes + (note if multichain else ()),
    )


def _with_gain(res: StationaryResult, objective: Objective) -> StationaryResult:
    """The result with the gain of its policy in every state."""
    model = res.model
    if res.bounds:  # a randomized constrained policy: its gain from the start is the answer
        return res
    g, _ = gain_and_bias(model, res.policy, model.cost(objective), model.magnitude(objective))
    return res.replace(gain=g)
