r"""Exact trade-off frontiers between two metrics (non-inferior set estimation).

The lower boundary of the achievable set :math:`\{(x(\pi), y(\pi))\}` over stationary
policies is convex and piecewise linear. Its vertices are deterministic policies that
minimise :math:`y + t\,x` for some :math:`t \ge 0`, and its edges are mixtures (randomized
policies). Starting from the two extreme vertices, each edge with slope :math:`-t` is
tested by solving the weighted problem at that :math:`t` (policy iteration, exact). A new
vertex below the edge splits it, and no new vertex means the edge is exact (Cohon 1979).
A metric that is *maximised* (``eavesdropper_error`` by default) enters with weight
:math:`-1`. The paper's beta sweep (eq. (21), infinite_horizon_problem_full_CSI) is
reported beside the frontier: its points are vertices.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.executor import SERIAL
from secopt.base.tolerances import TRUNCATION_RTOL
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import Constraint, Objective, bound_rows
from secopt.models.extension import estimation
from secopt.models.tails import untruncated
from secopt.solvers.average.cmdp.certify import certify
from secopt.solvers.average.pi import policy_iteration

__all__ = ["Frontier", "frontier", "MAXIMIZED"]

#: metrics that a frontier maximises by default (a good for the designer)
MAXIMIZED = ("eavesdropper_error",)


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
        Vertex policies, ``(S, A)`` action probabilities each (deterministic).
    points : (K, 2) ndarray
        ``K`` points along the boundary (vertices and mixtures between them).
    point_policy : list of str
        For each point: ``"v<i>"`` or ``"mix:v<i>-v<j>"``.
    sweep : list of (beta, x, y)
        The beta-sweep points of the paper's weighted objective.
    untruncated : list of Untruncated
        For each vertex, its policy's metrics on the untruncated model (extended beyond N,
        :mod:`secopt.models.tails`) with a status per metric. The frontier itself is the
        truncated model's; where a vertex's untruncated value differs, the truncation
        drives that part of the curve.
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
    untruncated: list = dataclasses.field(default_factory=list)

    def vertex_status(self, j: int) -> str:
        """``exact`` if vertex ``j``'s untruncated x and y equal the truncated ones (to
        :data:`~secopt.base.tolerances.TRUNCATION_RTOL`), else the worse status (``inf``,
        ``truncation-driven``, ``differs``)."""
        u = self.untruncated[j]
        worst = "exact"
        for m, val in ((self.x_metric, self.vertices[j, 0]), (self.y_metric, self.vertices[j, 1])):
            st = u.status[m]
            if st in ("inf", "truncation-driven"):
                return st
            if abs(u.metrics[m] - val) > TRUNCATION_RTOL * max(1.0, abs(val)):
                worst = "differs"
        return worst

    def driven_by_truncation(self) -> list[int]:
        """Vertices whose untruncated values are not the frontier's (see :meth:`vertex_status`)."""
        return [j for j in range(len(self.untruncated)) if self.vertex_status(j) != "exact"]

    def to_csv(self) -> str:
        """The points and every vertex, by x: a vertex row carries its policy's
        untruncated values and :meth:`vertex_status`; a mixture row is ``mixture``, or
        ``mixture (truncation-driven)`` when either of its vertices is not exact."""
        lines = ["x,y,multiplier,policy_id,x_metric,y_metric,x_untruncated,y_untruncated,status"]
        rows = list(
            zip(
                self.points[:, 0],
                self.points[:, 1],
                self.point_multiplier,
                self.point_policy,
                strict=True,
            )
        )
        listed = {pid for *_, pid in rows}
        x_end = self.points[-1, 0] * (1 + 1e-12) if len(self.points) else np.inf
        for j, (x, y) in enumerate(self.vertices):
            if f"v{j}" not in listed and x <= x_end:
                rows.append((x, y, self.multipliers[j], f"v{j}"))
        rows.sort(key=lambda r: (r[0], r[3]))
        for x, y, t, pid in rows:
            row = f"{x:.15g},{y:.15g},{t:.15g},{pid},{self.x_metric},{self.y_metric}"
            if pid.startswith("v") and self.untruncated:
                j = int(pid[1:])
                u = self.untruncated[j].metrics
                row += f",{u[self.x_metric]:.15g},{u[self.y_metric]:.15g},{self.vertex_status(j)}"
            elif pid.startswith("mix:") and self.untruncated:
                ends = [int(v[1:]) for v in pid[4:].split("-")]
                exact = all(self.vertex_status(j) == "exact" for j in ends)
                row += ",,," + ("mixture" if exact else "mixture (truncation-driven)")
            else:
                row += ",,,mixture"
            lines.append(row)
        return "\n".join(lines) + "\n"


def _optimum(model, weights, constraints, initial=None):
    """The optimum of a weighted objective: policy iteration, or the certified basic
    optimum when there are budgets (:func:`secopt.solvers.average.cmdp.certify.certify`)."""
    obj = Objective.from_weights(weights)
    if not constraints:
        pol, ev, _, _ = policy_iteration(model, obj, initial=initial)
        return pol, ev.metrics
    r = certify(model, obj, constraints)
    return r.policy, r.truncated.metrics


def _solve_weighted(model, x_metric, y_metric, ysign, t, constraints, initial=None):
    w = {y_metric: ysign * 1.0}
    w[x_metric] = w.get(x_metric, 0.0) + t
    pol, metrics = _optimum(model, w, constraints, initial)
    return metrics[x_metric], metrics[y_metric], pol


def _beta_point(beta, *, model, x_metric, y_metric, ysign, constraints):
    """One point of the paper's beta sweep (a task of the executor)."""
    x, y_raw, _ = _solve_weighted(
        model, x_metric, y_metric, ysign, float(beta) / (1 - float(beta)), constraints
    )
    return float(beta), x, y_raw


