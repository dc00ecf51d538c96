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
