r"""The discounted criterion on any finite model: LP, policy iteration, value iteration, CMDPs.

For a discount factor :math:`\beta \in [0, 1)` and initial law :math:`\alpha` the problem is

.. math:: \min_\pi\; \sum_s \alpha(s)\, v_\pi(s), \qquad
          v_\pi = \sum_{t \ge 0} \beta^t P_\pi^t c_\pi = (I - \beta P_\pi)^{-1} c_\pi,

with Bellman equation :math:`v^*(s) = \min_\nu c(s,\nu) + \beta \sum_{s'} P(s'|s,\nu) v^*(s')`
(Puterman 1994, ch. 6). Every metric's value is its discounted total, in the same units as
the objective (QuantEcon's ``DiscreteDP`` values, not normalised by :math:`1-\beta`).

Policy iteration (``pi``)
    Exact evaluation by one sparse LU of :math:`I - \beta P_\pi` (condition number at most
    :math:`(1+\beta)/(1-\beta)`), improvement keeping the current action unless another is
    better by :data:`~secopt.base.tolerances.IMPROVE_RTOL` (relative): finitely many
    strictly improving steps (Puterman Theorem 6.4.2).

Value iteration (``vi``)
    :math:`v_{k+1} = T v_k` from :math:`v_0 = 0` until the span of :math:`v_{k+1} - v_k`
    meets :math:`\mathrm{sp}(v_{k+1}-v_k) < \varepsilon (1-\beta)/\beta`, so the greedy
    policy is :math:`\varepsilon`-optimal (Puterman Theorem 6.6.6); its value is then
    computed exactly and accepted when it satisfies the Bellman equation to
    ``IMPROVE_RTOL``, else the tolerance is tightened. Independent of PI: it shares only the
    exact evaluation of the final policy.

Linear program (``lp``), the only method with constraints
    Over discounted state-action frequencies :math:`x(s,\nu) \ge 0`
    (Altman 1999, ch. 3; Puterman §6.9):

    .. math:: \min_x \sum c\,x \quad\text{s.t.}\quad \sum_\nu x(j,\nu) - \beta
              \sum_{s,\nu} P(j|s,\nu)\, x(s,\nu) = \alpha(j), \qquad
              \sum m_k\, x \le b_k \;(\ge b_k).

    Solved by HiGHS's dual simplex (scipy.optimize), which returns a vertex: a *basic*
    optimum, randomizing in at most as many states as there are active bounds (Altman
    Theorem 3.8); an interior point would not be one. The policy is
    :math:`\pi(\nu|s) = x(s,\nu)/\sum_\nu x(s,\nu)` where the frequency exceeds
    :data:`~secopt.base.tolerances.MASS_TOL`, greedy on the LP's own values elsewhere (states
    the initial law never reaches); it is evaluated exactly, and without constraints
    polished by policy iteration. A constrained answer carries the bound multipliers (the
    simplex duals, one number per bound row) and a duality certificate: the Lagrangian
    :math:`\min_\pi f + \sum_k \mu_k \sigma_k (m_k - b_k)` by policy iteration, whose gap
    to the primal value certifies optimality (weak duality).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import CrosscheckError, InfeasibleError, SolverError
from secopt.base.tolerances import (
    ACTIVE_RTOL,
    CROSSCHECK_RTOL,
    DUALITY_GAP_TOL,
    IMPROVE_RTOL,
    MASS_TOL,
    PI_MAX_ITER,
    ROUNDING_KAPPA,
    UNIT_ROUNDOFF,
)
from secopt.mdp.core import MDP
from secopt.mdp.dense import DENSE_MAX_STATES, banded_solve
from secopt.mdp.evaluate import check_policy
from secopt.mdp.gth import CAREFUL_TIME, gth_solve
from secopt.mdp.krylov import discounted_sweeps, fills_in, sparse_solve
from secopt.mdp.linalg import scaled_m_matrix
from secopt.mdp.objective import BoundRow, Constraint, Objective, bound_rows, lagrangian
from secopt.solvers.parts import Bound, Crosscheck, DualityCertificate, SolverInfo, merge_equalities
from secopt.solvers.valued import DiscountedResult

__all__ = ["run_pi", "run_vi", "run_lp", "run_all", "discounted_values"]

#: value iteration's iteration budget and its first accuracy (relative to the costs)
VI_MAX_ITER = 1_000_000
VI_EPSILON = 1e-10
#: the longest horizon 1/(1 - discount) the discounted LP is run at: its constraint
#: matrix E - discount P is about as ill-conditioned, and HiGHS's dual simplex (1e-7
#: feasibility tolerance) solves a 4-state model at 1e9 and calls it infeasible at 1e10
LP_MAX_HORIZON = 2e9


def discounted_values(
    model: MDP, policy: np.ndarray, cost: np.ndarray, beta: float, initial=None
) -> np.ndarray:
    """Exact :math:`v_\\pi = (I - \\beta P_\\pi)^{-1} c_\\pi` of a stationary policy: ``cost``
    holds the pair costs ``(L,)``, or several as the columns of ``(L, k)`` (then one
    factorisation solves for all, and ``v`` is ``(S, k)``).

    One sparse LU where the horizon :math:`1/(1-\\beta)` is at most
    :data:`~secopt.mdp.gth.CAREFUL_TIME`; past it the LU's pivots
    :math:`1 - \\beta P_{ss} - \\ldots` lose about :math:`u/(1-\\beta)` of relative
    accuracy (1e-4 at :math:`\\beta = 1 - 10^{-12}`), so the values come from
    subtraction-free elimination (:func:`~secopt.mdp.gth.gth_solve`, each state left with
    probability :math:`1 - \\beta`, exact in floating point for :math:`\\beta \\ge 1/2`).

    Where the LU would fill in, MacQueen sweeps from ``initial`` (a guess of ``v``:
    value iteration's values), accepted by their bound (:mod:`secopt.mdp.krylov`).

    Examples
    --------
    >>> m = MDP.from_arrays([[[1.0]]], {"c": [[1.0]]})
    >>> discounted_values(m, np.ones((1, 1)), m.metrics["c"], 0.5).tolist()
    [2.0]
    """
    S, cost = model.n_states, np.asarray(cost, dtype=float)
    if cost.ndim == 1:
        c = model.policy_average(policy, cost)
    else:
        c = np.column_stack([model.policy_average(policy, col) for col in cost.T])
    careful = beta > 0.0 and 1.0 / (1.0 - beta) > CAREFUL_TIME
    if S <= DENSE_MAX_STATES and not careful:  # LAPACK, pivoting as spsolve does
        Ppi = model.policy_matrix(policy, dense=True)
        return np.linalg.solve(scaled_m_matrix(Ppi, np.full(S, beta), np.ones(S)), c)
    Ppi = model.policy_matrix(policy)
    if careful:
        v = gth_solve(beta * Ppi, np.full(S, 1.0 - beta), c)
        if v is not None:
            return v
    # a graph without order (I - beta P_pi has P_pi's envelope): sweeps with MacQueen's
    # bounds, else GMRES (secopt.mdp.krylov)
    fill = fills_in(Ppi, np.arange(S))
    if fill and (v := discounted_sweeps(Ppi, c, beta, initial)) is not None:
        return v
    if not fill and (v := banded_solve(Ppi, beta, c)) is not None:
        return v  # a narrow band (a queue): LAPACK's banded LU (secopt.mdp.dense)
    M = sp.csc_array(sp.eye_array(S) - beta * Ppi)
    v = sparse_solve(M, c, fill)  # GMRES where the LU would fill in (secopt.mdp.krylov)
    return v.reshape(c.shape)  # spsolve returns one column as a vector


def _slack(model: MDP, cost: np.ndarray, beta: float, v: np.ndarray) -> np.ndarray:
    """Per state, how much better than the current action another must be to replace it:
    :data:`~secopt.base.tolerances.IMPROVE_RTOL` of the state's largest cost, plus the
    rounding error of its Q-values (:data:`~secopt.base.tolerances.ROUNDING_KAPPA` ulps
    of :math:`|c| + \\beta P|v|`, times the horizon where the LU evaluated ``v``). A
    relative tolerance on the Q-values themselves, which are about :math:`c/(1-\\beta)`,
    would hide every improvement at :math:`\\beta = 1 - 10^{-12}`."""
    horizon = 1.0 / (1.0 - beta)
    lu_error = horizon if horizon <= CAREFUL_TIME else 1.0
    size = np.abs(cost) + beta * model.expected(np.abs(v))
    per_state = model.state_max(np.abs(cost))
    rounding = ROUNDING_KAPPA * UNIT_ROUNDOFF * max(1.0, lu_error) * model.state_max(size)
    return IMPROVE_RTOL * per_state + rounding


def _greedy(
    model: MDP, q: np.ndarray, policy: np.ndarray | None, slack: np.ndarray | None = None
) -> tuple[np.ndarray, bool]:
    """Deterministic greedy policy of pair values ``q``, keeping ``policy``'s action unless
    another is better by ``slack`` (per state, :func:`_slack`); and whether any state
    changed."""
    best = model.state_min(q)
    first = model.greedy_pairs(q)
    if policy is None:
        return model.deterministic(model.action_of[first]), True
    cur = model.policy_average(policy, q)
    better = best < cur - slack
    pol = policy.copy()
    idx = np.flatnonzero(better)
    pol[idx] = 0.0
    pol[idx, model.action_of[first[idx]]] = 1.0
    return pol, bool(idx.size)


def _pi(model, cost, beta, initial=None, max_iter=PI_MAX_ITER):
    pol = initial
    if pol is None:
        pol, _ = _greedy(model, cost, None)
    for it in range(1, max_iter + 1):
        v = discounted_values(model, pol, cost, beta)
        slack = _slack(model, cost, beta, v)
        pol, changed = _greedy(model, cost + beta * model.expected(v), pol, slack)
        if not changed:
            return pol, v, it
    raise SolverError(f"discounted policy iteration did not terminate within {max_iter} steps")


def _vi(model, cost, beta, tol=VI_EPSILON, max_iter=VI_MAX_ITER, initial=None):
    scale = max(1.0, float(np.max(np.abs(cost))))
    eps = tol * scale / (1.0 - beta)
    v = np.zeros(model.n_states) if initial is None else initial.copy()
    it = 0
    for it in range(1, max_iter + 1):
        new = model.state_min(cost + beta * model.expected(v))
        diff = new - v
        v = new
        if beta == 0.0 or diff.max() - diff.min() < eps * (1.0 - beta) / beta:
            pol, _ = _greedy(model, cost + beta * model.expected(v), None)
            exact = discounted_values(model, pol, cost, beta, initial=v)
            slack = _slack(model, cost, beta, exact)
            _, changed = _greedy(model, cost + beta * model.expected(exact), pol, slack)
            if not changed:
                return pol, exact, it
            eps *= 1e-2  # the greedy policy is eps-optimal but not optimal: go on
            if eps < np.finfo(float).eps * scale:
                break
    raise SolverError(
        f"value iteration did not reach an optimal policy within {it} iterations "
        f"(discount {beta}); use method 'pi' or 'lp', or raise max_iter"
    )


def _lp(model, cost, beta, rows: Sequence[BoundRow], alpha):
    """The occupation LP by HiGHS's dual simplex: (x, state values, bound duals)."""
    from scipy.optimize import linprog  # HiGHS; imported when an LP runs

    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    A_eq = sp.csr_array(E - beta * model.P.T)
    A_ub = np.array([r.sign * model.metrics[r.metric] for r in rows]) if rows else None
    b_ub = np.array([r.sign * r.bound for r in rows]) if rows else None
    res = linprog(
        cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=alpha, bounds=(0, None), method="highs-ds"
    )
    if res.status == 2:
        return None
    if res.status != 0:
        raise SolverError(f"discounted LP: HiGHS failed ({res.message})")
    mu = -np.asarray(res.ineqlin.marginals) if rows else np.zeros(0)
    return np.asarray(res.x), np.asarray(res.eqlin.marginals), np.maximum(mu, 0.0)


def _policy_of(model: MDP, x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Action frequencies where the state's mass exceeds MASS_TOL, greedy on ``q`` elsewhere."""
    S, A = model.n_states, model.n_actions
    X = np.zeros((S, A))
    X[model.state_of, model.action_of] = x
    mass = X.sum(axis=1)
    on = mass > MASS_TOL * max(1.0, float(mass.max()))
    pol, _ = _greedy(model, q, None)
    pol[on] = X[on] / mass[on, None]
    pol[pol < MASS_TOL] = 0.0
    return pol / pol.sum(axis=1, keepdims=True)


def run_pi(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    discount: float,
    initial=None,
    max_iter: int = PI_MAX_ITER,
) -> DiscountedResult:
    """The discounted ``pi`` method (module docstring): from ``initial`` (a policy;
    default the greedy policy of the costs), at most ``max_iter`` steps."""
    t0 = time.perf_counter()
    start = None if initial is None else check_policy(model, initial, "initial")
    pol, v, it = _pi(model, model.cost(objective), discount, start, max_iter)
    return _result(model, objective, discount, "pi", pol, v, it, t0)


def run_vi(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    *,
    discount: float,
    tol: float = VI_EPSILON,
    max_iter: int = VI_MAX_ITER,
    initial=None,
) -> DiscountedResult:
    """The discounted ``vi`` method (module docstring): accuracy ``tol`` relative to the
    costs (tightened until the greedy policy is optimal), at most ``max_iter`` sweeps,
    from ``initial`` values (default zero)."""
    t0 = time.perf_counter()
    v0 = None if initial is None else validate.array(initial, "initial", shape=(model.n_states,))
    pol, v, it = _vi(model, model.cost(objective), discount, tol, max_iter, v0)
    return _result(model, objective, discount, "vi", pol, v, it, t0)


def run_lp(
    model: MDP, objective: Objective, constraints: Sequence[Constraint] = (), *, discount: float
) -> DiscountedResult:
    """The discounted ``lp`` method (module docstring), the one with constraints."""
    t0 = time.perf_counter()
    beta, rows = discount, bound_rows(constraints)
    cost = model.cost(objective)
    alpha = model.start_distribution
    horizon = 1.0 / (1.0 - beta)
    if horizon > LP_MAX_HORIZON:
        raise SolverError(
            f"the discounted LP at discount {beta!r} has horizon 1/(1 - discount) = "
            f"{horizon:.3g}, past the {LP_MAX_HORIZON:.0e} its simplex resolves (the "
            "constraint matrix's condition number grows with the horizon); "
            + (
                "constraints need the LP: use a smaller discount"
                if rows
                else "use method 'pi' or 'vi' (exact, by subtraction-free evaluation)"
            )
        )
    out = _lp(model, cost, beta, rows, alpha)
    if out is None and not rows:  # an unconstrained discounted LP is always feasible
        raise SolverError(
            f"discounted LP: HiGHS reports infeasible at discount {beta!r}, which an "
            "unconstrained problem never is (its conditioning); use method 'pi' or 'vi'"
        )
    if out is None:
        raise InfeasibleError(*_infeasible(model, rows, beta, alpha))
    x, values, mu = out
    pol = _policy_of(model, x, cost + beta * model.expected(values))
    bounds, cert = (), None
    if not rows:
        pol, v, steps = _pi(model, cost, beta, initial=pol)
    else:
        v, steps = discounted_values(model, pol, cost, beta), 0
        bounds, cert = _bounds_and_certificate(model, objective, rows, mu, pol, beta, alpha)
    res = _result(model, objective, beta, "lp", pol, v, 1 + steps, t0, solver="highs-ds")
    return res.replace(occupation=x, bounds=bounds, certificate=cert)


def run_all(
    model: MDP, objective: Objective, constraints: Sequence[Constraint] = (), *, discount: float
) -> DiscountedResult:
    """The discounted ``all`` method: the LP, PI and VI, whose values must agree to
    :data:`~secopt.base.tolerances.CROSSCHECK_RTOL` in every state; with constraints the
    LP, whose duality certificate is the check."""
    lp = run_lp(model, objective, constraints, discount=discount)
    if constraints:
        note = "PI and VI do not apply to constraints; the duality certificate is the check"
        return lp.replace(method="all", notes=lp.notes + (note,))
    others = (
        run_pi(model, objective, discount=discount),
        run_vi(model, objective, discount=discount),
    )
    scale = np.maximum(1.0, np.abs(lp.values))
    for other in others:
        rel = float(np.max(np.abs(other.values - lp.values) / scale))
        if rel > CROSSCHECK_RTOL:
            raise CrosscheckError(
                f"cross-check failed: the discounted values of lp and {other.method} differ "
                f"by {rel:.3g} (relative, tolerance {CROSSCHECK_RTOL:g})"
            )
    objectives = {r.method: r.objective for r in (lp, *others)}
    worst = max(abs(r.objective - lp.objective) / max(1.0, abs(lp.objective)) for r in others)
    return lp.replace(method="all", crosscheck=Crosscheck(objectives, 0, 0, worst))


def _result(model, objective, beta, method, pol, v, it, t0, solver=None) -> DiscountedResult:
    """The :class:`DiscountedResult` of ``pol`` with its exact values ``v`` (of the
    objective's pair costs): a metric equal to those costs takes ``v``, the others one
    factorisation together."""
    alpha = model.start_distribution
    cost = model.cost(objective)
    own = {m: float(alpha @ v) for m, val in model.metrics.items() if np.array_equal(val, cost)}
    others = [m for m in model.metrics if m not in own]
    if others:
        table = np.column_stack([model.metrics[m] for m in others])
        values = discounted_values(model, pol, table, beta)
        own.update({m: float(alpha @ values[:, k]) for k, m in enumerate(others)})
    metrics = {m: own[m] for m in model.metrics}
    return DiscountedResult(
        status="optimal",
        method=method,
        objective=float(alpha @ v),
        metrics=metrics,
        solver=SolverInfo(solver or method, "optimal", 0.0, time.perf_counter() - t0),
        iterations=it,
        model=model,
        discount=beta,
        policy=pol,
        values=v,
    )


def _bounds_and_certificate(model, objective, rows, mu, pol, beta, alpha):
    """Bound rows with their multipliers, checked on the exact values; the duality gap."""
    values = {
        r.metric: float(alpha @ discounted_values(model, pol, model.metrics[r.metric], beta))
        for r in rows
    }
    bounds = []
    for row, mu_k in zip(rows, mu, strict=True):
        val = values[row.metric]
        slack = row.sign * (row.bound - val)
        tol = ACTIVE_RTOL * max(1.0, abs(row.bound))
        if slack < -tol:
            raise SolverError(
                f"discounted LP: the policy's exact {row.metric} {val!r} violates "
                f"{row.sense} {row.bound!r} (by {-slack:.3g})"
            )
        bounds.append(Bound(row.metric, row.sense, row.bound, val, float(mu_k), slack <= tol))
    primal = float(alpha @ discounted_values(model, pol, model.cost(objective), beta))
    lag = lagrangian(objective, rows, mu)
    _, vl, _ = _pi(model, model.cost(lag), beta)
    dual = float(alpha @ vl) - sum(r.sign * m * r.bound for r, m in zip(rows, mu, strict=True))
    gap = abs(primal - dual) / max(1.0, abs(primal))
    if gap > DUALITY_GAP_TOL:
        raise SolverError(
            f"discounted CMDP: duality gap {gap:.3g} (primal {primal!r}, dual {dual!r})"
        )
    return merge_equalities(bounds), DualityCertificate(float(alpha @ vl), dual, primal, gap)


def _infeasible(model, rows, beta, alpha) -> tuple[str, dict]:
    """The message and each bounded metric's achievable discounted range."""
    parts, ranges = [], {}
    for r in rows:
        if r.metric not in ranges:
            ranges[r.metric] = (
                _extreme(model, r.metric, beta, alpha, 1.0),
                -_extreme(model, r.metric, beta, alpha, -1.0),
            )
        lo, hi = ranges[r.metric]
        parts.append(f"{r.metric} {r.sense} {r.bound:g} (achievable range [{lo:.10g}, {hi:.10g}])")
    return "the bounds cannot hold together: " + "; ".join(parts), ranges


def _extreme(model, metric, beta, alpha, sign) -> float:
    pol, v, _ = _pi(model, sign * model.metrics[metric], beta)
    return float(alpha @ v)
