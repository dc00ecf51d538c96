r"""Constrained design: basic randomized optima, duality certificate, exact frontiers.

Constrained problem (CMDP)
    :math:`\min_\pi f(\pi)` s.t. :math:`m_k(\pi) \le b_k` (``at_least`` flips the sign), all
    quantities long-run averages. Its LP (:mod:`secopt.solvers.lp`) returns multipliers
    :math:`\mu_k \ge 0`: the *shadow prices* of the bounds, i.e. relaxing bound :math:`k`
    by :math:`\delta` improves the optimal value by :math:`\mu_k\delta` to first order.

Lagrangian and basic solutions
    For the optimal :math:`\mu`, every constrained optimum is optimal for the unconstrained
    Lagrangian cost :math:`c + \sum_k \sigma_k \mu_k m_k` (Altman 1999, Thm. 3.8), and an
    optimal *basic* solution randomizes in at most K states (Ross 1989). secopt finds one:
    Howard iterations on the Lagrangian (exact bias) give a deterministic optimum
    :math:`\pi^*` and the states where both actions are optimal (ties). For one active
    constraint the ties are flipped one at a time, from all-wait to all-transmit. All these
    policies are Lagrangian-optimal, so the active bound is crossed between two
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
    independently of the LP; strong duality says :math:`D(\mu^*) = f^*`. The gap is
    reported in ``extra["duality"]``.

Frontier
    The lower boundary of the achievable set :math:`\{(x(\pi), y(\pi))\}` is convex and
    piecewise linear. Its vertices are deterministic policies that minimise
    :math:`y + t\,x` for some :math:`t \ge 0`, and its edges are mixtures. Starting from
    the two extreme vertices, each edge with slope :math:`-t` is tested by solving the
    weighted problem at that :math:`t` (policy iteration, exact). A new vertex below the
    edge splits it, and no new vertex means the edge is exact (non-inferior set
    estimation, Cohon 1979). A metric that is *maximised* (``eavesdropper_error`` by
    default) enters with weight :math:`-1`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from secopt.base.errors import InputError
from secopt.mdp.evaluate import evaluate_policy
from secopt.solvers.lp import _bound_rows, lagrangian_objective
from secopt.mdp.core import MDP
from secopt.plant.objective import METRICS, Objective
from secopt.solvers.pi import improve_policy
from secopt.solvers.rvi import solve_rvi

__all__ = ["purify", "duality_check", "Frontier", "frontier", "MAXIMIZED"]

#: metrics that a frontier maximises by default (a good for the designer)
MAXIMIZED = ("eavesdropper_error",)


def duality_check(model: MDP, objective: Objective, constraints, lp_result) -> dict:
    """Dual value ``D(mu*)`` by RVI on the Lagrangian, compared with the LP optimum."""
    bounds = _bound_rows(constraints)
    mu = [m["multiplier"] for m in lp_result.extra["multipliers"]]
    lag = lagrangian_objective(objective, bounds, mu)
    rvi = solve_rvi(model, lag)
    dual = rvi.objective - sum(sig * mu_k * b for (_, sig, b), mu_k in zip(bounds, mu, strict=True))
    primal = lp_result.objective
    return {
        "lagrangian_value": rvi.objective,
        "dual_value": dual,
        "primal_value": primal,
        "gap": abs(dual - primal) / max(1.0, abs(primal)),
    }


def purify(
    model: MDP, objective: Objective, constraints, lp_result, *, tie_tols=(1e-9, 1e-7, 1e-5)
):
    """Basic optimal policy (at most one randomized state) for one active constraint.

    Returns ``(policy, evaluation, info)``; ``info["basic"]`` says whether it succeeded,
    ``info["randomized_state"]`` names the state and ``info["probability"]`` its
    transmit probability. The policy meets the active bound exactly; its optimality is
    certified by :func:`duality_check` (as :meth:`secopt.problem.Problem.solve` does),
    not by the LP's own value, which on badly truncated problems can be off by 1e-3.
    """
    bounds = _bound_rows(constraints)
    mult = lp_result.extra["multipliers"]
    # active: at the bound, or with a multiplier whose share of the Lagrangian is not
    # interior-point noise (an inactive bound's multiplier comes back as ~1e-8)
    scale = max(1.0, abs(lp_result.objective))
    active = [
        i
        for i, m in enumerate(mult)
        if m["active"] or m["multiplier"] * max(1.0, abs(m["bound"])) > 1e-6 * scale
    ]
    info = {"basic": lp_result.randomized_states <= len(active), "method": "interior point"}
    if len(active) != 1:
        return lp_result.policy, None, info
    k = active[0]
    metric, sig, b = bounds[k]
    # complementary slackness: the inactive bounds' multipliers are zero, not their noise
    mu = [m["multiplier"] if i == k else 0.0 for i, m in enumerate(mult)]
    lag_obj = lagrangian_objective(objective, bounds, mu)
    cost = model.cost(lag_obj)
    start = (lp_result.policy >= 0.5).astype(float)
    start[:, 0] = 1.0 - start[:, 1]
    pol, ev, h, _, _ = improve_policy(model, start, cost, lag_obj, tie_tol=1e-12)
    hf = np.where(np.isfinite(h), h, np.finfo(float).max / 4)
    q = (cost + model.P @ hf).reshape(model.n_states, model.n_actions)
    gap = np.abs(q[:, 1] - q[:, 0]) / np.maximum(np.abs(q).max(axis=1), 1.0)
    lp_mass = lp_result.distribution

    def value(p: np.ndarray) -> float:
        return evaluate_policy(model, p, lag_obj).metrics[metric]

    target = b

    def by_ties(tol):
        ties = np.flatnonzero((gap <= tol) & np.isfinite(h))
        ties = ties[np.argsort(-lp_mass[ties], kind="stable")]
        seq = [pol.copy()]
        seq[0][ties] = [1.0, 0.0]
        for s in ties:
            nxt = seq[-1].copy()
            nxt[s] = [0.0, 1.0]
            seq.append(nxt)
        vals = [value(p) for p in seq]
        found = _cross_bound(seq, [v - target for v in vals], ties, lambda p: value(p) - target)
        if found is not None:
            out, s = found
            ev = evaluate_policy(model, out, objective)
            p = float(out[s, 1])
            return (
                out,
                ev,
                {
                    "basic": True,
                    "method": "Lagrangian ties + Brent",
                    "randomized_state": s if 0 < p < 1 else None,
                    "probability": p,
                    "tie_tolerance": tol,
                    "ties": int(ties.size),
                    "multipliers": list(mu),
                },
            )
        if not ties.size and abs(vals[0] - target) <= 1e-9 * max(1.0, abs(target)):
            ev = evaluate_policy(model, pol, objective)
            return (
                pol,
                ev,
                {
                    "basic": True,
                    "method": "deterministic Lagrangian optimum",
                    "multipliers": list(mu),
                },
            )
        return None

    def by_bisection():
        found = _bracket_by_multiplier(model, objective, bounds, mu, k, pol, lp_mass)
        if found is None:
            return None
        out, s, p, mu_k, n_diff = found
        ev = evaluate_policy(model, out, objective)
        return (
            out,
            ev,
            {
                "basic": True,
                "method": "multiplier bisection + Brent",
                "randomized_state": s if 0 < p < 1 else None,
                "probability": float(p),
                "multiplier": mu_k,
                "multipliers": [mu_k if i == k else m for i, m in enumerate(mu)],
                "switched_states": n_diff,
            },
        )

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


def _bracket_by_multiplier(model, objective, bounds, mu, k, start, order_mass, max_iter=200):
    """Basic policy for active bound ``k`` when the LP's multiplier is too inaccurate for
    the ties to bracket the bound.

    With the other multipliers fixed, the violation sigma (m - b) of the bound under the
    deterministic Lagrangian optimum at multiplier t is non-increasing in t: it is a
    supergradient of the concave Lagrangian dual D(t). Bisection on t (policy iteration at each t, warm-started) finds
    t_lo < t_hi, 1e-13 apart relatively, whose optima lie on either side of the bound; both
    are optimal at the breakpoint t*. Their differing states are switched one at a time
    and Brent's method finds the probability at the state where the bound is crossed.
    Returns ``(policy, state, probability, t*, n_switched)`` or ``None``.
    """
    from secopt.solvers.pi import solve_pi

    metric, sig, b = bounds[k]

    def optimum(t, init):
        w = list(mu)
        w[k] = t
        r = solve_pi(model, lagrangian_objective(objective, bounds, w), initial=init)
        return r.policy, sig * (r.metrics[metric] - b)  # > 0: bound violated

    def slack_of(p):
        return sig * (evaluate_policy(model, p).metrics[metric] - b)

    init = (start >= 0.5).astype(float)
    init[:, 0] = 1.0 - init[:, 1]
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
    out, s = found
    return out, s, float(out[s, 1]), 0.5 * (lo + hi), int(diff.size)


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


# --------------------------------------------------------------------- frontier
@dataclasses.dataclass(frozen=True)
class Frontier:
    """Exact trade-off boundary between two metrics.

    Attributes
    ----------
    x_metric, y_metric : str
    y_sense : str
        ``"min"`` (lower boundary) or ``"max"`` (upper boundary).
    vertices : (V, 2) ndarray
        ``(x, y)`` of the deterministic vertex policies, sorted by ``x``.
    multipliers : (V,) ndarray
        For each vertex, a weight ``t`` such that the vertex minimises ``±y + t x``.
    policies : list of ndarray
        Vertex policies (transmit probability per state).
    points : (K, 2) ndarray
        ``K`` points along the boundary (vertices and mixtures between them).
    point_policy : list of str
        For each point: ``"v<i>"`` or ``"mix:v<i>-v<j>"``.
    sweep : list of (beta, x, y)
        The beta-sweep points of the paper's weighted objective.
    """

    x_metric: str
    y_metric: str
    y_sense: str
    vertices: np.ndarray
    multipliers: np.ndarray
    policies: list
    points: np.ndarray
    point_policy: list
    point_multiplier: np.ndarray
    sweep: list

    def to_csv(self) -> str:
        lines = ["x,y,multiplier,policy_id,x_metric,y_metric"]
        for (x, y), t, pid in zip(
            self.points, self.point_multiplier, self.point_policy, strict=True
        ):
            lines.append(f"{x:.15g},{y:.15g},{t:.15g},{pid},{self.x_metric},{self.y_metric}")
        return "\n".join(lines) + "\n"


def _solve_weighted(model, x_metric, y_metric, ysign, t, initial=None):
    from secopt.solvers.pi import solve_pi

    w = {y_metric: ysign * 1.0}
    w[x_metric] = w.get(x_metric, 0.0) + t
    r = solve_pi(model, Objective.from_weights(w), initial=initial)
    return r.metrics[x_metric], r.metrics[y_metric], r.policy


def frontier(
    model: MDP,
    x_metric: str,
    y_metric: str,
    *,
    points: int = 50,
    y_sense: str | None = None,
    betas=None,
    x_max: float | None = None,
    max_vertices: int = 500,
) -> Frontier:
    """Exact convex trade-off boundary of ``(x_metric, y_metric)`` (module docstring).

    ``x_metric`` is minimised; ``y_metric`` is minimised unless it is in
    :data:`MAXIMIZED` (or ``y_sense="max"``). The boundary is computed for
    ``x <= x_max`` (default ``10 * min x``): its far end (schedules that almost never
    transmit) is set by the truncation, not by the problem (theorem
    ``infinite_horizon_info_thm``). The last point is the exact mixture at ``x_max``.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> fr = frontier(known_model(s, Channel(0.6, 0.6), 20), "estimation_error", "information", points=5)
    >>> bool(np.all(np.diff(fr.vertices[:, 1]) <= 1e-12))
    True
    """
    for m, where in ((x_metric, "--x"), (y_metric, "--y")):
        if m not in METRICS:
            raise InputError(f"{where}: unknown metric {m!r}, expected one of {', '.join(METRICS)}")
    if x_metric == y_metric:
        raise InputError(f"--x and --y must differ, found {x_metric!r} twice")
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise InputError(f"--points must be an integer >= 2, found {points!r}")
    sense = y_sense or ("max" if y_metric in MAXIMIZED else "min")
    if sense not in ("min", "max"):
        raise InputError(f"y_sense must be 'min' or 'max', found {y_sense!r}")
    ys = 1.0 if sense == "min" else -1.0
    # extremes: t -> infinity (minimise x, then best y) and t -> 0 (best y, then min x)
    big = 1e6
    ends = []
    for t_y, t_x in ((1.0, big), (big, 1.0)):
        w = {y_metric: ys * t_y}
        w[x_metric] = w.get(x_metric, 0.0) + t_x
        from secopt.solvers.pi import solve_pi

        r = solve_pi(model, Objective.from_weights(w))
        ends.append((r.metrics[x_metric], ys * r.metrics[y_metric], r.policy))
    (xa, ya, pa), (xb, yb, pb) = ends  # a: small x; b: small (signed) y
    if x_max is None:
        x_max = 10.0 * abs(xa) if xa != 0 else xb
    if not (isinstance(x_max, (int, float)) and math.isfinite(x_max) and x_max > xa):
        raise InputError(
            f"x_max must be a number above the smallest {x_metric} {xa:.6g}, found {x_max!r}"
        )
    verts = {(xa, ya): pa, (xb, yb): pb}
    stack = [((xa, ya), (xb, yb))]
    while stack and len(verts) < max_vertices:
        (x1, y1), (x2, y2) = stack.pop()
        if abs(x2 - x1) <= 1e-12 * max(1.0, abs(x1)) or x1 > x_max:
            continue
        t = (y1 - y2) / (x2 - x1)  # slope of the edge is -t
        if t <= 0:
            continue
        x, y_raw, pol = _solve_weighted(model, x_metric, y_metric, ys, t, initial=verts[(x1, y1)])
        y = ys * y_raw
        edge_val = y1 + t * x1
        if y + t * x < edge_val - 1e-10 * max(1.0, abs(edge_val)) and (x, y) not in verts:
            verts[(x, y)] = pol
            stack.append(((x1, y1), (x, y)))
            stack.append(((x, y), (x2, y2)))
    keys = sorted(verts, key=lambda v: (v[0], -v[1]))
    # keep vertices up to the first one at or beyond x_max
    cut = next((i for i, k in enumerate(keys) if k[0] >= x_max), len(keys) - 1)
    keys = keys[: cut + 1]
    V = np.array([[x, ys * y] for x, y in keys])
    # weight at which each vertex is optimal: slope of its right edge (left for the last)
    slopes = [(ys * (V[j, 1] - V[j + 1, 1])) / (V[j + 1, 0] - V[j, 0]) for j in range(len(V) - 1)]
    T = np.array(slopes + slopes[-1:]) if slopes else np.array([0.0])
    pols = [verts[k][:, 1].copy() for k in keys]
    # points: vertices plus evenly spaced mixtures along x, ending at min(x_max, last x)
    xs = np.linspace(V[0, 0], min(x_max, V[-1, 0]), points)
    pts, pids, pmult = [], [], []
    for x in xs:
        j = int(np.clip(np.searchsorted(V[:, 0], x, side="right") - 1, 0, len(V) - 1))
        if j == len(V) - 1 or abs(x - V[j, 0]) <= 1e-12 * max(1.0, abs(x)):
            pts.append(V[j])
            pids.append(f"v{j}")
            pmult.append(T[j])
            continue
        a = (x - V[j, 0]) / (V[j + 1, 0] - V[j, 0])
        pts.append((1 - a) * V[j] + a * V[j + 1])
        pids.append(f"mix:v{j}-v{j + 1}")
        pmult.append((ys * (V[j, 1] - V[j + 1, 1])) / (V[j + 1, 0] - V[j, 0]))
    sweep = []
    default_betas = (0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
    for beta in betas if betas is not None else default_betas:
        x, y_raw, _ = _solve_weighted(
            model, x_metric, y_metric, ys, float(beta) / (1 - float(beta))
        )
        sweep.append((float(beta), x, y_raw))
    return Frontier(
        x_metric, y_metric, sense, V, T, pols, np.array(pts), pids, np.array(pmult), sweep
    )


def plot_frontier(fr: Frontier, path: str, title: str = "") -> None:
    """Save a PNG of the frontier (needs the ``plot`` extra: matplotlib)."""
    from secopt.io.plotting import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(fr.points[:, 0], fr.points[:, 1], "-", color="C0", lw=1.5, label="exact frontier")
    shown = fr.vertices[fr.vertices[:, 0] <= fr.points[-1, 0] * (1 + 1e-12)]
    ax.plot(shown[:, 0], shown[:, 1], "o", color="C0", ms=4, label="vertices (deterministic)")
    if fr.sweep:
        sw = np.array([(x, y) for _, x, y in fr.sweep])
        ax.plot(sw[:, 0], sw[:, 1], "x", color="C3", ms=6, label="β-sweep (paper)")
    ax.set_xlabel(fr.x_metric)
    ax.set_ylabel(fr.y_metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _finite(v: float) -> bool:
    return v is not None and math.isfinite(v)
