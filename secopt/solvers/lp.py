r"""Average-cost LP over occupation measures, solved by cvxpy + Clarabel.

Primal (occupation measure :math:`x(s,\nu) \ge 0`, Puterman §8.8):

.. math::
    \min_x \sum_l c_l x_l \quad\text{s.t.}\quad
    \sum_\nu x(s',\nu) = \sum_l P(s'|l)\, x_l \;\; \forall s', \qquad
    \sum_l x_l = 1, \qquad \sum_l m_{k,l}\, x_l \le b_k \;\; (k = 1..K),

a bound ``at_least`` being written :math:`-m_k x \le -b_k`. Its dual is the
value-function LP

.. math::
    \max_{g, h, \mu \ge 0}\; g - \sum_k \mu_k b_k \quad\text{s.t.}\quad
    g + h(s) - \sum_{s'} P(s'|l)\, h(s') \le c_l + \sum_k \mu_k m_{k,l} \;\; \forall l,

with :math:`h(s_0) = 0`; :math:`\mu_k` are the Lagrange multipliers of the metric
constraints and the primal :math:`x` is returned as the multipliers of the pair rows.

Numerical soundness
-------------------
Costs reach :math:`\rho(A)^{2N}` (1e47 at N = 200) while occupation masses fall like
:math:`(1-\lambda)^n`. The plain LP is therefore badly scaled in both spaces: cvxpy +
Clarabel returns ``optimal_inaccurate`` at N = 10 and fails at N >= 60. secopt solves
the dual in scaled variables. With the per-state magnitude :math:`w(s) \ge 1` of the
costs that matter (:meth:`secopt.mdp.core.MDP.magnitude`):

* unknowns :math:`h(s) = w(s)\,u(s)` (relative values grow like the costs), and
* each pair row is divided by :math:`w(s)\,\bar c` (:math:`\bar c` the largest scaled cost),

so the row of pair :math:`l` reads
:math:`g'/w(s) + u(s) - \sum_{s'} P(s'|l)\,\tfrac{w(s')}{w(s)}\,u(s') \le c_l / (w(s)\bar c)`:
all coefficients are ratios of neighbouring magnitudes (at most :math:`\rho(A)^2` on the
paper's example) and the multipliers of these rows are the cost-weighted masses
:math:`w(s)\,x_l`, i.e. each pair's contribution to the objective. Solving the dual (S + 1
unknowns, L rows) rather than the primal also halves the KKT system. On the paper's
information objective the status is ``optimal`` for N up to 300.

Negligible coefficients
-----------------------
After scaling, a transmit row of a far-out state couples it to the reset states
:math:`(0, n_e+1)` with coefficient :math:`P\,w(0, n_e+1)/w(s)`, which is below 1e-40 at
:math:`n = 200` on the paper's example, and :math:`g` enters with :math:`1/w(s)`. Such
entries change the row by less than one rounding error of its other terms (the scaled
unknowns are all of order one), yet they are what ties every row of the grid to every
column of it and fills the KKT factors. Entries below ``drop_tol`` (machine epsilon)
times the row's largest entry are therefore dropped, as LP presolvers do (HiGHS treats
entries below ``small_matrix_value`` = 1e-9 as zero). At N = 200 this removes a quarter
of the non-zeros and halves the factorization work (about 84 to 45 Mflop per iteration) with
the same iterations and the same solution; the exact evaluation and the crossover below
use the model as it is. ``solver_stats["dropped_coefficients"]`` counts them.

Policy extraction and crossover
-------------------------------
:math:`\pi(\nu|s) = x(s,\nu)/\sum_\nu x(s,\nu)` is well determined only where the mass
exceeds the solver's resolution (``mass_tol``); states far out carry masses like 1e-80,
which no double-precision LP can resolve. Those states are completed by Howard policy
improvement with the exact bias of the current policy (:mod:`secopt.solvers.pi`), on the
Lagrangian cost :math:`c + \sum_k \mu_k m_k`, keeping the resolved states fixed when
there are constraints (their randomization is the constrained optimum). Without
constraints some deterministic policy is optimal, so each resolved state first takes the
action carrying its mass (an interior point leaves residual randomization of order its
tolerance), and then every state is polished: the returned policy is deterministic and
satisfies the Bellman optimality conditions everywhere. The returned ``objective`` is the exact value of the
returned policy (:func:`secopt.mdp.evaluate.evaluate_policy`); the solver's own value is
``solver_stats["lp_objective"]``. Without constraints the two must agree to
``value_rtol`` or a :class:`~secopt.base.errors.SolverError` is raised. With constraints the
interior point's slack times the multiplier moves the value, so only a disagreement above
``1e4 * value_rtol`` is an error (above ``1e2 * value_rtol`` a note says so); the
constrained answer is made basic and certified by :mod:`secopt.solvers.design` (purification and
the duality gap), which :meth:`secopt.problem.Problem.solve` runs.

Solver tolerance
----------------
Without metric constraints the crossover, not the interior-point tolerance, is what makes
the answer exact: the returned policy satisfies the Bellman optimality conditions with the
exact bias, whatever interior point it started from. The IPM only has to identify the
optimal actions where the mass is resolvable, and tightening it does not do that better:
on the paper's information objective at N = 100, the LP policy before crossover is
1.7e-7 (beta = 0.01) to 1.9e-8 (beta = 0.7) above the optimum at Clarabel's default
tolerance 1e-8, and 5.4e-7 to 3.9e-8 at 1e-6, with the same number of Howard steps
(4 and 2) after it. Unconstrained solves therefore use :data:`CLARABEL_FAST_SETTINGS`
(tolerances 1e-6, no iterative refinement: 20-27 % fewer iterations, and cheaper ones).
With constraints the interior point's randomization *is* the answer on resolved states,
so :data:`CLARABEL_SETTINGS` (the defaults, 1e-8) are used. A solve that does not end
``optimal``, or whose value fails the check above, is repeated with
:data:`CLARABEL_SETTINGS` and every coefficient (``drop_tol = 0``), and with constraints
once more with magnitudes of the objective alone (a loose budget on a fast-growing metric
can dominate them), before anything is reported; ``solver_stats["first_attempt_error"]``
then says why.
"""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from secopt.base.errors import InfeasibleError, InputError, SolverError
from secopt.mdp.evaluate import recurrent_classes
from secopt.mdp.core import MDP
from secopt.plant.objective import Constraint, Objective
from secopt.solvers.pi import improve_policy

