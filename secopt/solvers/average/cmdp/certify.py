r"""Constrained designs with any number of bounds: basic optima, multipliers, certificates.

Constrained problem (CMDP)
    :math:`\min_\pi f(\pi)` s.t. :math:`\sigma_k m_k(\pi) \le \sigma_k b_k` (``at_least`` flips
    the sign; an equality is a pair of rows), all long-run averages on the truncated model.
    Its multipliers :math:`\mu_k \ge 0` are *shadow prices*: relaxing bound :math:`k` by
    :math:`\delta` improves the optimum by :math:`\mu_k\delta` to first order.

:func:`certify` solves it in five steps, none of which needs the interior point to be exact:

1. **Ranges and slack bounds.** Each constrained metric's achievable range comes from two
   exact policy iterations (:func:`metric_range`). A bound outside its range on the wrong
   side is infeasible (:class:`~secopt.base.errors.InfeasibleError` with the ranges); one
   that no policy can violate is dropped (multiplier 0) before anything badly scaled is
   built. If the unconstrained optimum meets every remaining bound it is the answer: a
   deterministic policy, every multiplier 0, the certificate trivially tight.
2. **Exact multipliers** by cutting planes on the Lagrangian dual
   (:func:`secopt.solvers.average.cmdp.dual_ascent.dual_ascent`), warm-started from the LP's multipliers:
   :math:`\mu^*` at a breakpoint of the dual, and the Lagrangian-optimal policies whose
   mixture meets the bounds. A dual that grows without bound, or an LP that reports
   infeasibility, leads to phase one (:func:`secopt.solvers.average.cmdp.dual_ascent.phase_one`): the
   error names the bounds that conflict and the least achievable value of one of them under
   the others.
3. **A basic solution.** Those policies differ in few states. The design LP restricted to
   them (:func:`secopt.solvers.average.cmdp.smdp.restricted_optimum`, a semi-Markov LP of a few rows,
   solved by HiGHS's dual simplex) has a vertex that randomizes in at most as many states as
   there are tight bounds (Ross 1989; Altman 1999, Thm. 3.8); Newton's method on the exact
   evaluation then meets the tight bounds to about 1e-13. With one bound, where that
   vertex misses it (a mixing probability of 1e-10 that the LP's tolerances round to 0,
   at a corner that absorbs most of the mass), the exact one-state mixture of two
   Lagrangian optima is taken instead (:mod:`secopt.solvers.average.cmdp.mixture`, Beutler and Ross
   1985).
4. **A canonical vertex.** When that optimum is degenerate (more states the chain visits
   have several Lagrangian-optimal actions than there are randomizing states), the
   model's tie-break order picks one vertex of the optimal face, the same whatever the
   solver returned (:mod:`secopt.solvers.average.cmdp.face`).
5. **Certificate.** :math:`D(\mu) = \min_\pi [f + \sum_k \sigma_k\mu_k (m_k - b_k)]` by
   multichain policy iteration on the Lagrangian, independently of everything above; weak duality makes
   :math:`f(\pi) - D(\mu)` a bound on the suboptimality of the returned policy. It must be
   below :data:`~secopt.base.tolerances.DUALITY_GAP_TOL` (relative), else a
   :class:`~secopt.base.errors.SolverError` says what is known (the design's value and
   the dual bound): a failed certificate is never ``optimal``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from secopt.base.errors import InfeasibleError, SolverError
from secopt.base.tolerances import ACTIVE_RTOL, DUALITY_GAP_TOL, MULTIPLIER_NOISE
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import BoundRow, Constraint, Objective, bound_rows, lagrangian
from secopt.solvers.average.cmdp.dual_ascent import DUAL_RTOL, dual_ascent, phase_one
from secopt.solvers.average.cmdp.face import canonical_vertex
from secopt.solvers.average.cmdp.mixture import one_state_mixture
from secopt.solvers.average.cmdp.smdp import polish, restricted_optimum
from secopt.solvers.average.pi import policy_iteration
from secopt.solvers.parts import merge_equalities
from secopt.solvers.result import (
    BasicSolution,
    Bound,
    DualityCertificate,
    SolverInfo,
    StationaryResult,
    stationary_result,
)

__all__ = ["certify", "duality_check", "metric_range", "is_active", "bounds_of", "describe_row"]

#: a cut whose value at mu* is within this (relative) of the dual value is Lagrangian-optimal
FACE_RTOL = 1e-9


def is_active(value: float, bound: float, multiplier: float, objective: float) -> bool:
    """A bound is active if it is met with equality (``ACTIVE_RTOL``) or its multiplier's
    share of the Lagrangian exceeds interior-point noise (``MULTIPLIER_NOISE``)."""
    scale = max(1.0, abs(bound))
    met = abs(value - bound) <= ACTIVE_RTOL * scale
    return bool(met or multiplier * scale > MULTIPLIER_NOISE * max(1.0, abs(objective)))


def describe_row(row: BoundRow) -> str:
    return f"{row.metric} {row.sense} {row.bound:g}"


def metric_range(model: MDP, metric: str) -> tuple[float, float]:
    """Smallest and largest long-run value of ``metric`` over all stationary policies.

    Computed on the truncated model by exact policy iteration
    (:func:`secopt.solvers.average.pi.policy_iteration`): an unconstrained single-metric optimum is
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
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] | Sequence[BoundRow],
    primal: float,
    mu,
) -> DualityCertificate:
    """Dual value ``D(mu)`` by multichain policy iteration on the Lagrangian (truncated
    model; Puterman §9.2), against ``primal``: exact, independent of the LP and of the dual
    ascent, and right where the Lagrangian's optimal gain depends on the state. (RVI was
    used before: on nearly decomposable chains, a corner left with probability 1e-8, it
    needs millions of iterations.)"""
    rows = (
        constraints
        if constraints and isinstance(constraints[0], BoundRow)
        else bound_rows(constraints)
    )
    lag_objective = lagrangian(objective, rows, mu)
    lag = policy_iteration(model, lag_objective)[1].value(lag_objective)
    dual = lag - sum(r.sign * m * r.bound for r, m in zip(rows, mu, strict=True))
    return DualityCertificate(lag, dual, primal, abs(dual - primal) / max(1.0, abs(primal)))