#: points along a frontier at most (each point is a mixture of two vertices: 10,000 points
#: already resolve any plot)
MAX_POINTS = 10_000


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
    constraints: Sequence[Constraint] | Constraint = (),
    executor=None,
    progress: bool = False,
) -> Frontier:
    """Exact convex trade-off boundary of ``(x_metric, y_metric)`` (module docstring).

    ``x_metric`` is minimised; ``y_metric`` is minimised unless it is in
    :data:`MAXIMIZED` (or ``y_sense="max"``). The boundary is computed for
    ``x <= x_max`` (default ``10 * min x``): its far end (schedules that almost never
    transmit) is set by the truncation, not by the problem (Theorem 5.5,
    infinite_horizon_info_thm). The last point is the exact mixture at ``x_max``.

    With ``constraints`` (budgets on other metrics) the boundary is that of the achievable
    set under the budgets, still convex; each weighted problem is then a constrained
    design, solved to its certified basic optimum, so vertices may randomize.

    ``executor`` runs the beta sweep's independent solves (:mod:`secopt.base.executor`;
    default: here, one after the other). ``progress`` shows the weighted solves and the
    vertices found so far on stderr (tqdm; the total is not known in advance).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> fr = frontier(known_model(s, Channel(0.6, 0.6), 20), "estimation_error", "information", points=5)
    >>> bool(np.all(np.diff(fr.vertices[:, 1]) <= 1e-12))
    True
    """
    validate.instance(model, "model", MDP)
    model.check_metrics([x_metric], "x_metric")
    model.check_metrics([y_metric], "y_metric")
    if x_metric == y_metric:
        raise InputError(f"x_metric and y_metric must differ, found {x_metric!r} twice")
    points = validate.integer(points, "points", minimum=2, maximum=MAX_POINTS)
    max_vertices = validate.integer(max_vertices, "max_vertices", minimum=2)
    sense = y_sense or ("max" if y_metric in MAXIMIZED else "min")
    validate.choice(sense, "y_sense", ("min", "max"))
    if x_max is not None:
        x_max = validate.real(x_max, "x_max")
    bound_rows(constraints)  # a Constraint or a sequence of them, each a Constraint
    constraints = (constraints,) if isinstance(constraints, Constraint) else tuple(constraints)
    if betas is not None:
        betas = [
            validate.real(b, "betas", minimum=0.0, maximum=1.0, strict_min=True, strict_max=True)
            for b in betas
        ]
    ys = 1.0 if sense == "min" else -1.0
    # extremes: t -> infinity (minimise x, then best y) and t -> 0 (best y, then min x)
    big = 1e6
    ends = []
    for t_y, t_x in ((1.0, big), (big, 1.0)):
        w = {y_metric: ys * t_y}
        w[x_metric] = w.get(x_metric, 0.0) + t_x
        pol, metrics = _optimum(model, w, constraints)
        ends.append((metrics[x_metric], ys * metrics[y_metric], pol))
    (xa, ya, pa), (xb, yb, pb) = ends  # a: small x; b: small (signed) y
    if x_max is None:
        x_max = 10.0 * abs(xa) if xa != 0 else xb
    if not (math.isfinite(x_max) and x_max > xa):
        raise InputError(
            f"x_max must be a number above the smallest {x_metric} {xa:.6g}, found {x_max!r}"
        )
    verts = {(xa, ya): pa, (xb, yb): pb}
    stack = [((xa, ya), (xb, yb))]
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(desc="frontier", unit="solve", file=sys.stderr, leave=False)
    while stack and len(verts) < max_vertices:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(vertices=len(verts))
        (x1, y1), (x2, y2) = stack.pop()
        if abs(x2 - x1) <= 1e-12 * max(1.0, abs(x1)) or x1 > x_max:
            continue
        t = (y1 - y2) / (x2 - x1)  # slope of the edge is -t
        if t <= 0:
            continue
        x, y_raw, pol = _solve_weighted(
            model, x_metric, y_metric, ys, t, constraints, initial=verts[(x1, y1)]
        )
        y = ys * y_raw
        edge_val = y1 + t * x1
        if y + t * x < edge_val - 1e-10 * max(1.0, abs(edge_val)) and (x, y) not in verts:
            verts[(x, y)] = pol
            stack.append(((x1, y1), (x, y)))
            stack.append(((x, y), (x2, y2)))
    if bar is not None:
        bar.close()
    keys = sorted(verts, key=lambda v: (v[0], -v[1]))
    # keep vertices up to the first one at or beyond x_max
    cut = next((i for i, k in enumerate(keys) if k[0] >= x_max), len(keys) - 1)
    keys = keys[: cut + 1]
    V = np.array([[x, ys * y] for x, y in keys])
    # weight at which each vertex is optimal: slope of its right edge (left for the last)
    slopes = [(ys * (V[j, 1] - V[j + 1, 1])) / (V[j + 1, 0] - V[j, 0]) for j in range(len(V) - 1)]
    T = np.array(slopes + slopes[-1:]) if slopes else np.array([0.0])
    pols = [verts[k] for k in keys]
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
    default_betas = (0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
    sweep = (SERIAL if executor is None else executor).map(
        _beta_point,
        list(betas if betas is not None else default_betas),
        model=model,
        x_metric=x_metric,
        y_metric=y_metric,
        ysign=ys,
        constraints=constraints,
    )
    tails = () if estimation(model) is None else estimation(model).tails
    unt = [untruncated(model, verts[k], evaluate_policy(model, verts[k]), tails) for k in keys]
    return Frontier(
        x_metric, y_metric, sense, V, T, pols, np.array(pts), pids, np.array(pmult), sweep, unt
    )