__all__ = ["solve_lp", "metric_range", "CLARABEL_SETTINGS", "CLARABEL_FAST_SETTINGS", "LP_STATUS"]

#: Clarabel settings with metric constraints, and the fallback: Clarabel's own defaults
#: (gap and feasibility tolerances 1e-8, iterative refinement on)
CLARABEL_SETTINGS: dict = {"max_iter": 500}

#: Clarabel settings without metric constraints (see "Solver tolerance" above)
CLARABEL_FAST_SETTINGS: dict = {
    "max_iter": 500,
    "tol_gap_abs": 1e-6,
    "tol_gap_rel": 1e-6,
    "tol_feas": 1e-6,
    "iterative_refinement_enable": False,
}

#: entries of a scaled LP row below this fraction of the row's largest are dropped
#: (see "Negligible coefficients" above)
DROP_TOL: float = float(np.finfo(float).eps)

#: cvxpy status of the *dual* LP -> meaning for the original problem
LP_STATUS = {
    "optimal": "optimal",
    "unbounded": "infeasible",  # dual unbounded <=> primal (constraints) infeasible
    "infeasible": "unbounded",  # cannot happen for a finite MDP
    "optimal_inaccurate": "inaccurate",
    "unbounded_inaccurate": "infeasible_inaccurate",
    "infeasible_inaccurate": "unbounded_inaccurate",
}


