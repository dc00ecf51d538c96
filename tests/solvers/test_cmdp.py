"""Constrained LP: an independent solver, strong duality through RVI, infeasibility."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from secopt import (
    Channel,
    Constraint,
    InfeasibleError,
    Objective,
    TruncationWarning,
    known_model,
    solve_rvi,
)
from secopt.solvers.lp import metric_range, solve_lp
from secopt.problem import Problem
from tests.helpers import random_problem


def _highs(model, objective, metric, bound):
    """The same constrained occupation LP, built directly and solved by scipy's HiGHS."""
    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    A_eq = sp.vstack([E - model.P.T, sp.csr_array(np.ones((1, L)))]).tocsr()
    b_eq = np.r_[np.zeros(S), 1.0]
    r = linprog(
        model.cost(objective),
        A_ub=model.metrics[metric][None, :],
        b_ub=[bound],
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=(0, None),
        method="highs",
    )
    assert r.status == 0
    return r.fun


@pytest.mark.parametrize("bound", [5.0, 6.0, 8.0])
def test_information_under_error_budget(paper_system, paper_channel, bound):
    m = known_model(paper_system, paper_channel, 10)
    obj = Objective({"information": 1.0})
    con = Constraint("estimation_error", at_most=bound)
    r = solve_lp(m, obj, [con])
    ref = _highs(m, obj, "estimation_error", bound)
    assert r.objective == pytest.approx(ref, rel=1e-6)
    (mult,) = r.extra["multipliers"]
    assert mult["active"] and mult["multiplier"] > 0
    assert r.metrics["estimation_error"] == pytest.approx(bound, rel=1e-6)
    # strong duality, checked by an unconstrained RVI solve of the Lagrangian
    lag = Objective({"information": 1.0, "estimation_error": mult["multiplier"]})
    dual_value = solve_rvi(m, lag).objective - mult["multiplier"] * bound
    assert dual_value == pytest.approx(r.objective, rel=1e-6)


def test_infeasible_budget_reports_range(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 10)
    lo, hi = metric_range(m, "transmission_rate")
    assert lo == pytest.approx(0.0, abs=1e-7) and hi == pytest.approx(1.0, abs=1e-7)
    with pytest.raises(InfeasibleError) as exc:
        solve_lp(
            m, Objective({"information": 1.0}), [Constraint("transmission_rate", at_least=1.5)]
        )
    assert exc.value.ranges["transmission_rate"][1] == pytest.approx(1.0, abs=1e-7)


def test_slack_constraint_is_inactive(paper_system, paper_channel):
    """At beta = 0.05 the unconstrained optimum waits sometimes (rate < 1, checked), so
    rate <= 1 is slack: same optimum, zero multiplier (complementary slackness)."""
    m = known_model(paper_system, paper_channel, 10)
    obj = Objective.information_tradeoff(0.05)
    free = solve_lp(m, obj)
    assert free.metrics["transmission_rate"] < 0.99
    r = solve_lp(m, obj, [Constraint("transmission_rate", at_most=1.0)])
    assert r.objective == pytest.approx(free.objective, rel=1e-7)
    assert r.extra["multipliers"][0]["multiplier"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(
    "kwargs", [{}, {"at_most": float("nan")}, {"at_least": 2.0, "at_most": 1.0}]
)
def test_bad_constraints(kwargs):
    with pytest.raises(ValueError):
        Constraint("estimation_error", **kwargs)
    with pytest.raises(ValueError, match="unknown metric"):
        Constraint("nope", at_most=1.0)


def test_rvi_rejects_constraints(paper_system):

    p = Problem(
        paper_system,
        Channel(0.6, 0.6),
        Objective({"information": 1.0}),
        constraints=(Constraint("estimation_error", at_most=6.0),),
        method="rvi",
    )
    with pytest.raises(ValueError, match="cannot handle"):
        p.solve()


def _budget_problem(m, obj, frac):
    """Problem with an at_most bound at ``frac`` of the achievable range of the first
    metric the objective does not weigh; ``(None, metric, None)`` if that range is empty."""
    metric = next(
        k for k in ("estimation_error", "transmission_rate", "information") if k not in obj.weights
    )
    lo, hi = metric_range(m, metric)
    if not hi - lo > 1e-6:
        return None, metric, None
    b = lo + frac * (hi - lo)
    p = Problem(
        system=m.info["system"],
        channel=m.info["channel"],
        objective=obj,
        constraints=(Constraint(metric, at_most=b),),
        truncation=m.info["N"],
    )
    return p, metric, b


@pytest.mark.parametrize(
    "seed, frac", [(879521323, 0.3), (1460115056, 0.3), (4161997890, 0.02), (100000, 0.1)]
)
def test_basic_optimum_when_lp_multiplier_is_too_coarse_for_ties(seed, frac):
    """Random problems (from sweeps) whose bound pushes the chain onto the truncation
    boundary (boundary mass 0.44-0.68) with multipliers up to 2.7e7. There the interior
    point's policy misses the bound by up to 5e-4, Clarabel's own value is off by up to
    1e-3 (seed 4161997890), and the Lagrangian ties do not bracket the bound (or, at 1e-5,
    give a policy 4e-6 from optimal: seed 100000); bisection on the multiplier does.
    Checked by the bound held exactly and the RVI duality gap (weak duality makes it a
    certificate), and against HiGHS on the plain occupation LP where HiGHS is accurate."""
    m, obj = random_problem(seed)
    p, metric, b = _budget_problem(m, obj, frac)
    with pytest.warns(TruncationWarning):
        r = p.solve()
    assert r.status == "optimal" and r.extra["basic"]["method"] == "multiplier bisection + Brent"
    if seed != 100000:  # there HiGHS itself is 3.4e-6 below the certified optimum
        assert r.objective == pytest.approx(_highs(m, obj, metric, b), rel=1e-7)
    assert r.metrics[metric] == pytest.approx(b, rel=1e-12)
    assert r.extra["duality"]["gap"] <= 1e-8


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), frac=st.sampled_from([0.1, 0.3, 0.7]))
def test_constrained_optimum_is_certified_on_random_problems(seed, frac):
    """Property: for a bound at a fraction of a metric's achievable range, the returned
    policy meets it and its value equals the Lagrangian dual bound D(mu) computed by RVI
    (weak duality makes that an optimality certificate), to 1e-6."""
    prob = random_problem(seed)
    if prob is None:
        return
    p, metric, b = _budget_problem(*prob, frac)
    if p is None:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    assert r.status == "optimal"
    assert r.metrics[metric] <= b + 1e-9 * max(1.0, abs(b))
    assert r.extra["duality"]["gap"] <= 1e-6


