"""Constrained MDPs whose start reaches several closed classes (secopt.solvers.average.multichain_lp)."""

import numpy as np
import pytest

from secopt import MDP, Constraint, Objective, SolverError, solve


def two_traps_with_a_budget():
    """State 0 moves to trap 1 (cost 3, bad 0) or trap 2 (cost 1, bad 1), both absorbing."""
    P = np.zeros((2, 3, 3))
    P[0, 0, 1] = P[1, 0, 2] = 1.0
    P[:, 1, 1] = P[:, 2, 2] = 1.0
    return MDP.from_arrays(P, {"cost": [[0, 0], [3, 3], [1, 1]], "bad": [[0, 0], [0, 0], [1, 1]]})


@pytest.mark.parametrize("b", [0.25, 0.5, 0.75])
def test_two_traps_under_a_budget_randomize_at_the_start(b):
    """Hand derivation: going to trap 1 with probability p gives average cost 3p + (1 - p)
    and bad 1 - p; bad <= b forces p >= 1 - b, so the optimum is 3 - 2b at p = 1 - b, and
    relaxing b by d lowers it by 2d (multiplier 2). The unichain LP alone answered 3.0
    at b = 0.25 (duality gap 0.67) and failed at 0.5; the multichain LP answered then. Now
    the certified design mixes the two Lagrangian optima at the start directly (the chain
    never returns there, so the mixture is fitted to exact evaluations: secopt.solvers.
    mixture, "Long returns"), and either way the answer is certified."""
    r = solve(two_traps_with_a_budget(), Objective({"cost": 1.0}), Constraint("bad", at_most=b))
    assert r.status == "optimal"
    assert r.objective == pytest.approx(3 - 2 * b, rel=1e-12)
    np.testing.assert_allclose(r.policy[0], [1 - b, b], atol=1e-12)
    assert r.bounds[0].multiplier == pytest.approx(2.0, rel=1e-9)
    assert r.certificate.gap <= 1e-9


def test_a_multichain_optimum_no_stationary_policy_attains_is_refused():
    """State 0 stays (cost 1, bad 1) or moves to an absorbing state 1 (cost 3, bad 0).
    A stationary policy that moves with any probability q > 0 ends in state 1 (cost 3);
    staying forever has bad 1. With bad <= 1/2 the best stationary cost is 3, while
    deciding once at the start (stay forever or move, each with probability 1/2) costs
    2: the multichain LP's value. secopt says so instead of returning either."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[1, 0, 1] = P[:, 1, 1] = 1.0
    m = MDP.from_arrays(
        P, {"cost": [[1, 1], [3, 3]], "bad": [[1, 1], [0, 0]]}, actions=("stay", "move")
    )
    with pytest.raises(SolverError, match=r"over all policies is 2 .*no stationary policy"):
        solve(m, Objective({"cost": 1.0}), Constraint("bad", at_most=0.5))


@pytest.mark.parametrize("b, cost", [(0.0, 3.0), (1.0, 1.0)])
def test_the_certificate_of_a_multichain_lagrangian_is_not_a_false_alarm(b, cost):
    """At b = 0 only trap 1 is allowed (cost 3); at b = 1 the free optimum (trap 2, cost
    1) meets the bound. The Lagrangian's optimal gain depends on the state (two traps),
    where RVI stops; the certificate then comes from multichain policy iteration, and a
    right answer passes it (a failed one would raise)."""
    r = solve(two_traps_with_a_budget(), Objective({"cost": 1.0}), Constraint("bad", at_most=b))
    assert r.objective == pytest.approx(cost, rel=1e-12)
    assert r.certificate.gap <= 1e-12 and not any("inaccurate" in n for n in r.notes)
