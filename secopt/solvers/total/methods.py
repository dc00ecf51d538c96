r"""Expected total cost until a target (``until=``): LP, policy iteration, value iteration.

For a target set :math:`T` (a label of the model, a mask or state indices), first hitting
time :math:`\tau = \min\{t \ge 0 : s_t \in T\}` and initial law :math:`\alpha`, the problem is

.. math:: \min_\pi \sum_s \alpha(s)\, v_\pi(s), \qquad
          v_\pi(s) = E^\pi_s \Big[\sum_{t < \tau} c(s_t, \nu_t)\Big],

the stochastic shortest path problem (Bertsekas and Tsitsiklis 1991; Puterman 1994, §7.2),
and PRISM's and Storm's ``R{"c"}min=? [F "target"]`` (``max`` with ``sense="max"``). A state
of :math:`T` is worth 0 (nothing is counted from the first hit on).

Paths that never reach the target
    count as :math:`+\infty` of what is minimised, or maximised: Storm's and PRISM's reading
    of ``R[F T]``. So a minimum is :math:`+\infty` in the states from which no policy reaches
    :math:`T` with probability one, and a maximum :math:`+\infty` where some policy fails to
    (both found on the graph, :mod:`secopt.mdp.reach`); such states are listed in
    ``result.infinite_states``, and a start that puts mass on one has status ``diverges``
    (a minimum of :math:`+\infty`) or ``unbounded`` (a maximum of :math:`+\infty`). Elsewhere
    the optimum is over the *proper* policies (those reaching :math:`T` with probability one)
    and it is finite unless a cycle of negative cost can be repeated on the way, which is
    refused naming the states.

On the finite states :math:`K`, with :math:`Q` the transitions among them (those into
:math:`T` dropped), the Bellman equation is :math:`v(s) = \min_\nu c(s,\nu) + \sum_{s' \in K}
Q(s'|s,\nu) v(s')` over the pairs that keep :math:`K` (all of them for a maximum).

Policy iteration (``pi``)
    From the attractor policy of :func:`~secopt.mdp.reach.prob1e` (proper by construction;
    a maximum's every policy is), exact evaluation by one sparse LU of :math:`I - Q_\pi`,
    improvement keeping the current action unless another is better by
    :data:`~secopt.base.tolerances.IMPROVE_RTOL` of the state's costs plus the Q-values'
    rounding. With non-negative costs every improved policy is proper again (a closed class
    of the new policy would have to hold a strict improvement, which its stationary law
    rules out) and values strictly decrease, so it ends (Bertsekas and Tsitsiklis 1991,
    Prop. 2); an improper improvement proves a negative cycle.
Value iteration (``vi``)
    :math:`v_{k+1} = T v_k` from the values of the proper first policy (from above: from
    below, as from :math:`v_0 = 0`, it would stop at the cost of a zero-cost loop that never
    reaches the target; from any :math:`v_0 \ge v^*` it converges to the optimum over
    proper policies, Bertsekas and Yu 2016, Prop. 3.1) until successive iterates differ by
    less than ``tol`` relative to them; the greedy policy (keeping the previous action on
    ties) is then evaluated exactly and accepted when it is proper and satisfies the
    Bellman equation to the improvement tolerance, else the tolerance is tightened.
Linear program (``lp``), the only method with constraints
    Over expected visits :math:`x(s,\nu) \ge 0` of the pairs that keep :math:`K`
    (Altman 1999, ch. 7; Puterman §7.2.7):

    .. math:: \min_x \sum c\,x \quad\text{s.t.}\quad \sum_\nu x(j,\nu) -
              \sum_{s,\nu} Q(j|s,\nu)\, x(s,\nu) = w(j)\;(j \in K), \qquad
              \sum m_k\, x \le b_k \;(\ge b_k),

    by HiGHS's dual simplex (a basic optimum). A finite :math:`x` is the occupation of a
    policy proper from the support of :math:`w`. Without constraints :math:`w` is
    :math:`\alpha` plus a uniform :math:`1/|K|`, so the duals are the optimal value of every
    state; the policy :math:`x(s,\cdot)/\sum_\nu x(s,\nu)` is evaluated exactly and polished
    by policy iteration. With constraints :math:`w = \alpha` (whose mass must lie on
    :math:`K \cup T`), the states :math:`\alpha` never reaches follow the unconstrained
    optimum, and the bound multipliers come with a duality certificate (the Lagrangian by
    policy iteration), as in the discounted LP.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import CrosscheckError, InfeasibleError, InputError, SolverError
from secopt.base.tolerances import (
    ACTIVE_RTOL,
    CROSSCHECK_RTOL,
    DUALITY_GAP_TOL,
    PI_MAX_ITER,
    UNIT_ROUNDOFF,
)
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import check_policy
from secopt.mdp.objective import BoundRow, Constraint, Objective, bound_rows, lagrangian
from secopt.solvers.parts import Bound, Crosscheck, DualityCertificate, SolverInfo, merge_equalities
from secopt.solvers.total.region import Improper, Region, listed, target_mask
from secopt.solvers.valued import TotalResult

__all__ = ["run_pi", "run_vi", "run_lp", "run_all", "target_mask", "total_values"]

#: value iteration's sweep budget and first accuracy (relative to the values)
VI_MAX_ITER = 1_000_000
VI_EPSILON = 1e-10


def _pi(region: Region, cost, initial=None, max_iter=PI_MAX_ITER):
    pol = region.first_policy() if initial is None else initial
    try:
        v = region.values(pol, cost)
    except Improper as exc:
        if initial is None:
            raise region.negative_cycle(exc.states) from None
        raise InputError(
            "initial must reach the target with probability one from every state of finite "
            f"value; it does not from {exc.states.size} state(s)"
        ) from None
    for it in range(1, max_iter + 1):
        pol, changed = region.greedy(region.q(cost, v), pol, region.slack(cost, v))
        if not changed:
            return pol, v, it
        try:
            v = region.values(pol, cost)
        except Improper as exc:
            raise region.negative_cycle(exc.states) from None
    raise SolverError(f"policy iteration (until) did not terminate within {max_iter} steps")


def _vi(region: Region, cost, tol=VI_EPSILON, max_iter=VI_MAX_ITER, initial=None):
    m, K = region.model, region.K
    pol = region.first_policy()
    if initial is None:  # from above: the proper first policy's values (module docstring)
        try:
            v = region.values(pol, cost)
        except Improper as exc:
            raise region.negative_cycle(exc.states) from None
    else:
        v = initial.copy()
    v = np.where(region.finite, v, 0.0)
    if K.size == 0:
        return _pi(region, cost)
    eps, it = tol, 0
    for it in range(1, max_iter + 1):
        new = np.where(region.finite, m.state_min(region.q(cost, v)), 0.0)
        diff = float(np.max(np.abs(new - v)))
        v = new
        if diff <= eps * max(1.0, float(np.max(np.abs(v)))):
            # greedy, keeping the proper policy's action on ties (a zero-cost loop ties)
            pol, _ = region.greedy(region.q(cost, v), pol, region.slack(cost, v))
            try:
                exact = region.values(pol, cost)
            except Improper:
                exact = None
            if exact is not None:
                _, changed = region.greedy(region.q(cost, exact), pol, region.slack(cost, exact))
                if not changed:
                    return pol, exact, it
            eps *= 1e-2
            if eps < UNIT_ROUNDOFF:
                break
    raise SolverError(
        f"value iteration (until) did not reach an optimal proper policy within {it} sweeps; "
        "use method 'pi' or 'lp', or raise max_iter"
    )


def _lp(region: Region, cost, rows: Sequence[BoundRow], weights):
    """The visits LP over the pairs that keep K: (x over all pairs, duals on K, bound
    duals), ``None`` if infeasible."""
    from scipy.optimize import linprog  # HiGHS; imported when an LP runs

    m, K = region.model, region.K
    on = np.flatnonzero(region.pairs)
    col = np.full(m.n_states, -1)
    col[K] = np.arange(K.size)
    Pk = sp.csr_array(m.P[on][:, K])
    E = sp.csr_array(
        (np.ones(on.size), (col[m.state_of[on]], np.arange(on.size))), shape=(K.size, on.size)
    )
    A_eq = sp.csr_array(E - Pk.T)
    A_ub = np.array([r.sign * m.metrics[r.metric][on] for r in rows]) if rows else None
    b_ub = np.array([r.sign * r.bound for r in rows]) if rows else None
    res = linprog(
        cost[on], A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=weights[K], bounds=(0, None),
        method="highs-ds",
    )  # fmt: skip
    if res.status == 2:
        return None
    if res.status == 3:
        raise InputError(
            "the minimum is unbounded below: a policy can repeat a cycle of negative cost "
            "before reaching the target"
        )
    if res.status != 0:
        raise SolverError(f"LP (until): HiGHS failed ({res.message})")
    x = np.zeros(m.n_pairs)
    x[on] = res.x
    values = np.zeros(m.n_states)
    values[K] = res.eqlin.marginals
    mu = -np.asarray(res.ineqlin.marginals) if rows else np.zeros(0)
    return x, values, np.maximum(mu, 0.0)


def _region(model, until, unreached) -> Region:
    return Region(model, target_mask(model, until), unreached)


def run_pi(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    until,
    unreached: float = np.inf,
    initial=None,
    max_iter: int = PI_MAX_ITER,
) -> TotalResult:
    """The total-until ``pi`` method (module docstring): from ``initial`` (a proper
    policy; default the attractor), at most ``max_iter`` steps."""
    t0 = time.perf_counter()
    region = _region(model, until, unreached)
    start = None if initial is None else check_policy(model, initial, "initial")
    pol, v, it = _pi(region, model.cost(objective), start, max_iter)
    return _result(region, objective, "pi", pol, v, it, t0)


def run_vi(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    until,
    unreached: float = np.inf,
    tol: float = VI_EPSILON,
    max_iter: int = VI_MAX_ITER,
    initial=None,
) -> TotalResult:
    """The total-until ``vi`` method (module docstring): accuracy ``tol`` relative to the
    values (tightened until the greedy policy is optimal), at most ``max_iter`` sweeps,
    from ``initial`` values (default zero)."""
    t0 = time.perf_counter()
    region = _region(model, until, unreached)
    v0 = None if initial is None else validate.array(initial, "initial", shape=(model.n_states,))
    pol, v, it = _vi(region, model.cost(objective), tol, max_iter, v0)
    return _result(region, objective, "vi", pol, v, it, t0)


def run_lp(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    until,
    unreached: float = np.inf,
) -> TotalResult:
    """The total-until ``lp`` method (module docstring), the one with constraints."""
    t0 = time.perf_counter()
    region = _region(model, until, unreached)
    rows = bound_rows(constraints)
    cost = model.cost(objective)
    alpha = model.start_distribution
    if rows and alpha[region.infinite].sum() > 0:
        raise InputError(
            "until: from the start the target may be missed (states "
            f"{listed(region, np.flatnonzero(region.infinite & (alpha > 0)))}), so the totals "
            "are infinite and no budget can be checked; change the target or the start"
        )
    if region.K.size == 0:
        return _result(region, objective, "lp", region.first_policy(), region.values(region.first_policy(), cost), 0, t0)  # fmt: skip
    weights = alpha.copy() if rows else alpha + region.finite / region.K.size
    weights[~region.finite] = 0.0
    if rows and weights.sum() == 0.0:  # the start is in the target: every total is 0
        weights = region.finite / region.K.size
    out = _lp(region, cost, rows, weights)
    if out is None and not rows:
        raise SolverError(
            "LP (until): HiGHS reports infeasible, which the unconstrained LP never is"
        )
    if out is None:
        raise InfeasibleError(*_infeasible(region, rows))
    x, values, mu = out
    bounds, cert = (), None
    if not rows:
        greedy, _ = region.greedy(region.q(cost, values))
        pol, v, steps = _pi(region, cost, initial=region.policy_of(x, greedy))
    else:
        best, _, _ = _pi(region, cost)
        pol = region.policy_of(x, best)
        v, steps = region.values(pol, cost), 0
        bounds, cert = _bounds_and_certificate(region, objective, rows, mu, pol)
    res = _result(region, objective, "lp", pol, v, 1 + steps, t0, solver="highs-ds")
    return res.replace(occupation=x, bounds=bounds, certificate=cert)


def run_all(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    until,
    unreached: float = np.inf,
) -> TotalResult:
    """The total-until ``all`` method: LP, PI and VI, whose values must agree to
    :data:`~secopt.base.tolerances.CROSSCHECK_RTOL` in every state of finite value; with
    constraints the LP, whose duality certificate is the check."""
    kw = dict(until=until, unreached=unreached)
    lp = run_lp(model, objective, constraints, **kw)
    if constraints:
        note = "PI and VI do not apply to constraints; the duality certificate is the check"
        return lp.replace(method="all", notes=lp.notes + (note,))
    others = (run_pi(model, objective, **kw), run_vi(model, objective, **kw))
    fin = np.isfinite(lp.values)
    scale = np.maximum(1.0, np.abs(lp.values[fin]))
    for other in others:
        same = np.array_equal(np.isfinite(other.values), fin)
        rel = float(np.max(np.abs(other.values[fin] - lp.values[fin]) / scale, initial=0.0))
        if not same or rel > CROSSCHECK_RTOL:
            raise CrosscheckError(
                f"cross-check failed: the values until the target of lp and {other.method} "
                f"differ by {rel:.3g} (relative, tolerance {CROSSCHECK_RTOL:g})"
            )
    objectives = {r.method: r.objective for r in (lp, *others)}
    worst = max(
        (abs(r.objective - lp.objective) / max(1.0, abs(lp.objective)) for r in others
         if np.isfinite(lp.objective)), default=0.0,
    )  # fmt: skip
    return lp.replace(method="all", crosscheck=Crosscheck(objectives, 0, 0, worst))


def total_values(region: Region, policy, values: np.ndarray) -> np.ndarray:
    """The total of ``values`` (a metric per pair) until the target under a proper
    ``policy``, per state; ``+inf`` where the target is missed (module docstring)."""
    v = region.values(policy, values)
    v[region.infinite] = np.inf
    return v


def _result(region: Region, objective, method, pol, v, it, t0, solver=None) -> TotalResult:
    """The :class:`TotalResult` of ``pol`` with its exact values ``v``."""
    model = region.model
    alpha = model.start_distribution
    missed = float(alpha[region.infinite].sum()) > 0.0
    metrics = {}
    for name, per_pair in model.metrics.items():
        mv = total_values(region, pol, per_pair)
        metrics[name] = np.inf if missed else float(alpha[~region.infinite] @ mv[~region.infinite])
    objective_value = region.unreached if missed else float(alpha[region.finite] @ v[region.finite])
    status = "optimal" if not missed else ("diverges" if region.unreached > 0 else "unbounded")
    notes = ()
    if region.infinite.any():
        n = int(region.infinite.sum())
        which = "no policy reaches" if region.unreached > 0 else "some policy misses"
        notes = (
            f"{n} state(s) from which {which} the target with probability one have an "
            f"infinite total (PRISM's and Storm's R[F] reading): {listed(region, np.flatnonzero(region.infinite))}",
        )
    return TotalResult(
        status=status,
        method=method,
        objective=objective_value,
        metrics=metrics,
        solver=SolverInfo(solver or method, "optimal", 0.0, time.perf_counter() - t0),
        iterations=it,
        notes=notes,
        model=model,
        target=region.target,
        policy=pol,
        values=v,
        infinite_states=np.flatnonzero(region.infinite),
    )


def _bounds_and_certificate(region: Region, objective, rows, mu, pol):
    """Bound rows with their multipliers, checked on the exact totals; the duality gap."""
    model = region.model
    alpha = model.start_distribution
    fin = region.finite

    def total(per_pair, policy=pol):
        return float(alpha[fin] @ region.values(policy, per_pair)[fin])

    bounds = []
    for row, mu_k in zip(rows, mu, strict=True):
        val = total(model.metrics[row.metric])
        slack = row.sign * (row.bound - val)
        tol = ACTIVE_RTOL * max(1.0, abs(row.bound))
        if slack < -tol:
            raise SolverError(
                f"LP (until): the policy's exact {row.metric} {val!r} violates "
                f"{row.sense} {row.bound!r} (by {-slack:.3g})"
            )
        bounds.append(Bound(row.metric, row.sense, row.bound, val, float(mu_k), slack <= tol))
    primal = total(model.cost(objective))
    lag = lagrangian(objective, rows, mu)
    try:
        best, _, _ = _pi(region, model.cost(lag))
    except InputError:
        raise SolverError(
            "CMDP (until): the Lagrangian at the LP's multipliers is unbounded"
        ) from None
    lag_value = total(model.cost(lag), best)
    dual = lag_value - sum(r.sign * m * r.bound for r, m in zip(rows, mu, strict=True))
    gap = abs(primal - dual) / max(1.0, abs(primal))
    if gap > DUALITY_GAP_TOL:
        raise SolverError(f"CMDP (until): duality gap {gap:.3g} (primal {primal!r}, dual {dual!r})")
    return merge_equalities(bounds), DualityCertificate(lag_value, dual, primal, gap)


def _infeasible(region: Region, rows) -> tuple[str, dict]:
    """The message and each bounded metric's achievable range (over proper policies)."""
    model, alpha, fin = region.model, region.model.start_distribution, region.finite
    parts, ranges = [], {}
    for r in rows:
        if r.metric not in ranges:
            ext = []
            for sign in (1.0, -1.0):
                try:
                    _, v, _ = _pi(region, sign * model.metrics[r.metric])
                    ext.append(sign * float(alpha[fin] @ v[fin]))
                except InputError:
                    ext.append(-sign * np.inf)
            ranges[r.metric] = (ext[0], ext[1])
        lo, hi = ranges[r.metric]
        parts.append(f"{r.metric} {r.sense} {r.bound:g} (achievable range [{lo:.10g}, {hi:.10g}])")
    return "the bounds cannot hold together: " + "; ".join(parts), ranges
