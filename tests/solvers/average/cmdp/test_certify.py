"""Constrained designs: basic optima, multipliers, the duality certificate, infeasibility."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from secopt import (
    MDP,
    Constraint,
    Objective,
    Problem,
    StateLayout,
    TruncationWarning,
    known_model,
    load,
    solve_lp,
    solve_rvi,
)
from secopt.models.extension import estimation
from secopt.solvers.average.cmdp.certify import duality_check, metric_range
from tests.helpers import FORMULATIONS, dense_metrics, highs_occupation_lp, random_problem


def _one_state_cmdp():
    """One state, two actions. Action 1 costs 1 and has metric 0; action 0 costs 0 and has
    metric 1. Transmit probability p gives cost p and metric 1 - p, so minimising the
    cost s.t. metric <= 0.3 gives p = 0.7 (randomized), value 0.7, and multiplier 1:
    relaxing the bound by d lowers p, and the value, by d."""
    metrics = {
        "estimation_error": np.array([0.0, 1.0]),
        "eavesdropper_error": np.zeros(2),
        "information": np.zeros(2),
        "transmission_rate": np.array([1.0, 0.0]),
    }
    return MDP(
        n_states=1,
        state_of=np.array([0, 0]),
        action_of=np.array([0, 1]),
        P=sp.csr_array(np.ones((2, 1))),
        metrics=metrics,
        start=0,
        layout=StateLayout(("s",), (1,)),
        actions=("wait", "transmit"),
    )


def test_hand_solved_cmdp():
    m = _one_state_cmdp()
    r = solve_lp(
        m, Objective({"estimation_error": 1.0}), Constraint("transmission_rate", at_most=0.3)
    )
    assert r.basis.basic and r.basis.randomized == (0,)
    assert r.policy[0, 1] == pytest.approx(0.7, abs=1e-12)
    assert r.objective == pytest.approx(0.7, abs=1e-12)
    (b,) = r.bounds
    assert b.active and b.multiplier == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("bound", [5.0, 6.0, 8.0])
def test_information_under_error_budget(paper_system, channel, bound):
    """Against HiGHS on the plain occupation LP (accurate at N = 10) and strong duality by
    an unconstrained RVI solve of the Lagrangian."""
    m = known_model(paper_system, channel, 10)
    obj = Objective({"information": 1.0})
    r = solve_lp(m, obj, [Constraint("estimation_error", at_most=bound)])
    assert r.truncated.objective == pytest.approx(
        highs_occupation_lp(m, obj, [("estimation_error", "<=", bound)]), rel=1e-8
    )
    (b,) = r.bounds
    assert b.active and b.multiplier > 0 and r.randomized_states <= 1
    assert r.truncated.metrics["estimation_error"] == pytest.approx(bound, rel=1e-12)
    lag = Objective({"information": 1.0, "estimation_error": b.multiplier})
    assert solve_rvi(m, lag).truncated.objective - b.multiplier * bound == pytest.approx(
        r.truncated.objective, rel=1e-8
    )


def test_solve_lp_and_problem_return_the_same_certified_answer(paper_system, channel):
    """One call certifies: the LP alone (public API) and Problem.solve give the same basic
    policy, multipliers and certificate."""
    obj = Objective({"information": 1.0})
    cons = (Constraint("estimation_error", at_most=6.0),)
    direct = solve_lp(known_model(paper_system, channel, 40), obj, cons)
    with pytest.warns(TruncationWarning):  # boundary mass 7e-5: the bound makes the chain wait
        via = Problem(paper_system, channel, obj, cons, truncation=40).solve()
    assert direct.basis.basic and direct.randomized_states == via.randomized_states == 1
    np.testing.assert_array_equal(direct.policy, via.policy)
    assert direct.objective == via.objective
    assert direct.bounds == via.bounds and direct.certificate.gap <= 1e-8


@pytest.mark.parametrize(
    "objective, metric, bound",
    [
        ({"information": 1.0}, "estimation_error", 5.0),
        ({"estimation_error": 1.0}, "transmission_rate", 0.5),
        ({"estimation_error": 1.0}, "information", 0.5),
    ],
)
def test_constrained_designs_against_highs_and_dense_evaluation(
    paper_system, channel, objective, metric, bound
):
    """HiGHS on the plain (unscaled) LP is accurate at N = 10; at N = 12 it is already
    1.2e-7 below the certified optimum (duality gap 1.3e-12) on the first case."""
    m = known_model(paper_system, channel, 10)
    obj = Objective(objective)
    r = solve_lp(m, obj, Constraint(metric, at_most=bound))
    assert r.truncated.objective == pytest.approx(
        highs_occupation_lp(m, obj, [(metric, "<=", bound)]), rel=1e-7
    )
    assert r.randomized_states <= 1 and r.basis.basic
    dense = dense_metrics(m, r.transmit_probability)
    assert dense[metric] == pytest.approx(bound, abs=1e-8 * max(1.0, bound))
    assert r.certificate.gap < 1e-7


def test_infeasible_budget_reports_range(paper_system, channel):
    m = known_model(paper_system, channel, 10)
    lo, hi = metric_range(m, "transmission_rate")
    assert lo == pytest.approx(0.0, abs=1e-7) and hi == pytest.approx(1.0, abs=1e-7)
    res = solve_lp(
        m, Objective({"information": 1.0}), [Constraint("transmission_rate", at_least=1.5)]
    )
    assert res.status == "infeasible"
    assert res.ranges["transmission_rate"][1] == pytest.approx(1.0, abs=1e-7)


def test_slack_constraint_has_zero_multiplier(paper_system, channel):
    """At beta = 0.05 the unconstrained optimum waits sometimes (rate < 1, checked), so
    rate <= 1 is slack: same optimum, zero multiplier (complementary slackness)."""
    m = known_model(paper_system, channel, 10)
    obj = Objective.information_tradeoff(0.05)
    free = solve_lp(m, obj)
    assert free.truncated.metrics["transmission_rate"] < 0.99
    r = solve_lp(m, obj, [Constraint("transmission_rate", at_most=1.0)])
    assert r.truncated.objective == pytest.approx(free.truncated.objective, rel=1e-7)
    assert r.bounds[0].multiplier == pytest.approx(0.0, abs=1e-6) and not r.bounds[0].active


def test_duality_check_detects_wrong_multiplier(paper_system, channel):
    m = known_model(paper_system, channel, 12)
    obj = Objective({"information": 1.0})
    cons = [Constraint("estimation_error", at_most=6.0)]
    r = solve_lp(m, obj, cons)
    mu = r.bounds[0].multiplier
    assert duality_check(m, obj, cons, r.truncated.objective, [mu]).gap < 1e-7
    assert duality_check(m, obj, cons, r.truncated.objective, [0.5 * mu]).gap > 1e-4


def test_design_formulation_multiplier_is_the_shadow_price():
    """The multiplier is the slope of the optimum in the bound (central difference)."""
    path = FORMULATIONS / "design-min-information-error-budget.toml"
    r = load(path).solve()
    assert r.status == "optimal" and r.randomized_states == 1
    assert r.truncated.metrics["estimation_error"] == pytest.approx(6.0, abs=1e-10)
    vals = [
        load(path, [f"constraint.0.at_most={b}"]).solve().truncated.objective for b in (5.99, 6.01)
    ]
    assert -(vals[1] - vals[0]) / 0.02 == pytest.approx(r.bounds[0].multiplier, rel=1e-3)


def test_inactive_bound_with_noise_multiplier_does_not_block_purification(
    paper_system, paper_channel
):
    """E[I_e] <= 0.6 is slack (0.535 at the optimum) but the interior point returns its
    multiplier as 1.9e-8; counting it as active made the design look like a two-constraint
    one and left a policy randomized in 22 states. One active bound: one randomized state,
    the value of HiGHS on the plain LP (accurate at N = 10), and a zero duality gap."""
    obj = Objective({"eavesdropper_error": -1.0, "transmission_rate": 1e-4})
    cons = (Constraint("estimation_error", at_most=6.0), Constraint("information", at_most=0.6))
    m = known_model(paper_system, paper_channel, 10)
    r = solve_lp(m, obj, cons)
    assert r.randomized_states == 1
    assert r.truncated.metrics["estimation_error"] == pytest.approx(6.0, rel=1e-12)
    assert r.truncated.metrics["information"] < 0.6 and r.bounds[1].multiplier == 0.0
    ref = highs_occupation_lp(m, obj, [("estimation_error", "<=", 6.0), ("information", "<=", 0.6)])
    assert r.truncated.objective == pytest.approx(ref, rel=1e-8)
    assert r.certificate.gap <= 1e-8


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
        estimation(m).params.system,
        estimation(m).params.channel,
        obj,
        (Constraint(metric, at_most=b),),
        truncation=estimation(m).truncation,
    )
    return p, metric, b


@pytest.mark.parametrize(
    "seed, frac", [(879521323, 0.3), (1460115056, 0.3), (4161997890, 0.02), (100000, 0.1)]
)
def test_basic_optimum_where_the_lp_multiplier_is_coarse(seed, frac):
    """Random problems (from sweeps) whose bound pushes the chain onto the truncation
    boundary (boundary mass 0.44-0.68) with multipliers up to 2.7e7. There the interior
    point's policy misses the bound by up to 5e-4 and Clarabel's own value is off by up to
    1e-3 (seed 4161997890); the dual ascent relies on neither. Checked by the bound held
    exactly and the RVI duality gap (weak duality makes it a certificate), and against
    HiGHS on the plain occupation LP where HiGHS is accurate."""
    m, obj = random_problem(seed)
    p, metric, b = _budget_problem(m, obj, frac)
    with pytest.warns(TruncationWarning):
        r = p.solve()
    assert r.status == "optimal" and r.basis.basic and r.randomized_states <= 1
    if seed != 100000:  # there HiGHS itself is 3.4e-6 below the certified optimum
        ref = highs_occupation_lp(m, obj, [(metric, "<=", b)])
        assert r.truncated.objective == pytest.approx(ref, rel=1e-7)
    assert r.truncated.metrics[metric] == pytest.approx(b, rel=1e-12)
    assert r.certificate.gap <= 1e-9


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), frac=st.sampled_from([0.1, 0.3, 0.7]))
def test_constrained_optimum_is_certified_on_random_problems(seed, frac):
    """Property (10 draws; 40 in the slow suite): for a bound at a fraction of a metric's achievable range, the returned
    policy meets it and its value equals the Lagrangian dual bound D(mu) computed by RVI
    (weak duality makes that an optimality certificate), to 1e-6."""
    prob = random_problem(seed)
    assume(prob is not None)
    p, metric, b = _budget_problem(*prob, frac)
    assume(p is not None)  # the metric's achievable range is empty
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    assert r.status == "optimal"
    assert r.truncated.metrics[metric] <= b + 1e-9 * max(1.0, abs(b))
    assert r.certificate.gap <= 1e-6


@settings(max_examples=5, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    f1=st.sampled_from([0.3, 0.6, 0.9]),
    f2=st.sampled_from([0.05, 0.2, 0.5]),
)
def test_two_bounds_are_met_and_certified_on_random_problems(seed, f1, f2):
    """Property (5 draws; 20 in the slow suite): with an upper bound on a free metric and a lower bound on E[tr P_e], the
    returned policy meets both and its value equals the Lagrangian dual bound (RVI) to
    1e-6, whether one bound is active (basic solution) or both (interior point)."""
    prob = random_problem(seed)
    assume(prob is not None)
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
        estimation(m).params.system,
        estimation(m).params.channel,
        obj,
        cons,
        truncation=estimation(m).truncation,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
        if r.status == "infeasible":
            # independently: HiGHS's least k1 under the eavesdropper bound alone exceeds
            # the k1 bound (a one-bound LP, which plain HiGHS solves on these models)
            least = highs_occupation_lp(
                m, Objective({k1: 1.0}), [("eavesdropper_error", ">=", cons[1].at_least)], True
            )
            assert least is None or least > cons[0].at_most * (1 + 1e-9)
            return
    assert r.status == "optimal"
    for c in cons:
        assert c.holds(r.truncated.metrics[c.metric], rtol=1e-7)
    assert r.certificate.gap <= 1e-6


def test_constraints_on_unknown_model(paper_system, channel):
    p = Problem(
        paper_system,
        channel,
        Objective({"information": 1.0}),
        constraints=Constraint("estimation_error", at_most=6.0),
        eavesdropper="unknown",
        truncation=8,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
        known = p.replace(eavesdropper="known").solve()
    assert r.status == "optimal" and r.randomized_states <= 1
    assert r.truncated.metrics["estimation_error"] == pytest.approx(6.0, abs=1e-9)
    assert r.certificate.gap < 1e-7
    assert r.truncated.objective >= known.truncated.objective - 1e-9


@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), frac=st.sampled_from([0.1, 0.3, 0.7]))
def test_constrained_optimum_is_certified_on_random_problems_more_draws(seed, frac):
    test_constrained_optimum_is_certified_on_random_problems.hypothesis.inner_test(seed, frac)


@pytest.mark.slow
@settings(max_examples=20, deadline=None, derandomize=True, database=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    f1=st.sampled_from([0.3, 0.6, 0.9]),
    f2=st.sampled_from([0.05, 0.2, 0.5]),
)
def test_two_bounds_are_met_and_certified_on_random_problems_more_draws(seed, f1, f2):
    test_two_bounds_are_met_and_certified_on_random_problems.hypothesis.inner_test(seed, f1, f2)


def test_a_failed_duality_certificate_is_an_error_not_optimal(paper_system, monkeypatch):
    """Issue 25: a design whose certificate does not close was returned as `optimal` with
    a note. With the Lagrangian dual forced 1e-3 below the primal value the solve raises
    a SolverError that gives what is known: the design's value and the dual bound."""
    import secopt.solvers.average.cmdp.certify as cmdp
    from secopt import Channel, Constraint, Objective, SolverError, known_model, solve_lp
    from secopt.solvers.parts import DualityCertificate

    def loose(model, objective, rows, primal, mu):
        return DualityCertificate(primal - 1e-3, primal - 1e-3, primal, 1e-3 / abs(primal))

    monkeypatch.setattr(cmdp, "duality_check", loose)
    m = known_model(paper_system, Channel(0.6, 0.6), 8)
    with pytest.raises(SolverError, match="duality certificate failed: gap .* dual bound"):
        solve_lp(m, Objective({"information": 1.0}), Constraint("estimation_error", at_most=6.0))