def _holds(row: BoundRow, value: float, rtol: float = ACTIVE_RTOL) -> bool:
    return row.holds(value, rtol)


def _infeasible(
    model: MDP, rows: list[BoundRow], ranges: dict, objective: Objective
) -> InfeasibleError:
    """Phase one: which bounds conflict, and the least value of one under the others."""
    p1 = phase_one(model, rows)
    support = [
        r
        for r, w in zip(rows, p1.mu * np.array([max(1.0, abs(r.bound)) for r in rows]), strict=True)
        if w > 1e-9
    ]
    conflict = support or rows
    names = " and ".join(describe_row(r) for r in conflict)
    msg = f"{names} cannot hold together"
    least = None
    if len(conflict) >= 2:
        target, others = conflict[0], conflict[1:]
        try:
            best = certify(
                model,
                Objective({target.metric: target.sign}),
                [
                    Constraint(
                        r.metric, **({"at_most": r.bound} if r.sign > 0 else {"at_least": r.bound})
                    )
                    for r in others
                ],
            )
            least = best.truncated.metrics[target.metric]
            word = "least" if target.sign > 0 else "largest"
            msg += (
                f": with {' and '.join(describe_row(r) for r in others)} the {word} "
                f"{target.metric} is {least:.6g}"
            )
        except InfeasibleError:
            pass
    msg += f" (least achievable scaled violation {p1.value:.3g})"
    err = InfeasibleError(msg, ranges)
    err.conflict = [describe_row(r) for r in conflict]
    err.least = least
    return err


