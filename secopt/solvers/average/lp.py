r"""Average-cost problems by the occupation-measure LP: one call, an exact or certified answer.

:func:`lp_result` runs the scaled LP (:mod:`secopt.solvers.backends.scaled_lp`: Clarabel
directly, HiGHS with ``solver="HIGHS"``, other solvers through cvxpy), extracts and
completes the policy by the Howard crossover
(:mod:`secopt.solvers.average.crossover`), and

* without constraints, checks the LP's own value against the exact value of the returned
  policy (:func:`secopt.mdp.evaluate.evaluate_policy`), which is the ``objective``: the
  crossover only improves, so the exact value may lie below the LP's, never above it by
  more than ``value_rtol``, and the policy satisfies the Bellman optimality conditions;
* with constraints, hands the interior point to :func:`secopt.solvers.average.cmdp.certify.certify`, which
  makes it basic (purification), refines the multipliers and certifies the answer by the
  duality gap; the LP's own value is only a starting point there (on badly truncated
  problems it can be off by 1e-3).

Where the model's extension offers a smaller model of the same problem (a coarser truncation),
the LP is solved on that one first and the full model only gets the Howard steps
(:mod:`secopt.solvers.average.successive`, the default; ``successive=False`` solves the full
LP): at N = 200 on the paper's model the LP runs on 1,681 states instead of 40,401, and the
answer is the full LP's, or the full LP runs when the coarse model did not decide it. A
constrained design's LP only warm-starts the exact dual ascent, so it is solved on the coarse
model too.

Solver tolerance
----------------
Without metric constraints the crossover, not the interior-point tolerance, is what makes
the answer exact: the returned policy satisfies the Bellman optimality conditions with the
exact bias, whatever interior point it started from. The IPM only has to identify the
optimal actions where the mass is resolvable, and tightening it does not do that better: on
the paper's information objective at N = 100, the policy extracted from the LP is 4.6e-11
(beta = 0.01) and 2.9e-7 (beta = 0.7) above the optimum at Clarabel's default tolerance
1e-8, 4.3e-9 and 5.8e-8 at 1e-6, and 2.2e-7 and 2.9e-7 at 1e-4, with the same number of
Howard steps (5 and 2) after it at 1e-6 and 1e-4; on a two-state Markov link, with three
power levels and for the unknown eavesdropper the Howard steps are the same at 1e-6 and 1e-4
too. Unconstrained solves therefore use :data:`CLARABEL_FAST_SETTINGS` (tolerances 1e-4, no
iterative refinement: 20-30 % fewer iterations than at 1e-6, and cheaper ones; the value
check above then allows 1e-3 between the LP's value and the exact value of its policy).
With constraints the interior point's randomization *is* the answer on resolved states,
so :data:`CLARABEL_SETTINGS` (the defaults, 1e-8) are used. A solve that does not end
``optimal``, or whose value fails the check above, is repeated with
:data:`CLARABEL_SETTINGS` and every coefficient (``drop_tol = 0``), and with constraints
once more with magnitudes of the objective alone (a loose budget on a fast-growing metric
can dominate them), and last unscaled (magnitudes that span 1e45, from costs of 1e-45
beside 1, are more than Clarabel resolves; without bounds, "infeasible" is such a
failure), before anything is reported; ``solver.stats["first_attempt_error"]`` says why.

Factorisation
-------------
Clarabel factorises the KKT system with QDLDL or faer (its default, a supernodal
factorisation that pivots on the values), and neither is the faster on every model (measured
at the same iterations): on the unknown eavesdropper faer takes 2.4 s against 6.2-8.1 s at N
= 10 and 7.9 s against 99 s at N = 11, where the factors fill in; on a Markov link with
three channel states faer takes 11.5 s against 2.0 s at N = 60 (35 s against 6.6 s at N =
100), where its pivoting costs more than the fill saves; on the known eavesdropper with an
i.i.d. or two-state link they are within 10 %. Unless ``settings`` are given, QDLDL is used,
or the factorisation a model's extension suggests (:meth:`secopt.mdp.core.MDP.hint`
``"kkt_method"``: the unknown eavesdropper's models suggest faer).

Size
----
The factorisation grows much faster than the model: 35 s and 1 GB at 106,483 states
(unknown eavesdropper, N = 12), more than 400 s and 2.2 GB at 229,362 (N = 13). The LP
is therefore never run on more than :data:`LP_MAX_STATES` states: a larger model is
solved on its coarse model (:mod:`secopt.solvers.average.successive`), and where the coarse
model does not decide the answer, or the model offers none, :func:`lp_result` raises an
:class:`~secopt.base.errors.InputError` naming RVI instead of starting the full LP. The
method table (:func:`secopt.solvers.table.lp_too_large`) runs an explicit ``lp`` on a model that
offers a coarsening up to :data:`SUCCESSIVE_LP_MAX_STATES` states (the unknown
eavesdropper at N = 13 in 2.6-4.1 s and at N = 14, 491,505 states, in 18 s and 0.8 GB).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from secopt.base import validate
from secopt.base.errors import InfeasibleError, InputError, SolverError
from secopt.base.tolerances import MASS_TOL
from secopt.mdp.core import MDP
from secopt.mdp.objective import BoundRow, Constraint, Objective, bound_rows
from secopt.solvers.average.cmdp import certify as cmdp
from secopt.solvers.average.crossover import crossover
from secopt.solvers.average.successive import coarse_warm_start, solve_successive
from secopt.solvers.backends.adapters import checked_solver, solve_scaled_dual
from secopt.solvers.backends.scaled_lp import DROP_TOL, LP_STATUS
from secopt.solvers.result import SolverInfo, StationaryResult, stationary_result

__all__ = [
    "lp_result",
    "UnattainedValue",
    "LP_OPTIONS",
    "CLARABEL_SETTINGS",
    "CLARABEL_FAST_SETTINGS",
    "LP_MAX_STATES",
    "SUCCESSIVE_LP_MAX_STATES",
]


class UnattainedValue(SolverError):
    """The unichain LP's value lies below the exact value of its polished policy
    (:func:`lp_result`); ``result`` holds that policy's answer, which satisfies the
    multichain optimality equations in every state."""

    def __init__(self, message: str, result: StationaryResult | None = None):
        super().__init__(message)
        self.result = result


#: the most states the LP is run on (module docstring, "Size")
LP_MAX_STATES = 150_000
#: the most states of a model that offers a coarsening on which an explicit ``lp`` runs
SUCCESSIVE_LP_MAX_STATES = 500_000

#: Clarabel settings with metric constraints, and the fallback: Clarabel's own defaults
#: (gap and feasibility tolerances 1e-8, iterative refinement on) with the QDLDL
#: factorisation, replaced by the one the model's extension suggests (module docstring,
#: "Factorisation")
CLARABEL_SETTINGS: dict = {"max_iter": 500, "direct_solve_method": "qdldl"}

#: Clarabel settings without metric constraints (see "Solver tolerance" above)
CLARABEL_FAST_SETTINGS: dict = {
    "max_iter": 500,
    "direct_solve_method": "qdldl",
    "tol_gap_abs": 1e-4,
    "tol_gap_rel": 1e-4,
    "tol_feas": 1e-4,
    "iterative_refinement_enable": False,
}


def _settings(value, name):
    validate.mapping(value, name)
    for k in value:
        if not isinstance(k, str):
            raise InputError(f"{name} keys must be strings, found {k!r}")
    return dict(value)


#: the keyword options of :func:`lp_result` and their checks (the method table's ``lp`` row)
LP_OPTIONS = {
    "solver": checked_solver,
    "settings": _settings,
    "mass_tol": lambda v, n: validate.real(v, n, minimum=0.0, strict_min=True),
    "value_rtol": lambda v, n: validate.real(v, n, minimum=0.0, strict_min=True, finite=False),
    "drop_tol": lambda v, n: validate.real(v, n, minimum=0.0, maximum=1e-3),
    "certify": validate.boolean,
    "successive": validate.boolean,
}


def lp_result(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] | Constraint = (),
    *,
    solver: str = "CLARABEL",
    settings: dict | None = None,
    mass_tol: float = MASS_TOL,
    value_rtol: float | None = None,
    drop_tol: float = DROP_TOL,
    certify: bool = True,
    successive: bool = True,
) -> StationaryResult:
    """The (constrained) average-cost answer of the occupation-measure LP, on the model
    as it is (the ``lp`` method of :mod:`secopt.solvers.table` restricts it to the states
    the start reaches and handles multichain models:
    :func:`secopt.solvers.average.routes.run_lp`).

    Parameters
    ----------
    model : MDP
    objective : Objective
    constraints : Constraint or sequence of Constraint
        Long-run metric bounds.
    solver : str
        ``"CLARABEL"`` (default), ``"HIGHS"`` (:mod:`secopt.solvers.backends.highs`) or cvxpy's.
    settings : dict, optional
        Solver settings, used as given (one attempt). Default for Clarabel:
        :data:`CLARABEL_FAST_SETTINGS` without constraints and :data:`CLARABEL_SETTINGS`
        with them, retried as the module docstring ("Solver tolerance") describes.
    mass_tol : float
        State mass below which the occupation measure does not determine the action.
    value_rtol : float, optional
        Unconstrained: required agreement between the LP value and the exact value of
        its policy (default: ten times the solver's relative gap tolerance, at least 1e-6).
    drop_tol : float
        Scaled coefficients below ``drop_tol`` times their row's largest are treated as
        zero (default machine epsilon; 0 keeps every entry).
    certify : bool
        With constraints: make the answer basic and certify it (default). ``False``
        returns the interior point completed by the crossover, uncertified; it only
        serves to show the truncated artefact of a problem with no finite optimum.
    successive : bool
        Without constraints: solve the LP on the coarse model the model's extension
        offers and finish with Howard steps on the full model
        (:mod:`secopt.solvers.average.successive`), falling back to the full LP when the coarse
        model did not decide the answer (default). ``False``: the full LP only.

    Returns
    -------
    StationaryResult
        With constraints: ``bounds`` (values, multipliers, activity), ``basis`` and
        ``certificate``.

    Raises
    ------
    InfeasibleError
        No policy meets the constraints; ``ranges`` gives each metric's achievable range.
    UnattainedValue
        Without constraints: the exact value of the crossed-over policy, optimal from
        every state, lies above the LP's value: the start cannot reach the LP's best
        class with probability one (a multichain model).
    SolverError
        The solver did not reach ``optimal``, its value disagrees with its policy, or a
        constrained answer could not be certified.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.5), N=10)
    >>> o = Objective.information_tradeoff(0.7)
    >>> abs(lp_result(m, o).objective - lp_result(m, o, successive=False).objective) < 1e-12
    True
    """
    opts = validate.options(
        {
            "solver": solver,
            "mass_tol": mass_tol,
            "drop_tol": drop_tol,
            "certify": certify,
            "successive": successive,
        }
        | ({} if settings is None else {"settings": settings})
        | ({} if value_rtol is None else {"value_rtol": value_rtol}),
        LP_OPTIONS,
        "method 'lp'",
    )
    constraints = tuple(constraints) if not isinstance(constraints, Constraint) else (constraints,)
    rows = bound_rows(constraints)

    def interior_point(on=model, why: str | None = None):
        if on.n_states > LP_MAX_STATES:
            raise InputError(_past_the_limit(on.n_states, on is not model, why))
        return _interior_point(on, objective, constraints, rows, opts, settings, value_rtol)

    if not rows and opts["successive"]:
        res, why = solve_successive(model, objective, interior_point, opts["mass_tol"])
        if res is not None:
            return res
        full = interior_point(why=why)
        if model.hint("coarsen") is None:
            return full
        return full.replace(solver=full.solver.with_stats(successive_fallback=why))
    if rows and opts["certify"]:

        def warm_start():
            if opts["successive"]:
                coarse = _or_none(
                    lambda: coarse_warm_start(model, interior_point, opts["mass_tol"])
                )
                if coarse is not None:
                    return coarse
            return _or_none(interior_point)

        return cmdp.certify(model, objective, constraints, warm_start=warm_start)
    return interior_point()


def _past_the_limit(n_states: int, coarse: bool, why: str | None) -> str:
    """Why the LP is not started (module docstring, "Size")."""
    reason = f"; the coarse model did not decide the answer ({why})" if why else ""
    return (
        f"the {'coarse' if coarse else 'full'} LP on {n_states:,} states is past the LP's "
        f"limit of {LP_MAX_STATES:,} "
        f"(its factorisation would take many minutes and GB){reason}; use method 'rvi' "
        "(exact on the truncated model) or a smaller truncation"
    )


def _or_none(run):
    """``run()``, or ``None`` if the LP fails or calls the bounds infeasible (the exact dual
    ascent that follows decides both)."""
    try:
        return run()
    except (SolverError, InfeasibleError):
        return None


def _interior_point(
    model, objective, constraints, rows, opts, settings, value_rtol
) -> StationaryResult:
    """The LP attempts of the module docstring ("Solver tolerance"), then the crossover."""
    t_start = time.perf_counter()
    cost = model.cost(objective)
    weight = model.magnitude(objective, constraints)
    auto = settings is None and opts["solver"] == "CLARABEL"
    sets = opts.get("settings")
    if sets is None:  # Clarabel's (module docstring); any other solver's own defaults
        sets = CLARABEL_FAST_SETTINGS if (auto and not rows) else CLARABEL_SETTINGS
        sets = sets if opts["solver"] == "CLARABEL" else {}
    attempts = [(sets, opts["drop_tol"], weight)]
    if auto and (sets is not CLARABEL_SETTINGS or opts["drop_tol"] > 0.0):
        attempts.append((CLARABEL_SETTINGS, 0.0, weight))  # the plain fallback
    if auto and rows:
        # a constrained metric far larger than the objective (a loose budget on a metric
        # that grows like rho(A)^(2n)) can dominate the magnitudes and spoil the scaling
        attempts.append((CLARABEL_SETTINGS, 0.0, model.magnitude(objective)))
    if auto and weight.max() > 1.0:  # last, unscaled (module docstring)
        attempts.append((CLARABEL_SETTINGS, 0.0, np.ones(model.n_states)))
    if auto:
        kkt = model.hint("kkt_method", "qdldl")
        attempts = [({**s_k, "direct_solve_method": kkt}, d, w) for s_k, d, w in attempts]
    failed: list[str] = []
    for k, (s_k, dtol, w) in enumerate(attempts):
        try:
            res = _solve_once(
                model,
                objective,
                rows,
                cost,
                w,
                opts["solver"],
                s_k,
                opts["mass_tol"],
                value_rtol,
                dtol,
            )
        except SolverError as exc:
            if isinstance(exc, UnattainedValue) and model.hint("multichain_lp", True):
                raise  # not the tolerances: the model (the caller solves the multichain LP)
            if k + 1 == len(attempts):
                if failed:
                    raise SolverError(
                        f"{exc} (after {len(failed)} earlier attempt(s); the first: {failed[0]})"
                    ) from None
                raise
            failed.append(str(exc))
            continue
        extra = {"first_attempt_error": failed[0]} if failed else {}
        total = time.perf_counter() - t_start
        return res.replace(solver=res.solver.with_stats(total_time_s=total, **extra))
    raise SolverError("no LP attempt was made")  # not reached: attempts is never empty


def _solve_once(
    model: MDP,
    objective: Objective,
    rows: list[BoundRow],
    cost: np.ndarray,
    weight: np.ndarray,
    solver: str,
    settings: dict,
    mass_tol: float,
    value_rtol: float | None,
    drop_tol: float,
) -> StationaryResult:
    """One LP solve, policy extraction, crossover and (unconstrained) value check."""
    sol = solve_scaled_dual(model, cost, rows, weight, solver, settings, drop_tol)
    stats = sol.stats
    if value_rtol is None:
        value_rtol = max(1e-6, 10.0 * float(settings.get("tol_gap_rel", 1e-8)))
    if sol.x is None:
        meaning = LP_STATUS.get(sol.status, sol.status)
        if meaning == "infeasible" and rows:
            ranges = {m: cmdp.metric_range(model, m) for m in sorted({r.metric for r in rows})}
            txt = "; ".join(
                f"{m} achievable in [{lo:.10g}, {hi:.10g}]" for m, (lo, hi) in ranges.items()
            )
            raise InfeasibleError(f"constraints are infeasible: {txt}", ranges)
        raise SolverError(
            f"LP solver {solver} returned status {sol.status!r} ({meaning}); "
            "the result is not trustworthy"
        )
    cx = crossover(model, objective, rows, sol, mass_tol)
    ev = cx.evaluation
    value = ev.value(objective)
    raw_obj = float(cost @ sol.x) if rows else sol.value
    scale = max(1.0, abs(value))
    if not rows and raw_obj - value > 1e3 * value_rtol * scale:
        raise SolverError(
            f"LP value {raw_obj:.12g} and the exact value {value:.12g} of its policy differ "
            f"by more than the solver accuracy allows ({value_rtol:g} relative)"
        )
    stats.update(
        lp_objective=raw_obj,
        lp_relative_gap=(raw_obj - value) / scale,
        lp_dual_objective=sol.value,
        crossover_iterations=cx.iterations,
        crossover_changed_states=cx.changed_states,
        resolved_states=int(cx.resolved.sum()),
        crossover_time_s=cx.time_s,
    )
    res = stationary_result(
        model=model,
        policy=cx.policy,
        evaluation=ev,
        objective=objective,
        method="lp",
        solver=SolverInfo(solver, sol.status, stats["setup_time_s"], stats["solve_time_s"], stats),
        converged=True,
        iterations=stats["solver_iterations"],
        values=cx.bias,
        occupation=sol.x,
    )
    res = res.replace(bounds=cmdp.bounds_of(rows, sol.mu, ev.metrics, res.metrics, value))
    if not rows and value > raw_obj + value_rtol * scale:
        raise UnattainedValue(
            f"LP value {raw_obj:.12g} lies below the exact value {value:.12g} of its "
            "crossed-over policy, which is optimal from every state: the start cannot reach "
            "the LP's best closed class with probability one, or the LP cannot resolve the "
            "chain's slowest passages",
            result=res,
        )
    return res