def _bound_rows(constraints) -> list[tuple[str, float, float]]:
    rows = []
    for c in constraints:
        if not isinstance(c, Constraint):
            raise InputError(f"constraints must be Constraint objects, found {type(c).__name__}")
        for sense, b in c.bounds():
            rows.append((c.metric, 1.0 if sense == "<=" else -1.0, b))
    return rows


def stationary_support(model: MDP) -> np.ndarray:
    """States that can carry stationary mass under some policy (bool mask).

    A state that no cycle of the transition graph reaches is visited at most finitely
    often under every policy (e.g. the unknown model's short-history beliefs, whose start
    state has no predecessor), so every occupation measure vanishes on it. Such states are
    peeled off layer by layer (repeatedly removing states without predecessors).
    """
    S = model.n_states
    A = sp.csr_array((np.ones(model.P.nnz), model.P.indices, model.P.indptr), shape=model.P.shape)
    E = sp.csr_array(
        (np.ones(model.n_pairs), (model.state_of, np.arange(model.n_pairs))),
        shape=(S, model.n_pairs),
    )
    G = sp.csr_array(E @ A)  # state -> state support graph
    G.data[:] = 1.0
    alive = np.ones(S, dtype=bool)
    indeg = np.asarray(G.sum(axis=0)).ravel()
    while True:
        src = alive & (indeg <= 0.5)
        if not src.any():
            return alive
        alive &= ~src
        indeg = indeg - G.T @ src.astype(float)


def _drop_negligible(A: sp.csr_array, drop_tol: float) -> tuple[sp.csr_array, int]:
    """Zero the entries of each row below ``drop_tol`` times the row's largest entry."""
    if drop_tol <= 0.0 or A.nnz == 0:
        return A, 0
    absA = abs(A)
    rowmax = absA.max(axis=1).toarray().ravel()
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    small = absA.data < drop_tol * rowmax[rows]
    n_small = int(small.sum())
    if n_small:
        A = A.copy()
        A.data[small] = 0.0
        A.eliminate_zeros()
    return A, n_small


def _solve_dual(
    model: MDP,
    cost: np.ndarray,
    bounds,
    weight: np.ndarray,
    solver: str,
    settings,
    drop_tol: float = DROP_TOL,
):
    S, L = model.n_states, model.n_pairs
    support = stationary_support(model)
    ref = model.start if support[model.start] else int(np.flatnonzero(support)[0])
    pair_ok = support[model.state_of]
    ws_all = weight[model.state_of]
    E = sp.csr_array((np.ones(L), (np.arange(L), model.state_of)), shape=(L, S))
    G = sp.diags_array(1.0 / ws_all) @ (E - model.P) @ sp.diags_array(weight)
    keep = support & (np.arange(S) != ref)
    G = sp.csc_array(sp.csr_array(G)[pair_ok])[:, keep]
    ws = ws_all[pair_ok]
    cost = cost[pair_ok]
    cs = cost / ws
    cscale = max(float(np.max(np.abs(cs))), 1e-300)
    nu = int(keep.sum())
    K = len(bounds)
    # one matrix [G, 1/w, -M] for the unknowns z = (u, g, mu)
    blocks = [G, sp.csc_array((1.0 / ws)[:, None])]
    if K:
        Mk = np.column_stack([sig * model.metrics[m][pair_ok] / ws for m, sig, _ in bounds])
        blocks.append(sp.csc_array(-Mk))
    Afull, n_dropped = _drop_negligible(sp.csr_array(sp.hstack(blocks)), drop_tol)
    z = cp.Variable(nu + 1 + K)
    rhs = cs / cscale
    cons = [Afull @ z <= rhs]
    obj = z[nu]
    if K:
        bvec = np.array([sig * b for _, sig, b in bounds])
        cons.append(z[nu + 1 :] >= 0)
        obj = z[nu] - bvec @ z[nu + 1 :]
    con = cons[0]
    prob = cp.Problem(cp.Maximize(obj), cons)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy's "may be inaccurate": we raise
        try:
            prob.solve(solver=solver, **settings)
        except cp.error.SolverError as exc:
            raise SolverError(f"LP solver {solver} failed: {exc}") from None
    wall = time.perf_counter() - t0
    st = prob.solver_stats
    info = {
        "name": solver,
        "status": prob.status,
        "solve_time_s": float(st.solve_time) if st.solve_time is not None else wall,
        "setup_time_s": wall - (float(st.solve_time) if st.solve_time is not None else 0.0),
        "solver_iterations": st.num_iters,
        "lp_states": int(support.sum()),
        "dropped_coefficients": n_dropped,
    }
    if prob.status != "optimal":
        return None, info
    x = np.zeros(L)
    x[pair_ok] = np.clip(np.asarray(con.dual_value, dtype=float), 0.0, None) / ws
    h = np.zeros(S)
    zv = np.asarray(z.value, dtype=float)
    h[keep] = weight[keep] * zv[:nu] * cscale
    mult = None if not K else np.maximum(zv[nu + 1 :], 0.0) * cscale  # mu >= 0 up to noise
    return {"x": x, "h": h, "value": float(prob.value) * cscale, "mu": mult}, info