def _finish(model, objective, rows, live, pol, ev, mu_live, method, raw, notes, solver):
    """The StationaryResult of a constrained optimum (every row, dropped ones with mu = 0)."""
    mu = np.zeros(len(rows))
    for i, r in enumerate(rows):
        if r in live:
            mu[i] = mu_live[live.index(r)]
    res = stationary_result(
        model=model,
        policy=pol,
        evaluation=ev,
        objective=objective,
        method=raw.method if raw is not None else "lp",
        solver=solver,
        converged=True,
        iterations=raw.iterations if raw is not None else 0,
        occupation=None if raw is None else raw.occupation,
        notes=tuple(notes),
    )
    lp_mu = None if raw is None or not raw.bounds else [b.multiplier for b in raw.bounds]
    bounds = bounds_of(rows, mu, ev.metrics, res.metrics, res.truncated.objective, lp_mu=lp_mu)
    n_tight = len(
        {
            (b.metric, b.bound)
            for b in bounds
            if abs(b.truncated_value - b.bound) <= ACTIVE_RTOL * max(1.0, abs(b.bound))
        }
    )
    randomized = res.randomized()
    basis = BasicSolution(
        basic=bool(randomized.size <= n_tight),
        method=method,
        randomized=tuple(int(s) for s in randomized),
        note=""
        if randomized.size <= n_tight
        else f"randomizes in {randomized.size} states, more than the {n_tight} tight bound(s)",
    )
    try:
        cert = duality_check(model, objective, rows, res.truncated.objective, mu)
    except SolverError as exc:  # the certificate is a check: report, never hide
        cert = DualityCertificate(np.nan, np.nan, res.truncated.objective, np.nan, str(exc))
    notes = list(res.notes)
    if not cert.gap <= DUALITY_GAP_TOL:  # a failed certificate is an error, never `optimal`
        raise SolverError(
            f"the duality certificate failed: gap {cert.gap:.2g} exceeds {DUALITY_GAP_TOL:g} "
            f"(the design meets its bounds with objective {res.truncated.objective:.12g}; the "
            f"Lagrangian dual bound is {cert.dual_value:.12g}){': ' + cert.error if cert.error else ''}"
        )
    if not basis.basic:
        notes.append(f"non-basic solution: {basis.note} (Ross 1989 bound)")
    return res.replace(
        bounds=merge_equalities(bounds), basis=basis, certificate=cert, notes=tuple(notes)
    )