def test_inactive_bound_with_noise_multiplier_does_not_block_purification(paper_system):
    """E[I_e] <= 0.6 is slack (0.535 at the optimum) but the interior point returns its
    multiplier as 1.9e-8; counting it as active made the design look like a two-constraint
    one and left a policy randomized in 22 states. One active bound: one randomized state,
    the value of HiGHS on the plain LP (accurate at N = 10), and a zero duality gap."""
    obj = Objective({"eavesdropper_error": -1.0, "transmission_rate": 1e-4})
    cons = (
        Constraint("estimation_error", at_most=6.0),
        Constraint("information", at_most=0.6),
    )
    p = Problem(paper_system, Channel(0.6, 0.6), obj, constraints=cons, truncation=10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    assert r.status == "optimal" and r.randomized_states == 1
    assert r.metrics["estimation_error"] == pytest.approx(6.0, rel=1e-12)
    assert r.metrics["information"] < 0.6
    assert r.objective == pytest.approx(_highs(p.model(), obj, "estimation_error", 6.0), rel=1e-8)
    assert r.extra["duality"]["gap"] <= 1e-8


@settings(max_examples=20, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    f1=st.sampled_from([0.3, 0.6, 0.9]),
    f2=st.sampled_from([0.05, 0.2, 0.5]),
)
def test_two_bounds_are_met_and_certified_on_random_problems(seed, f1, f2):
    """Property: with an upper bound on a free metric and a lower bound on E[tr P_e], the
    returned policy meets both and its value equals the Lagrangian dual bound (RVI) to
    1e-6, whether one bound is active (basic solution) or both (interior point)."""
    prob = random_problem(seed)
    if prob is None:
        return
    m, obj = prob
    k1 = next(
        k for k in ("estimation_error", "transmission_rate", "information") if k not in obj.weights
    )
    lo1, hi1 = metric_range(m, k1)
    lo2, hi2 = metric_range(m, "eavesdropper_error")
    cons = (
        Constraint(k1, at_most=lo1 + f1 * (hi1 - lo1)),
        Constraint("eavesdropper_error", at_least=lo2 + f2 * (hi2 - lo2)),
    )
    p = Problem(
        system=m.info["system"],
        channel=m.info["channel"],
        objective=obj,
        constraints=cons,
        truncation=m.info["N"],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        try:
            r = p.solve()
        except InfeasibleError:
            return
    assert r.status == "optimal"
    for c in cons:
        v = r.metrics[c.metric]
        tol = 1e-7 * max(1.0, abs(v))
        assert (c.at_most is None or v <= c.at_most + tol) and (
            c.at_least is None or v >= c.at_least - tol
        )
    assert r.extra["duality"]["gap"] <= 1e-6