def metric_range(model: MDP, metric: str) -> tuple[float, float]:
    """Smallest and largest long-run value of ``metric`` over all stationary policies.

    Computed by exact policy iteration (:func:`secopt.solvers.pi.solve_pi`): an unconstrained
    single-metric optimum is deterministic, and PI is robust where an LP maximising a
    metric that grows like rho(A)^(2N) is not.
    """
    from secopt.solvers.pi import solve_pi

    lo = solve_pi(model, Objective({metric: 1.0})).metrics[metric]
    hi = solve_pi(model, Objective({metric: -1.0})).metrics[metric]
    return lo, hi


def solve_lp(
    model: MDP,
    objective: Objective,
    constraints: tuple[Constraint, ...] | list = (),
    *,
    solver: str = "CLARABEL",
    settings: dict | None = None,
    mass_tol: float = 1e-9,
    value_rtol: float | None = None,
    drop_tol: float = DROP_TOL,
):
    """Solve the (constrained) average-cost problem by the occupation-measure LP.

    Parameters
    ----------
    model : MDP
    objective : Objective
    constraints : sequence of Constraint
        Long-run metric bounds.
    solver : str
        cvxpy solver name (default ``"CLARABEL"``).
    settings : dict, optional
        Solver settings, used as given (one attempt). Default for Clarabel:
        :data:`CLARABEL_FAST_SETTINGS` without constraints and :data:`CLARABEL_SETTINGS`
        with them, retried as the module docstring ("Solver tolerance") describes.
    mass_tol : float
        State mass below which the occupation measure does not determine the action.
    value_rtol : float, optional
        Required agreement between the LP value and the exact value of its policy
        (default: ten times the solver's relative gap tolerance, at least 1e-6).
    drop_tol : float
        Scaled coefficients below ``drop_tol`` times their row's largest are treated as
        zero (default :data:`DROP_TOL`, machine epsilon; 0 keeps every entry).

    Returns
    -------
    SolveResult
        ``extra["multipliers"]`` lists ``(metric, sense, bound, multiplier, active)``.

    Raises
    ------
    InfeasibleError
        No policy meets the constraints; ``ranges`` gives each metric's achievable range.
    SolverError
        The solver did not reach ``optimal`` or its value disagrees with its policy.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective, solve_rvi
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), N=10)
    >>> o = Objective.information_tradeoff(0.7)
    >>> abs(solve_lp(m, o).objective - solve_rvi(m, o).objective) < 1e-12
    True
    """
    t_start = time.perf_counter()
    constraints = tuple(constraints)
    bounds = _bound_rows(constraints)
    cost = model.cost(objective)
    weight = model.magnitude(objective, constraints)
    auto = settings is None and solver.upper() == "CLARABEL"
    if settings is None:
        settings = CLARABEL_FAST_SETTINGS if (auto and not bounds) else CLARABEL_SETTINGS
    attempts = [(settings, drop_tol, weight)]
    if auto and (settings is not CLARABEL_SETTINGS or drop_tol > 0.0):
        attempts.append((CLARABEL_SETTINGS, 0.0, weight))  # the plain fallback
    if auto and bounds:
        # a constrained metric far larger than the objective (a loose budget on a metric
        # that grows like rho(A)^(2n)) can dominate the magnitudes and spoil the scaling
        attempts.append((CLARABEL_SETTINGS, 0.0, model.magnitude(objective)))
    failed = []
    for k, (sets, dtol, w) in enumerate(attempts):
        try:
            res = _solve_once(
                model, objective, bounds, cost, w, solver, sets, mass_tol, value_rtol, dtol
            )
        except SolverError as exc:
            if k + 1 == len(attempts):
                if failed:
                    raise SolverError(
                        f"{exc} (after {len(failed)} earlier attempt(s); the first: {failed[0]})"
                    ) from None
                raise
            failed.append(str(exc))
            continue
        res.solver_stats["total_time_s"] = time.perf_counter() - t_start
        if failed:
            res.solver_stats["first_attempt_error"] = failed[0]
        return res
    raise SolverError("no LP attempt was made")  # not reached: attempts is never empty


