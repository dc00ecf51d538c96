"""Dual ascent (secopt/solvers/average/cmdp/dual_ascent.py) against an independent dual maximisation."""

import math
import warnings

import pytest

from secopt import Objective
from secopt.io.formulation import load
from secopt.solvers.solve import solve_rvi
from tests.helpers import FORMULATIONS


def test_master_tolerance_does_not_stall_the_ascent():
    """min information s.t. E[tr P] <= 5 at lambda_e = 0.45, N = 60: HiGHS's master put its
    theta 1.6e-11 above the cuts' envelope at its own multiplier, and the ascent stalled for
    400 oracle calls. The reference is the dual maximised independently: for the single
    bound, D(mu) = min_pi [information + mu (E[tr P] - 5)] by relative value iteration (a
    different algorithm from the policy iteration the ascent calls), maximised over mu by
    golden-section search (D is concave); strong duality of the constrained MDP makes
    max D the primal optimum. Golden section narrows the bracket [0, 2] to 2 x 0.618^45 ~ 1e-9,
    where D varies by at most |E[tr P] - 5| x 1e-9 < 1e-8 x (value)."""
    problem = load(
        FORMULATIONS / "design-min-information-error-budget.toml",
        ["model.truncation=60", "channel.eavesdrop=0.45", "constraint.0.at_most=5.0"],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = problem.solve("lp")
    model = res.model

    def dual(mu):
        lag = Objective.from_weights({"information": 1.0, "estimation_error": mu})
        return solve_rvi(model, lag).truncated.objective - 5.0 * mu

    lo, hi = 0.0, 2.0
    g = (math.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = dual(a), dual(b)
    for _ in range(45):
        if fa < fb:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = dual(b)
        else:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = dual(a)
    assert res.status == "optimal"
    assert res.truncated.objective == pytest.approx(max(fa, fb), rel=1e-8)
    assert res.truncated.metrics["estimation_error"] == pytest.approx(5.0, rel=1e-10)


def test_a_tiny_warm_start_does_not_end_the_ascent_inside_its_region():
    """A warm start of 3e-11 (the unichain LP's multiplier on a nearly decomposable chain)
    made a region 1.4e-11 wide, in which the first cut's slope 0.008 gains only 1e-13, below
    DUAL_RTOL: the ascent stopped at mu = 3e-11 and the design was refused. Reference: the
    dual maximised independently over the enumerated deterministic policies of this
    3-state model (D(mu) = min_j f_j + mu g_j, a concave piecewise-linear function, whose
    maximum over mu >= 0 is at a crossing of two pieces or at mu = 0)."""
    import itertools

    import numpy as np

    from secopt import MDP, evaluate_policy
    from secopt.mdp.objective import Constraint, bound_rows
    from secopt.solvers.average.cmdp.dual_ascent import dual_ascent

    rng = np.random.default_rng(7)
    P = rng.random((2, 3, 3))
    P /= P.sum(axis=2, keepdims=True)
    c, d = rng.random((3, 2)), rng.random((3, 2))
    m = MDP.from_arrays(P, {"c": c, "d": d})
    pieces = []
    for acts in itertools.product(range(2), repeat=3):
        ev = evaluate_policy(m, m.deterministic(np.array(acts)))
        pieces.append((ev.metrics["c"], ev.metrics["d"]))
    budget = float(np.median([p[1] for p in pieces]))
    free_d = min(pieces, key=lambda p: p[0])[1]
    assert free_d > budget  # the bound binds
    f = np.array([p[0] for p in pieces])
    g = np.array([p[1] - budget for p in pieces])
    crossings = [0.0] + [
        (f[j] - f[i]) / (g[i] - g[j]) for i in range(len(f)) for j in range(len(f)) if g[i] != g[j]
    ]
    best = max(float(np.min(f + mu * g)) for mu in crossings if mu >= 0)
    rows = bound_rows(Constraint("d", at_most=budget))
    for mu0 in (None, np.array([3e-11])):
        sol = dual_ascent(m, Objective({"c": 1.0}), rows, mu0)
        assert sol.value == pytest.approx(best, rel=1e-12)
