r"""Exact Lagrange multipliers of a constrained design by cutting planes on the dual.

For bound rows :math:`\sigma_k m_k(\pi) \le \sigma_k b_k` (scaled by :math:`s_k = \max(1, |b_k|)`)
the Lagrangian dual

.. math:: D(\mu) = \min_\pi \Big[ f(\pi) + \sum_k \mu_k\, g_k(\pi) \Big], \qquad
          g_k(\pi) = \sigma_k\,(m_k(\pi) - b_k)/s_k,

is concave and piecewise linear: the minimum of finitely many affine functions of
:math:`\mu`, one per deterministic policy. An exact oracle (Howard policy iteration on the
Lagrangian, :func:`secopt.solvers.average.pi.policy_iteration`) returns a minimising policy
:math:`\pi_j` and with it the *cut* :math:`D(\mu') \le f_j + \mu'^T g_j` for every
:math:`\mu'`. Kelley's method maximises the lower envelope of the cuts found so far,

.. math:: \max_{\theta,\; 0 \le \mu \le U}\; \theta \quad\text{s.t.}\quad
          \theta \le f_j + \mu^T g_j \;\; \forall j,

a small LP (HiGHS) over a trust region around the best multipliers found so far, calls the
oracle at its solution and stops when the master's value equals the best dual value found
(:data:`DUAL_RTOL`) and the master's maximiser is not pressed against the region's edge
(else the region, not the dual, held the gap small, and it grows): by concavity the
centre is then a global maximiser :math:`\mu^*`, a
breakpoint of :math:`D`, and the master's own multipliers :math:`\theta_j \ge 0`
(:math:`\sum_j \theta_j = 1`) weight the Lagrangian-optimal policies whose mixture meets
the bounds (complementary slackness). The region grows fourfold whenever an improving step
ends on its boundary; a centre beyond :data:`MAX_BOX` means the dual grows without bound
and the bounds cannot hold together (:func:`phase_one` then measures by how much).

Phase one
    :math:`\min_\pi \max_k g_k(\pi)` is the dual of
    :math:`\max_{\mu \ge 0, \sum\mu = 1} \min_\pi \mu^T g(\pi)`, solved the same way with the
    objective :math:`f = 0` and the simplex instead of the box: its value is the least
    achievable (scaled) violation, positive exactly when the bounds are jointly infeasible.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from secopt.base.errors import SolverError
from secopt.mdp.core import MDP
from secopt.mdp.objective import BoundRow, Objective, lagrangian
from secopt.solvers.average.pi import policy_iteration

__all__ = ["Cut", "DualSolution", "dual_ascent", "phase_one", "DUAL_RTOL"]

#: the master's value and the best dual value agree to this (relative): an exact breakpoint
DUAL_RTOL = 1e-12
#: largest multiplier box tried before the bounds are declared unbounded (scaled units)
MAX_BOX = 1e12
#: oracle calls at most
MAX_CUTS = 400
#: the master LP: HiGHS's dual simplex at tight tolerances, then its defaults
MASTER_ATTEMPTS = (
    ("highs-ds", {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}),
    ("highs", {}),
    ("highs-ipm", {}),
)


@dataclasses.dataclass(frozen=True, eq=False)
class Cut:
    """A Lagrangian-optimal deterministic policy and its affine piece of the dual."""

    policy: np.ndarray
    f: float
    g: np.ndarray
    metrics: dict


@dataclasses.dataclass(frozen=True, eq=False)
class DualSolution:
    """:math:`\\mu^*` (model units), the dual value, the cuts and their optimal weights."""

    mu: np.ndarray
    value: float
    cuts: list
    weights: np.ndarray
    iterations: int
    bounded: bool


def _scales(rows: Sequence[BoundRow]) -> np.ndarray:
    return np.array([max(1.0, abs(r.bound)) for r in rows])


def _oracle(model, objective, rows, scales, mu_scaled, initial, f_weight=1.0):
    mu = mu_scaled / scales
    base = objective if f_weight else Objective.from_weights({})
    lag = lagrangian(base, rows, mu)
    pol, ev, _, _ = policy_iteration(model, lag, initial=initial)
    f = ev.value(objective) if f_weight else 0.0
    g = np.array([r.sign * (ev.metrics[r.metric] - r.bound) for r in rows]) / scales
    return Cut(pol, f, g, dict(ev.metrics))


def _master(cuts, lo, hi, simplex):
    """Kelley's master LP on the box ``[lo, hi]``: ``(theta, mu, weights)``.

    A cut that lies above another one everywhere in the box cannot bind there and is left
    out (a cut found at a tiny multiplier, e.g. "never transmit" with a metric of 1e23,
    would otherwise spoil the LP).
    """
    K = lo.size
    F = np.array([c.f for c in cuts])
    G = np.array([c.g for c in cuts])
    corners = np.array(np.meshgrid(*[(a, b) for a, b in zip(lo, hi, strict=True)])).reshape(K, -1).T
    vals = F[:, None] + G @ corners.T
    keep = vals.min(axis=1) <= vals.max(axis=1).min() * (1 + 1e-12) + 1e-300
    idx = np.flatnonzero(keep)
    # Scaled master: mu = c u with c the box's largest edge and theta = sigma t with sigma
    # the largest row coefficient, so HiGHS sees entries of order one whatever the units
    # (a box [3e10, 1e12] with coefficients ~1 left HiGHS's status "Unknown" on all three
    # attempts). The rows are the same rows divided by sigma, so their duals -- the weights
    # of the cuts -- are unchanged.
    c = max(1.0, float(np.max(hi)))
    sigma = max(1.0, float(np.max(np.abs(F[idx]))), c * float(np.max(np.abs(G[idx]), initial=0.0)))
    A_ub = np.hstack([np.ones((idx.size, 1)), -(c / sigma) * G[idx]])
    bounds = [(None, None)] + [(float(a) / c, float(b) / c) for a, b in zip(lo, hi, strict=True)]
    A_eq = b_eq = None
    if simplex:
        A_eq, b_eq = np.r_[0.0, np.full(K, c)][None, :], [1.0]
    from scipy.optimize import linprog  # HiGHS; imported when needed (about 0.15 s)

    for method, options in MASTER_ATTEMPTS:
        res = linprog(
            np.r_[-1.0, np.zeros(K)],
            A_ub=A_ub,
            b_ub=F[idx] / sigma,
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=bounds,
            method=method,
            options=options,
        )
        if res.status == 0:
            break
    if res.status != 0:
        raise SolverError(
            f"dual ascent: the master LP failed ({res.message}; {idx.size} cuts, largest "
            f"coefficient {float(np.max(np.abs(G[idx]), initial=0.0)):.3g}, multiplier box "
            f"[{float(np.min(lo)):.3g}, {float(np.max(hi)):.3g}])"
        )
    weights = np.zeros(len(cuts))
    weights[idx] = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0)
    mu = c * np.asarray(res.x[1:])
    # HiGHS meets the rows to its feasibility tolerance, so its theta can sit above the
    # envelope at its own mu (by 1.6e-11 on one N = 60 design, which then never closed
    # the gap); the envelope at mu, evaluated here, is the exact upper model value there.
    envelope = float(np.min(F[idx] + G[idx] @ mu))
    return min(sigma * float(res.x[0]), envelope), mu, weights


def _on_edge(mu, lo_box, hi_box) -> np.ndarray:
    """The multipliers on the region's edge (a lower edge at zero is the dual's own)."""
    return (mu >= hi_box * (1 - 1e-9)) | ((mu <= lo_box * (1 + 1e-9)) & (lo_box > 0))


def _ascend(model, objective, rows, mu0_scaled, initial, f_weight, simplex):
    """Kelley's method in a trust region around the best multipliers found (a stabilised
    cutting-plane method). The region reaches down to a tenth of the centre (0 for a zero
    component) and up by a radius that grows fourfold whenever an improving step ends on
    its edge, so the centre can walk anywhere and a dual that keeps growing is detected.
    Starting away from 0 (at the LP's multipliers, or at 1 in scaled units) keeps the cuts
    of policies that are optimal only at tiny multipliers (never transmitting, with a
    metric of 1e23 on a long truncation) out of the region. On the simplex (phase one) the
    region is clipped to it."""
    K = len(rows)
    scales = _scales(rows)
    center = np.asarray(mu0_scaled, dtype=float)
    if np.max(center, initial=0.0) <= 0:
        center = np.ones(K)
    cut = _oracle(model, objective, rows, scales, center, initial, f_weight)
    cuts = [cut]
    best = cut.f + float(center @ cut.g)
    radius = 0.5 * np.maximum(center, 1e-3 * float(np.max(center)))
    for it in range(1, MAX_CUTS + 1):
        lo_box = np.where(center > 0, np.maximum(center - radius, 0.1 * center), 0.0)
        hi_box = center + radius
        if simplex:
            lo_box, hi_box = np.maximum(center - radius, 0.0), np.minimum(center + radius, 1.0)
        theta, mu, weights = _master(cuts, lo_box, hi_box, simplex)
        if theta - best <= DUAL_RTOL * max(1.0, abs(best)):
            on_edge = _on_edge(mu, lo_box, hi_box) & (mu != center)
            rising = theta - best > 4.0 * np.finfo(float).eps * max(1.0, abs(best))
            if not (rising and np.any(on_edge)) or simplex:
                return DualSolution(center / scales, best, cuts, weights, it, True)
            # the gap is small only because the region is (a warm start of 3e-11 gave a
            # region 1.4e-11 wide, in which a slope of 0.008 gains 1e-13): widen it
            radius = np.where(on_edge, 4.0 * radius, radius)
            continue
        cut = _oracle(model, objective, rows, scales, mu, cuts[-1].policy, f_weight)
        cuts.append(cut)
        val = cut.f + float(mu @ cut.g)
        if val > best + DUAL_RTOL * max(1.0, abs(best)):  # a serious step: move the centre
            on_edge = _on_edge(mu, lo_box, hi_box)
            center, best = mu, val
            radius = np.where(on_edge, 4.0 * radius, radius)
            if not simplex and np.max(center) > MAX_BOX:
                return DualSolution(center / scales, best, cuts, weights, it, False)
    raise SolverError(
        f"dual ascent did not reach a breakpoint of the Lagrangian dual within {MAX_CUTS} "
        f"oracle calls (gap {theta - best:.3g})"
    )


def dual_ascent(
    model: MDP,
    objective: Objective,
    rows: Sequence[BoundRow],
    mu0: np.ndarray | None = None,
    initial: np.ndarray | None = None,
) -> DualSolution:
    """Maximise the Lagrangian dual exactly (module docstring), from multipliers ``mu0``.

    ``bounded`` is ``False`` if the dual grows without bound: the bounds are jointly
    infeasible.
    """
    mu0 = np.zeros(len(rows)) if mu0 is None else np.asarray(mu0, dtype=float) * _scales(rows)
    return _ascend(model, objective, rows, np.maximum(mu0, 0.0), initial, 1.0, False)


def phase_one(
    model: MDP, rows: Sequence[BoundRow], initial: np.ndarray | None = None
) -> DualSolution:
    """Least achievable scaled violation ``min_pi max_k g_k(pi)`` and the weights ``mu`` on
    the simplex that prove it (module docstring, "Phase one")."""
    K = len(rows)
    return _ascend(model, Objective.from_weights({}), rows, np.full(K, 1.0 / K), initial, 0.0, True)