def _solve_once(
    model: MDP,
    objective: Objective,
    bounds,
    cost: np.ndarray,
    weight: np.ndarray,
    solver: str,
    settings: dict,
    mass_tol: float,
    value_rtol: float | None,
    drop_tol: float,
):
    """One LP solve, policy extraction, crossover and value check (see :func:`solve_lp`)."""
    from secopt.solvers.result import SolveResult

    sol, info = _solve_dual(model, cost, bounds, weight, solver, settings, drop_tol)
    info["settings"] = dict(settings)
    info["drop_tol"] = drop_tol
    if value_rtol is None:
        value_rtol = max(1e-6, 10.0 * float(settings.get("tol_gap_rel", 1e-8)))
    if sol is None:
        meaning = LP_STATUS.get(info["status"], info["status"])
        if meaning == "infeasible":
            ranges = {m: metric_range(model, m) for m in sorted({b[0] for b in bounds})}
            txt = "; ".join(
                f"{m} achievable in [{lo:.10g}, {hi:.10g}]" for m, (lo, hi) in ranges.items()
            )
            raise InfeasibleError(f"constraints are infeasible: {txt}", ranges)
        raise SolverError(
            f"LP solver {solver} returned status {info['status']!r} ({meaning}); "
            "the result is not trustworthy"
        )
    x = sol["x"]
    S, A = model.n_states, model.n_actions
    X = np.zeros((S, A))
    X[model.state_of, model.action_of] = x
    mass = X.sum(axis=1)
    resolved = mass > mass_tol
    pol = np.zeros((S, A))
    pol[resolved] = X[resolved] / mass[resolved, None]
    if bounds:
        pol[pol < 1e-7] = 0.0
        pol[resolved] /= pol[resolved].sum(axis=1, keepdims=True)
    else:
        # some deterministic policy is optimal: an interior point's residual randomization
        # (~1e-7 at the fast tolerance) is rounded to the action carrying the mass
        top = np.argmax(pol, axis=1)
        pol[resolved] = 0.0
        pol[resolved, top[resolved]] = 1.0
    # Lagrangian cost; unresolved states start from its greedy action w.r.t. the LP dual
    lag = cost.copy()
    if bounds:
        for (m, sig, _), mu_k in zip(bounds, sol["mu"], strict=True):
            lag += sig * mu_k * model.metrics[m]
    q = lag + model.P @ sol["h"]
    Qs = np.full((S, A), np.inf)
    Qs[model.state_of, model.action_of] = q
    greedy = np.argmin(Qs, axis=1)
    pol[~resolved] = 0.0
    pol[~resolved, greedy[~resolved]] = 1.0
    if len(recurrent_classes(model.policy_matrix(pol), model.start)) > 1:
        # the LP's values are meaningless where it has no mass: waiting there can reach a
        # closed set of its own (e.g. the truncation corner, where waiting stays put).
        # Transmitting (the last action) resets the counters with positive probability.
        pol[~resolved] = 0.0
        pol[~resolved, -1] = 1.0
    lag_obj = lagrangian_objective(objective, bounds, sol["mu"] if bounds else [])
    t_cross = time.perf_counter()
    pol, ev, h, cross_it, changed = improve_policy(
        model, pol, lag, lag_obj, frozen=resolved if bounds else None
    )
    cross_time = time.perf_counter() - t_cross
    value = ev.value(objective)
    raw = sol["value"]
    if bounds:
        raw_obj = float(cost @ x)
    else:
        raw_obj = raw
    scale = max(1.0, abs(value))
    notes = []
    if bounds:
        # interior-point policies meet active bounds only to ~1e-7, which moves the value
        # (by that slack times the multiplier); accuracy comes from secopt.solvers.design.purify
        # and the duality certificate (Problem.solve). Only a gross disagreement means the
        # LP itself failed.
        off = abs(raw_obj - value) / scale
        bad = off > 1e4 * value_rtol
        if off > 1e2 * value_rtol and not bad:
            notes.append(
                f"the interior-point policy's exact value {value:.10g} differs from the LP "
                f"optimum {raw_obj:.10g} by {off:.2g} (relative); secopt.solvers.design.purify "
                "(run by Problem.solve and the CLI) recovers a basic optimum"
            )
    else:
        # the crossover only improves (Howard): the exact value may lie below the
        # solver's, never above it; the policy is certified by the Bellman conditions
        bad = value > raw_obj + value_rtol * scale or raw_obj - value > 1e3 * value_rtol * scale
    if bad:
        raise SolverError(
            f"LP value {raw_obj:.12g} and the exact value {value:.12g} of its policy differ "
            f"by more than the solver accuracy allows ({value_rtol:g} relative)"
        )
    rec = ev.distribution > 0
    p1 = pol[:, -1]
    randomized = int(np.sum(rec & (p1 > 1e-9) & (p1 < 1 - 1e-9)))
    multipliers = []
    if bounds:
        for (m, sig, b), mu_k in zip(bounds, sol["mu"], strict=True):
            val = ev.metrics[m]
            active = abs(val - b) <= 1e-6 * max(1.0, abs(b))
            multipliers.append(
                {
                    "metric": m,
                    "sense": "<=" if sig > 0 else ">=",
                    "bound": b,
                    "multiplier": float(mu_k),
                    "active": bool(active),
                    "value": val,
                }
            )
    info.update(
        {
            "lp_objective": raw_obj,
            "lp_relative_gap": (raw_obj - value) / scale,
            "lp_dual_objective": raw,
            "crossover_iterations": cross_it,
            "crossover_changed_states": int(changed.sum()),
            "resolved_states": int(resolved.sum()),
            "crossover_time_s": cross_time,
        }
    )
    return SolveResult(
        status="optimal",
        method="lp",
        objective=value,
        metrics=ev.metrics,
        policy=pol,
        occupation=x,
        values=h,
        converged=True,
        iterations=int(info.get("solver_iterations") or 0),
        randomized_states=randomized,
        boundary_mass=ev.boundary_mass,
        distribution=ev.distribution,
        solver_stats=info,
        model=model,
        notes=tuple(notes),
        extra={"multipliers": multipliers, "lp_values": sol["h"], "gain": raw},
    )


def lagrangian_objective(objective: Objective, bounds, mu) -> Objective:
    """``objective + sum_k sigma_k mu_k metric_k`` for bound rows ``(metric, sigma, b)``."""
    w = dict(objective.weights)
    for (m, sig, _), mu_k in zip(bounds, mu, strict=True):
        w[m] = w.get(m, 0.0) + sig * float(mu_k)
    return Objective.from_weights(w)
