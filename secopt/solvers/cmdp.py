r"""Constrained designs: basic randomized optima, multipliers and the duality certificate.

Constrained problem (CMDP)
    :math:`\min_\pi f(\pi)` s.t. :math:`\sigma_k m_k(\pi) \le \sigma_k b_k`, all quantities
    long-run averages. Its LP (:mod:`secopt.solvers.cvxpy_lp`) returns multipliers
    :math:`\mu_k \ge 0`: the *shadow prices* of the bounds, i.e. relaxing bound :math:`k`
    by :math:`\delta` improves the optimal value by :math:`\mu_k\delta` to first order.

Lagrangian and basic solutions
    For the optimal :math:`\mu`, every constrained optimum is optimal for the unconstrained
    Lagrangian cost :math:`c + \sum_k \sigma_k \mu_k m_k` (Altman 1999, Thm. 3.8), and an
    optimal *basic* solution randomizes in at most K states (Ross 1989). :func:`certify`
    finds one. Howard iterations on the Lagrangian (exact bias) give a deterministic
    optimum :math:`\pi^*` and the states where both actions are optimal (ties). For one
    active constraint the ties are flipped one at a time, from all-wait to all-transmit.
    All these policies are Lagrangian-optimal, so the active bound is crossed between two
    neighbours that differ in a single state :math:`s^\dagger`, and the transmit
    probability there is found by Brent's method on the exact evaluation, so the bound
    holds to about 1e-13. Ties are only as good as the LP's multiplier: when the actions
    tied to 1e-7 do not bracket the bound (large multipliers on badly truncated problems),
    the multiplier itself is bisected, with exact policy iteration at each trial value,
    until the deterministic Lagrangian optima on either side of the bound are optimal at
    one breakpoint (1e-13 relative); their differing states are then switched one at a
    time in the same way. With two or more active constraints the interior-point solution
    is returned, flagged ``basic = False`` if it randomizes in more than K states.

Duality certificate
    :math:`D(\mu) = \min_\pi [f + \sum_k \sigma_k\mu_k (m_k - b_k)]` is computed by RVI,
    independently of the LP; strong duality says :math:`D(\mu^*) = f^*`. The relative gap
    must be below :data:`~secopt.base.tolerances.DUALITY_GAP_TOL`, else a note says the
    multipliers are inaccurate.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq

from secopt.base.errors import SolverError
from secopt.base.tolerances import ACTIVE_RTOL, DUALITY_GAP_TOL, MULTIPLIER_NOISE
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.plant.objective import Constraint, Objective, bound_rows, lagrangian
from secopt.solvers.pi import improve_policy, policy_iteration, q_values
from secopt.solvers.result import (
    BasicSolution,
    Bound,
    DualityCertificate,
    StationaryResult,
    stationary_result,
)
from secopt.solvers.rvi import solve_rvi

__all__ = [
    "certify",
    "purify",
    "duality_check",
    "metric_range",
    "is_active",
    "bounds_of",
    "TIE_LADDER",
]

#: relative Q-gaps at which Lagrangian ties are tried, strict first (the LP's multiplier is
#: accurate to ~1e-7; looser ties are a last resort after the exact multiplier bisection)
TIE_LADDER = (1e-9, 1e-7, 1e-5)

#: an LP value further than this (relative) from its policy's exact value is a failed LP
LP_VALUE_RTOL = 1e-4


def is_active(value: float, bound: float, multiplier: float, objective: float) -> bool:
    """A bound is active if it is met with equality (``ACTIVE_RTOL``) or its multiplier's
    share of the Lagrangian exceeds interior-point noise (``MULTIPLIER_NOISE``)."""
    scale = max(1.0, abs(bound))
    met = abs(value - bound) <= ACTIVE_RTOL * scale
    return bool(met or multiplier * scale > MULTIPLIER_NOISE * max(1.0, abs(objective)))


def metric_range(model: MDP, metric: str) -> tuple[float, float]:
    """Smallest and largest long-run value of ``metric`` over all stationary policies.

    Computed on the truncated model by exact policy iteration
    (:func:`secopt.solvers.pi.policy_iteration`): an unconstrained single-metric optimum is
    deterministic, and PI is robust where an LP maximising a metric that grows like
    rho(A)^(2N) is not.
    """
    lo = policy_iteration(model, Objective({metric: 1.0}))[1].metrics[metric]
    hi = policy_iteration(model, Objective({metric: -1.0}))[1].metrics[metric]
    return lo, hi


def bounds_of(
    rows, mu, truncated: dict, untruncated: dict, objective: float, lp_mu=None
) -> tuple[Bound, ...]:
    """One :class:`Bound` per row: activity and multipliers refer to the truncated model."""
    out = []
    for j, (r, mu_k) in enumerate(zip(rows, mu, strict=True)):
        v = truncated[r.metric]
        lp = None if lp_mu is None or lp_mu[j] == mu_k else float(lp_mu[j])
        out.append(
            Bound(
                metric=r.metric,
                sense=r.sense,
                bound=r.bound,
                value=untruncated[r.metric],
                multiplier=float(mu_k),
                active=is_active(v, r.bound, float(mu_k), objective),
                lp_multiplier=lp,
                truncated_value=v,
            )
        )
    return tuple(out)


def duality_check(
    model: MDP, objective: Objective, constraints: Sequence[Constraint], primal: float, mu
) -> DualityCertificate:
    """Dual value ``D(mu)`` by RVI on the Lagrangian (truncated model), against ``primal``."""
    rows = bound_rows(constraints)
    lag = solve_rvi(model, lagrangian(objective, rows, mu)).truncated.objective
    dual = lag - sum(r.sign * m * r.bound for r, m in zip(rows, mu, strict=True))
    return DualityCertificate(lag, dual, primal, abs(dual - primal) / max(1.0, abs(primal)))


def certify(
    model: MDP, objective: Objective, constraints: Sequence[Constraint], raw: StationaryResult
) -> StationaryResult:
    """Basic (purified) policy, exact metrics, multipliers and the duality certificate.

    ``raw`` is the LP's interior point after the crossover (:func:`secopt.solvers.lp.solve_lp`
    with ``certify=False``).
    """
    pol, ev, info = purify(model, objective, constraints, raw)
    off = abs(raw.solver.stats.get("lp_relative_gap", 0.0))
    if ev is None and off > LP_VALUE_RTOL:
        raise SolverError(
            f"the LP's value and the exact value of its policy differ by {off:.2g} "
            "(relative) and no basic policy was found to replace it"
        )
    rows = bound_rows(constraints)
    res = raw
    if ev is not None:
        used = info.get("multipliers")  # zero for inactive bounds; refined by bisection
        mu = [b.multiplier for b in raw.bounds] if used is None else used
        res = stationary_result(
            model=model,
            policy=pol,
            evaluation=ev,
            objective=objective,
            method=raw.method,
            solver=raw.solver,
            converged=raw.converged,
            iterations=raw.iterations,
            values=raw.values,
            occupation=raw.occupation,
            notes=raw.notes,
        )
        res = res.replace(
            bounds=bounds_of(
                rows,
                mu,
                ev.metrics,
                res.metrics,
                res.truncated.objective,
                lp_mu=[b.multiplier for b in raw.bounds],
            )
        )
    n_active = sum(1 for b in res.bounds if b.active)
    notes = list(res.notes)
    if res.randomized_states > max(n_active, 1):
        notes.append(
            f"non-basic solution: randomized in {res.randomized_states} recurrent states, "
            f"more than the {n_active} active constraint(s) (Ross 1989 bound)"
        )
    primal = res.truncated.objective
    try:
        cert = duality_check(
            model, objective, constraints, primal, [b.multiplier for b in res.bounds]
        )
    except SolverError as exc:  # the certificate is a check: report, never hide
        cert = DualityCertificate(np.nan, np.nan, primal, np.nan, str(exc))
    if not cert.gap <= DUALITY_GAP_TOL:
        notes.append(
            f"duality gap {cert.gap:.2g} exceeds {DUALITY_GAP_TOL:g}: multipliers are inaccurate"
        )
    basis = BasicSolution(
        basic=bool(info["basic"]),
        method=info["method"],
        randomized=tuple(int(s) for s in res.randomized()),
        note=info.get("note", ""),
    )
    return res.replace(basis=basis, certificate=cert, notes=tuple(notes))


def purify(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint],
    lp_result: StationaryResult,
    *,
    tie_tols=TIE_LADDER,
):
    """Basic optimal policy (at most one randomized state) for one active constraint.

    Returns ``(policy, evaluation, info)``: ``info["basic"]`` says whether it succeeded and
    ``info["method"]`` how; ``evaluation`` is ``None`` when the interior point is kept.
    The policy meets the active bound exactly; its optimality is certified by
    :func:`duality_check` (as :func:`certify` does), not by the LP's own value.
    """
    rows = bound_rows(constraints)
    active = [
        i
        for i, b in enumerate(lp_result.bounds)
        if is_active(b.truncated_value, b.bound, b.multiplier, lp_result.truncated.objective)
    ]
    info = {"basic": lp_result.randomized_states <= len(active), "method": "interior point"}
    if len(active) != 1 or model.n_actions != 2 or not model.regular:
        return lp_result.policy, None, info
    k = active[0]
    row = rows[k]
    # complementary slackness: the inactive bounds' multipliers are zero, not their noise
    mu = [b.multiplier if i == k else 0.0 for i, b in enumerate(lp_result.bounds)]
    lag_obj = lagrangian(objective, rows, mu)
    cost = model.cost(lag_obj)
    start = model.deterministic(lp_result.policy[:, 1] >= 0.5)
    pol, ev, h, _, _ = improve_policy(model, start, cost, lag_obj, tie_tol=1e-12)
    q = q_values(model, cost, h).reshape(model.n_states, model.n_actions)
    gap = np.abs(q[:, 1] - q[:, 0]) / np.maximum(np.abs(q).max(axis=1), 1.0)
    lp_mass = lp_result.distribution

    def residual(p: np.ndarray) -> float:
        return evaluate_policy(model, p, lag_obj).metrics[row.metric] - row.bound

    def by_ties(tol):
        ties = np.flatnonzero((gap <= tol) & np.isfinite(h))
        ties = ties[np.argsort(-lp_mass[ties], kind="stable")]
        seq = [pol.copy()]
        seq[0][ties] = [1.0, 0.0]
        for s in ties:
            nxt = seq[-1].copy()
            nxt[s] = [0.0, 1.0]
            seq.append(nxt)
        vals = [residual(p) for p in seq]
        found = _cross_bound(seq, vals, ties, residual)
        if found is not None:
            out, _ = found
            meta = {"basic": True, "method": "Lagrangian ties + Brent", "multipliers": list(mu)}
            return out, evaluate_policy(model, out, objective), meta
        if not ties.size and abs(vals[0]) <= 1e-9 * max(1.0, abs(row.bound)):
            meta = {
                "basic": True,
                "method": "deterministic Lagrangian optimum",
                "multipliers": list(mu),
            }
            return pol, evaluate_policy(model, pol, objective), meta
        return None

    def by_bisection():
        found = _bracket_by_multiplier(model, objective, rows, mu, k, pol, lp_mass)
        if found is None:
            return None
        out, mu_k = found
        meta = {
            "basic": True,
            "method": "multiplier bisection + Brent",
            "multipliers": [mu_k if i == k else m for i, m in enumerate(mu)],
        }
        return out, evaluate_policy(model, out, objective), meta

    # strict ties first; then bisection on the multiplier, which is exact; loose ties
    # (whose "tied" actions may differ by 1e-5) only as a last resort
    for tol in [t for t in tie_tols if t <= 1e-7]:
        res = by_ties(tol)
        if res is not None:
            return res
    res = by_bisection()
    if res is not None:
        return res
    for tol in [t for t in tie_tols if t > 1e-7]:
        res = by_ties(tol)
        if res is not None:
            return res
    info["note"] = "no tie bracket found; interior-point policy kept"
    return lp_result.policy, None, info


def _bracket_by_multiplier(model, objective, rows, mu, k, start, order_mass, max_iter=200):
    """Basic policy for active bound ``k`` when the LP's multiplier is too inaccurate for
    the ties to bracket the bound.

    With the other multipliers fixed, the violation sigma (m - b) of the bound under the
    deterministic Lagrangian optimum at multiplier t is non-increasing in t: it is a
    supergradient of the concave Lagrangian dual D(t). Bisection on t (policy iteration at
    each t, warm-started) finds t_lo < t_hi, 1e-13 apart relatively, whose optima lie on
    either side of the bound; both are optimal at the breakpoint t*. Their differing states
    are switched one at a time and Brent's method finds the probability at the state where
    the bound is crossed. Returns ``(policy, t*)`` or ``None``.
    """
    row = rows[k]

    def optimum(t, init):
        w = list(mu)
        w[k] = t
        pol, ev, _, _ = policy_iteration(model, lagrangian(objective, rows, w), initial=init)
        return pol, row.sign * (ev.metrics[row.metric] - row.bound)  # > 0: violated

    def slack_of(p):
        return row.sign * (evaluate_policy(model, p).metrics[row.metric] - row.bound)

    init = model.deterministic(start[:, 1] >= 0.5)
    t0 = max(float(mu[k]), 0.0)
    p0, f0 = optimum(t0, init)
    if f0 > 0:  # violated: raise t until satisfied
        lo, p_lo, hi = t0, p0, max(2.0 * t0, 1.0)
        for _ in range(max_iter):
            p_hi, f_hi = optimum(hi, p_lo)
            if f_hi <= 0:
                break
            lo, p_lo, hi = hi, p_hi, 2.0 * hi
        else:
            return None
    else:
        if t0 == 0.0:
            return None  # the bound is slack at t = 0: nothing to randomize
        hi, p_hi, lo = t0, p0, t0 / 2.0
        for _ in range(max_iter):
            p_lo, f_lo = optimum(lo, p_hi)
            if f_lo > 0:
                break
            if lo < 1e-300:
                return None
            hi, p_hi, lo = lo, p_lo, lo / 2.0
        else:
            return None
    for _ in range(max_iter):
        if hi - lo <= 1e-13 * hi:
            break
        mid = 0.5 * (lo + hi)
        pm, fm = optimum(mid, p_lo)
        if fm > 0:
            lo, p_lo = mid, pm
        else:
            hi, p_hi = mid, pm
    diff = np.flatnonzero(np.any(p_lo != p_hi, axis=1))
    diff = diff[np.argsort(-order_mass[diff], kind="stable")]
    seq = [p_lo.copy()]
    for s in diff:
        nxt = seq[-1].copy()
        nxt[s] = p_hi[s]
        seq.append(nxt)
    found = _cross_bound(seq, [slack_of(p) for p in seq], diff, slack_of)
    if found is None:
        return None
    return found[0], 0.5 * (lo + hi)


def _cross_bound(seq, residuals, states, residual):
    """First neighbours ``seq[j]``, ``seq[j+1]`` (equal but in state ``states[j]``) whose
    bound residuals bracket zero, and the mixture in that state with residual zero
    (Brent's method on the exact evaluation). Returns ``(policy, state)`` or ``None``."""
    for j in range(len(seq) - 1):
        a, c = residuals[j], residuals[j + 1]
        if a == 0.0 or c == 0.0 or (a > 0) != (c > 0):
            s = int(states[j])
            lo_p, hi_p = seq[j], seq[j + 1]

            def mix(q, s=s, lo_p=lo_p, hi_p=hi_p):
                pp = lo_p.copy()
                pp[s] = (1.0 - q) * lo_p[s] + q * hi_p[s]
                return pp

            if a == 0.0:
                q = 0.0
            elif c == 0.0:
                q = 1.0
            else:
                q = brentq(lambda q: residual(mix(q)), 0.0, 1.0, xtol=1e-15, rtol=1e-15)
            return mix(q), s
    return None
