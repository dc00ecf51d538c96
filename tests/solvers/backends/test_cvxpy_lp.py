"""The cvxpy adapter: another solver (HiGHS) on the scaled dual gives Clarabel's answer,
and cvxpy's route with Clarabel gives the direct adapter's."""

import numpy as np
import pytest

from secopt import Channel, Constraint, Objective, known_model, solve_lp, unknown_model
from secopt.mdp.objective import bound_rows
from secopt.solvers.average.cmdp.certify import metric_range
from secopt.solvers.average.lp import CLARABEL_SETTINGS
from secopt.solvers.backends import clarabel as clarabel_lp
from secopt.solvers.backends import cvxpy_lp
from secopt.solvers.backends.scaled_lp import scaled_dual


def test_highs_through_cvxpy_gives_the_same_policy_and_value(paper_system):
    """HiGHS's simplex and Clarabel's interior point, two independent LP algorithms, end
    (after the same crossover) on the same policy and exact value. (cvxpy's oldest allowed
    release has no HiGHS interface: skipped there.)"""
    import cvxpy as cp

    if "HIGHS" not in cp.installed_solvers():
        pytest.skip("cvxpy has no HiGHS interface here")
    m = known_model(paper_system, Channel(0.6, 0.5), 20)
    obj = Objective.information_tradeoff(0.3)
    highs = solve_lp(m, obj, solver="HIGHS", settings={}, successive=False)
    clarabel = solve_lp(m, obj, successive=False)
    assert highs.solver.stats["name"] == "HIGHS"
    np.testing.assert_array_equal(highs.policy, clarabel.policy)
    assert highs.objective == pytest.approx(clarabel.objective, rel=1e-12)


@pytest.mark.parametrize("budget", [False, True])
def test_cvxpys_clarabel_route_and_the_direct_adapter_solve_one_problem(paper_system, budget):
    """The same ScaledDual through cvxpy (its canonicalisation) and straight to Clarabel:
    the same LP, so the unknowns, the pair multipliers and the value agree to the solver's
    tolerance (1e-8), with a metric bound (a multiplier mu) and without."""
    m = unknown_model(paper_system, Channel(0.6, 0.5), 5)
    obj = Objective.information_tradeoff(0.3)
    lo = metric_range(m, "estimation_error")[0]
    free = solve_lp(m, obj).truncated.metrics["estimation_error"]
    bound = Constraint("estimation_error", at_most=0.5 * (lo + free))  # below the free optimum
    rows = bound_rows(bound) if budget else []
    weight = m.magnitude(obj)
    dual = scaled_dual(m, rows, weight)
    cost = m.cost(obj)[dual.pair_ok] / dual.ws
    rhs = cost / np.abs(cost).max()
    bvec = np.array([r.sign * r.bound for r in rows])
    via = cvxpy_lp.solve(dual, rhs, bvec, "CLARABEL", CLARABEL_SETTINGS)
    direct = clarabel_lp.solve(dual, rhs, bvec, CLARABEL_SETTINGS)
    assert via.status == direct.status == "optimal"
    assert direct.value == pytest.approx(via.value, rel=1e-8, abs=1e-10)
    np.testing.assert_allclose(direct.y, via.y, atol=1e-7)
    np.testing.assert_allclose(direct.z[dual.nu :], via.z[dual.nu :], rtol=1e-6)
    if budget:
        assert direct.z[-1] > 1e-3  # the bound binds: its multiplier is positive
    assert (direct.z.size, direct.y.size) == (dual.nu + 1 + len(rows), dual.A.shape[0])