def certify(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint],
    warm_start: Callable[[], StationaryResult | None] | None = None,
    tie_break: Sequence[Objective] | None = None,
) -> StationaryResult:
    """A certified basic optimum of the constrained design (module docstring).

    ``warm_start`` returns the LP's interior point after the crossover
    (:func:`secopt.solvers.average.lp.solve_lp` with ``certify=False``), or ``None``; it is called
    only when some bound binds, and its multipliers only warm-start the dual ascent.
    Without it the dual ascent starts from zero. ``tie_break`` (default: the model's hint
    ``"tie_break"``, else none) picks the canonical vertex of a degenerate optimum
    (:mod:`secopt.solvers.average.cmdp.face`).

    Raises
    ------
    InfeasibleError
        A bound outside its metric's range (``ranges``), or bounds that cannot hold together
        (``conflict``, ``least``).
    """
    rows = bound_rows(constraints)
    raw = None
    solver = SolverInfo("cmdp", "optimal")
    ranges = {m: metric_range(model, m) for m in dict.fromkeys(r.metric for r in rows)}
    for r in rows:
        lo, hi = ranges[r.metric]
        if not _holds(r, lo if r.sign > 0 else hi):
            raise InfeasibleError(
                f"{describe_row(r)} is infeasible: {r.metric} is achievable in [{lo:.10g}, {hi:.10g}]",
                ranges,
            )
    # a bound no policy can violate never binds: drop it before anything is built on it

    live = [
        r
        for r in rows
        if not _holds(r, ranges[r.metric][1] if r.sign > 0 else ranges[r.metric][0], rtol=0.0)
    ]
    free, free_ev, _, _ = policy_iteration(model, objective)
    if all(_holds(r, free_ev.metrics[r.metric]) for r in live):
        method = "unconstrained optimum (every bound is slack)"
        return _finish(
            model,
            objective,
            rows,
            live,
            free,
            free_ev,
            np.zeros(len(live)),
            method,
            raw,
            [],
            solver,
        )
    raw = warm_start() if warm_start is not None else None
    if raw is not None:
        solver = raw.solver
    mu0 = None
    if raw is not None and raw.bounds:
        mu0 = np.array([b.multiplier for b, r in zip(raw.bounds, rows, strict=True) if r in live])
    dual = dual_ascent(model, objective, live, mu0, initial=free)
    if not dual.bounded:
        raise _infeasible(model, live, ranges, objective)
    # the Lagrangian-optimal policies at mu*: cuts that touch the dual there (the master's
    # weights pick a mixture of them, but with a dominant objective they can be lopsided)
    mu_s = dual.mu * np.array([max(1.0, abs(r.bound)) for r in live])
    touch = np.array([c.f + float(mu_s @ c.g) for c in dual.cuts]) - dual.value
    near = touch <= FACE_RTOL * max(1.0, abs(dual.value))
    order = np.argsort(-(dual.weights + near))
    active = [dual.cuts[j] for j in order if near[j] or dual.weights[j] > 1e-12]
    if len(active) == 1:
        pol = active[0].policy
        ev = evaluate_policy(model, pol)
        method = "dual ascent: a deterministic Lagrangian optimum meets the bounds"
    else:
        base = active[0].policy
        acts = np.stack([c.policy.argmax(axis=1) for c in active])
        seen = np.zeros(model.n_states, dtype=bool)
        for c in active:
            seen |= evaluate_policy(model, c.policy).distribution > 0
        T = np.flatnonzero(np.any(acts != acts[0], axis=0) & seen)
        candidates = {int(s): set(acts[:, s].tolist()) for s in T}
        if T.size:
            rs = restricted_optimum(model, objective, live, base.argmax(axis=1), T, candidates)
            pol, ev = polish(model, rs.policy, rs.randomized, live, rs.tight)
            method = f"dual ascent + restricted simplex on {T.size} states"
        else:  # the Lagrangian-optimal policies agree wherever the chain goes
            pol, ev = base, evaluate_policy(model, base)
            method = "dual ascent: a deterministic Lagrangian optimum meets the bounds"
    bad = [r for r in live if not _holds(r, ev.metrics[r.metric], rtol=1e-9)]
    short = ev.value(objective) - dual.value > DUAL_RTOL * max(1.0, abs(dual.value))
    if (bad or short) and len(live) == 1 and len(active) > 1:
        # one bound: the exact one-state mixture of two Lagrangian optima (mixture.py),
        # which keeps a mixing probability of 1e-10 that the restricted LP rounds away, and
        # reaches the dual value where the restricted LP's vertex stops short of it
        found = one_state_mixture(model, objective, live[0], [c.policy for c in active], dual.value)
        if found is not None and (bad or found[1].value(objective) < ev.value(objective)):
            (pol, ev), bad = found, []
            method = "dual ascent + exact one-state mixture (Beutler-Ross)"
    if bad:
        raise SolverError(
            f"the constrained optimum violates {', '.join(describe_row(r) for r in bad)} "
            f"({', '.join(f'{ev.metrics[r.metric]:.12g}' for r in bad)})"
        )
    mu = np.where([_holds(r, ev.metrics[r.metric], rtol=-1e-9) for r in live], 0.0, dual.mu)
    if tie_break is None:
        tie_break = model.hint("tie_break", ())
    notes = []
    if tie_break:
        chosen, ev, why = canonical_vertex(
            model, objective, live, mu, pol, ev, tie_break, solve=certify
        )
        if why:
            notes.append(why)
        elif chosen is not pol:
            pol = chosen
            method += "; canonical vertex of a degenerate optimum (ties broken by " + (
                ", then ".join(_describe_objective(t) for t in tie_break) + ")"
            )
    return _finish(model, objective, rows, live, pol, ev, mu, method, raw, notes, solver)


def _describe_objective(objective: Objective) -> str:
    """``min information`` / ``max eavesdropper_error`` for a one-metric objective."""
    parts = [f"{'max' if w < 0 else 'min'} {m}" for m, w in objective.weights.items()]
    return " + ".join(parts)
