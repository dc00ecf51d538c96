"""Several budgets at once: basic optima, exact slack/equality/loose cases, joint infeasibility."""

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from secopt import (
    Channel,
    Constraint,
    Objective,
    System,
    TruncationWarning,
    known_model,
    load,
    solve_lp,
    solve_rvi,
)
from secopt.mdp.objective import bound_rows, lagrangian
from secopt.models.extension import estimation
from secopt.solvers.average import lp as lp_module
from secopt.solvers.average.cmdp.certify import metric_range
from tests.helpers import FORMULATIONS, highs_occupation_lp

PAPER = FORMULATIONS / "paper-infinite-information-known.toml"
EPS = float(np.finfo(float).eps)


def _design(seed: int, K: int, N: int = 8):
    """A random system (rho(A) in [0.7, 1.3], lambda != lambda_e) and K bounds built to bind:
    minimise E[tr P] s.t. E[I_e] <= half its range, then E[nu] <= 0.95 x the rate of that
    optimum, then (K = 3) E[tr P_e] >= 1.05 x its value at the two-bound optimum. Returns
    ``None`` for a draw whose bounds cannot hold together or are degenerate."""
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 3))
    A = rng.normal(size=(d, d))
    A *= rng.uniform(0.7, 1.3) / max(abs(np.linalg.eigvals(A)))
    try:
        s = System(
            A, rng.normal(size=(1, d)), np.eye(d) * rng.uniform(0.3, 2), [[rng.uniform(0.3, 2)]]
        )
    except ValueError:
        return None
    lam = rng.uniform(max(0.1, s.critical_reception() + 0.1), 0.95)
    lam_e = rng.uniform(0.1, 0.9)
    if abs(lam - lam_e) < 0.05:
        return None
    m = known_model(s, Channel(lam, lam_e), N)
    obj = Objective({"estimation_error": 1.0})
    lo, hi = metric_range(m, "information")
    if hi - lo < 1e-6:
        return None
    cons = [Constraint("information", at_most=lo + 0.5 * (hi - lo))]
    r = solve_lp(m, obj, cons)
    if r.status != "infeasible":
        cons.append(
            Constraint("transmission_rate", at_most=0.95 * r.truncated.metrics["transmission_rate"])
        )
        r = solve_lp(m, obj, cons)
    if K == 3 and r.status != "infeasible":
        cons.append(
            Constraint(
                "eavesdropper_error", at_least=1.05 * r.truncated.metrics["eavesdropper_error"]
            )
        )
        r = solve_lp(m, obj, cons)
    if r.status == "infeasible":
        # a draw whose last bound cannot hold: HiGHS (accurate at N = 8) must agree
        bounds = [(c.metric, s, b) for c in cons for s, b in c.bounds()]
        assert highs_occupation_lp(m, obj, bounds, tight=True) is None
        return None
    return m, obj, cons


def _exact_lagrangian(m, obj, cons, x0):
    """The dual max_mu D(mu), found independently: Nelder-Mead over log-multipliers with
    D(mu) from an exact RVI solve of the Lagrangian (weak duality: D <= the optimum). The
    solves run inside ``inner()``: only the truncated optimum is needed, not the domain's
    finishing (its convergence check doubles the cost of each of these thousands)."""
    from secopt.solvers.finish import inner

    rows = bound_rows(cons)

    def D(z):
        mu = np.exp(z)
        with inner():
            lag = solve_rvi(m, lagrangian(obj, rows, mu)).truncated.objective
        return -(lag - sum(r.sign * u * r.bound for r, u in zip(rows, mu, strict=True)))

    res = minimize(
        D,
        np.log(np.maximum(x0, 1e-8)),
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 4000},
    )
    return -res.fun


def _check_several_bounds(seed, K):
    """The optimum equals HiGHS on the plain occupation LP (accurate at N = 8) and the exact
    Lagrangian dual found by an independent search; it randomizes in at most as many states
    as there are tight bounds, meets them to 1e-12 and the rest at all."""
    prob = _design(seed, K)
    assume(prob is not None)
    m, obj, cons = prob
    r = solve_lp(m, obj, cons)
    ref = highs_occupation_lp(m, obj, [(c.metric, s, b) for c in cons for s, b in c.bounds()])
    assert r.truncated.objective == pytest.approx(ref, rel=1e-6)
    tight = [
        b for b in r.bounds if abs(b.truncated_value - b.bound) <= 1e-12 * max(1.0, abs(b.bound))
    ]
    assert r.randomized_states <= len(tight) and r.basis.basic
    for c in cons:
        assert c.holds(r.truncated.metrics[c.metric], rtol=1e-12)
    for b in r.bounds:
        assert b.multiplier == 0.0 or b in tight
    assert r.certificate.gap <= 1e-9
    dual = _exact_lagrangian(m, obj, cons, np.array([b.multiplier for b in r.bounds]) + 1e-6)
    assert dual <= r.truncated.objective * (1 + 1e-9) + 1e-12
    assert dual == pytest.approx(r.truncated.objective, rel=1e-6)


@settings(max_examples=2, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), K=st.sampled_from([2, 3]))
def test_several_bounds_against_highs_and_an_exact_lagrangian(seed, K):
    """Property (2 draws; 30 more in the slow suite): see _check_several_bounds."""
    _check_several_bounds(seed, K)


@pytest.mark.slow
@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(2**32, 2**33), K=st.sampled_from([2, 3]))
def test_several_bounds_against_highs_and_an_exact_lagrangian_more_draws(seed, K):
    _check_several_bounds(seed, K)


def test_two_active_bounds_randomize_in_two_states():
    """A draw of the property where both bounds bind (checked), solved at N = 8."""
    found = 0
    for seed in range(60):
        prob = _design(seed, 2)
        if prob is None:
            continue
        m, obj, cons = prob
        r = solve_lp(m, obj, cons)
        if all(b.active for b in r.bounds):
            found += 1
            assert r.randomized_states == 2 and r.basis.basic
            assert r.truncated.objective == pytest.approx(
                highs_occupation_lp(
                    m, obj, [(c.metric, s, b) for c in cons for s, b in c.bounds()]
                ),
                rel=1e-6,
            )
        if found == 3:
            break
    assert found == 3


@pytest.mark.parametrize("budget", [1000.0, 100.0])
def test_a_slack_bound_gives_exactly_the_unconstrained_optimum(budget):
    """E[tr P] <= 1000 (or 100) on the paper's information trade-off: the optimum without
    the bound (RVI, deterministic) has E[tr P] = 4.44, so the bound is slack: the same
    deterministic policy, to the last digit, multiplier 0, no LP solved. Its value is
    that policy's exact evaluation by policy iteration's own factors, so it meets RVI's
    (the same policy's law by another factorisation) to rounding: a few ulps."""
    p = load(PAPER)
    free = solve_rvi(p.model(), p.objective)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = load(
            PAPER,
            [
                'constraint.0.metric="estimation_error"',
                f"constraint.0.at_most={budget}",
                'solve.method="lp"',
            ],
        ).solve()
    assert r.truncated.objective == pytest.approx(free.truncated.objective, rel=8 * EPS, abs=0)
    np.testing.assert_array_equal(r.policy, free.policy)
    assert r.randomized_states == 0 and r.bounds[0].multiplier == 0.0 and not r.bounds[0].active
    assert r.certificate.gap == 0.0


def test_an_equality_bound_is_met_exactly_and_never_beats_the_optimum(paper_system, channel):
    """E[tr P] = 6 (at_least = at_most): met to 1e-12; its optimum equals that of
    E[tr P] <= 6 (the bound binds there), and HiGHS on the equality LP."""
    m = known_model(paper_system, channel, 10)
    obj = Objective({"information": 1.0})
    eq = solve_lp(m, obj, Constraint("estimation_error", at_most=6.0, at_least=6.0))
    le = solve_lp(m, obj, Constraint("estimation_error", at_most=6.0))
    assert eq.truncated.metrics["estimation_error"] == pytest.approx(6.0, rel=1e-12)
    assert eq.truncated.objective == pytest.approx(le.truncated.objective, rel=1e-12)
    ref = highs_occupation_lp(
        m, obj, [("estimation_error", "<=", 6.0), ("estimation_error", ">=", 6.0)]
    )
    assert eq.truncated.objective >= ref * (1 - 1e-8)
    assert eq.randomized_states == 1 and eq.certificate.gap <= 1e-9


def test_loose_budgets_never_reach_the_lp(paper_system, channel, monkeypatch):
    """A bound that no policy can violate (E[tr P] <= 1e30, beyond the largest value any
    policy achieves) is dropped; one that the unconstrained optimum meets needs no LP."""

    def no_lp(*a, **k):
        raise AssertionError("the LP was called")

    monkeypatch.setattr(lp_module, "_interior_point", no_lp)
    m = known_model(paper_system, channel, 25)
    obj = Objective({"information": 1.0, "estimation_error": 0.01})
    free = solve_rvi(m, obj)
    lo, hi = metric_range(m, "estimation_error")
    for b in (1e30, 2 * hi, 10 * free.truncated.metrics["estimation_error"]):
        r = solve_lp(m, obj, Constraint("estimation_error", at_most=b))
        assert r.truncated.objective == free.truncated.objective and r.bounds[0].multiplier == 0.0


def test_joint_infeasibility_names_the_conflict_and_its_least_value(paper_system, paper_channel):
    """E[tr P] <= 6 with E[nu] <= 0.45 cannot hold together (each alone can): the least
    E[tr P] at rate <= 0.45 is that of the one-bound design, computed here separately."""
    m = known_model(paper_system, paper_channel, 30)
    obj = Objective({"information": 1.0})
    cons = [
        Constraint("estimation_error", at_most=6.0),
        Constraint("transmission_rate", at_most=0.45),
    ]
    for c in cons:
        solve_lp(m, obj, [c])  # each is feasible alone
    least = solve_lp(m, Objective({"estimation_error": 1.0}), cons[1]).truncated.metrics[
        "estimation_error"
    ]
    assert least > 6.0
    err = solve_lp(m, obj, cons)
    assert err.status == "infeasible"
    assert err.conflict == ["estimation_error <= 6", "transmission_rate <= 0.45"]
    assert err.least == pytest.approx(least, rel=1e-10)
    assert (
        "cannot hold together: with transmission_rate <= 0.45 the least estimation_error is"
        in err.message
    )


def test_an_information_cap_that_conflicts_with_the_error_budget_is_infeasible(
    paper_system, paper_channel
):
    """Issue 25, item 6: the shipped error-budget design (N = 60) with a second budget
    information <= 0.4 exited 4 ("the master LP failed"). Each bound holds alone; the
    least E[tr P] under information <= 0.4, solved here separately, is above 6, so the
    two cannot hold together: an infeasible result naming that least value."""
    m = known_model(paper_system, paper_channel, 60)
    obj = Objective({"information": 1.0})
    cap = Constraint("information", at_most=0.4)
    least = solve_lp(m, Objective({"estimation_error": 1.0}), cap).truncated.metrics[
        "estimation_error"
    ]
    assert least > 6.0
    res = solve_lp(m, obj, [Constraint("estimation_error", at_most=6.0), cap])
    assert res.status == "infeasible" and res.least == pytest.approx(least, rel=1e-9)
    assert "cannot hold together" in res.message


@pytest.mark.parametrize(
    "N, r",
    [(12, 0.3), (12, 0.5), (12, 0.671359), (12, 0.9), (14, 0.1), (14, 0.2), (14, 0.6), (14, 0.95)],
)
def test_a_rate_floor_mixes_with_the_never_transmit_corner(paper_system, N, r):
    """Issue 25, item 1 (lambda = 0.7843, lambda_e = 0.7867, N = 12): min information s.t.
    rate >= r exited 4. "Never transmit" ends in the corner (N, N) with information and
    rate 0; "always transmit" has rate 1 and information I (its exact evaluation on the
    same truncated model). At the multiplier mu = I both are Lagrangian-optimal, so the
    optimum is the mixture r * I (0.46454969029478 at r = 0.671359, the issue's
    reference, from column generation). A stationary policy reaches it by leaving the
    corner with probability 1e-12 to 1e-8 (the optimal face has several vertices, which
    differ in the other states), which the Möbius fit of the odds keeps to the last digit
    (GTH evaluates the nearly decomposable chain). Finite-difference Newton, with its
    step of 1e-7 larger than the probability, had met the bound only to 3e-11.

    At N = 14 the corner is reached from "always transmit" with probability about
    (0.2157 x 0.2133)^14 ~ 1e-19 per step, so the mixture leaves it with probability
    ~1e-19: the return time to the corner (~1e18 steps) is past what a linear solve in
    double precision resolves (it came out negative), and the mixture is fitted to exact
    (GTH) evaluations instead. Before, r = 0.2 returned 2.2e-9 above r * I as optimal, and
    r = 0.1, 0.6 and 0.95 failed: a restricted-LP vertex short of the dual value, a
    bisection order that mixed at a state where the hybrids are not Lagrangian-optimal."""
    from secopt import Channel, evaluate_policy

    ch = Channel(0.7843, 0.7867)
    m = known_model(paper_system, ch, N)
    always = evaluate_policy(m, m.deterministic(estimation(m).reset_action)).metrics["information"]
    res = solve_lp(m, Objective({"information": 1.0}), Constraint("transmission_rate", at_least=r))
    assert res.status == "optimal"
    assert res.truncated.objective == pytest.approx(r * always, rel=1e-13)
    assert res.truncated.metrics["transmission_rate"] == pytest.approx(r, rel=1e-14)
    assert res.bounds[0].multiplier == pytest.approx(always, rel=1e-6)
    (mixing,) = np.flatnonzero((res.policy > 0).sum(axis=1) > 1)  # one state mixes:
    assert m.layout.coordinates(int(mixing)) == {"n": N, "n_e": N}  # it leaves the corner


def _check_a_floor(metric, lam, lam_e, N, share):
    """min (a metric other than ``metric``) s.t. ``metric`` at_least lo + share (hi - lo),
    its achievable range [lo, hi] on the model: the optimum equals HiGHS on the plain
    occupation LP (accurate for N <= 8), meets the floor on its exact evaluation, and is
    basic with a certified duality gap."""
    from secopt.base.tolerances import ACTIVE_RTOL
    from secopt.plant.metrics import PAPER_METRICS

    system = System([[1.2, 0.2], [0.3, 0.8]], [[1.0, 1.0]], np.eye(2), [[1.0]])
    assume(lam >= system.critical_reception() + 0.05)
    m = known_model(system, Channel(lam, lam_e), N)
    lo, hi = metric_range(m, metric)
    assume(hi - lo > 1e-6 * max(1.0, abs(hi)))
    floor = Constraint(metric, at_least=lo + share * (hi - lo))
    goal = "information" if metric != "information" else "estimation_error"
    obj = Objective({goal: 1.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = solve_lp(m, obj, floor)
    ref = highs_occupation_lp(m, obj, [(metric, ">=", floor.at_least)], tight=True)
    assert metric in PAPER_METRICS and r.status == "optimal"
    assert r.truncated.objective == pytest.approx(ref, rel=1e-6, abs=1e-9)
    # met within the project's ACTIVE_RTOL (typically to 1e-13; one of the 120 slow draws,
    # a rate floor mixing with the never-transmit corner, misses it by 4.2e-12 relative)
    assert floor.holds(r.truncated.metrics[metric], rtol=ACTIVE_RTOL)
    assert r.randomized_states <= 1 and r.basis.basic
    assert r.certificate.gap <= 1e-9


FLOORS = dict(
    metric=st.sampled_from(
        ["estimation_error", "eavesdropper_error", "information", "transmission_rate"]
    ),
    lam=st.floats(0.35, 0.95),
    lam_e=st.floats(0.1, 0.95),
    N=st.integers(3, 8),
    share=st.floats(0.02, 0.98),
)


@settings(max_examples=12, deadline=None, derandomize=True, database=None)
@given(**FLOORS)
def test_an_at_least_budget_on_any_metric(metric, lam, lam_e, N, share):
    """Issue 25: property draws over (lambda, lambda_e, N, r) for at_least budgets on every
    paper metric (the corner-mixing failures of item 1 were all at_least floors)."""
    _check_a_floor(metric, lam, lam_e, N, share)


@pytest.mark.slow
@settings(max_examples=120, deadline=None, derandomize=True, database=None)
@given(**FLOORS)
def test_an_at_least_budget_on_any_metric_more_draws(metric, lam, lam_e, N, share):
    _check_a_floor(metric, lam, lam_e, N, share)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")
@pytest.mark.parametrize("lam, lam_e", [(0.7843, 0.7867), (0.7843, 0.9), (0.9, 0.7867), (0.9, 0.9)])
@pytest.mark.parametrize("r", [0.1, 0.5, 0.9])
def test_rate_floors_next_to_a_corner_left_with_probability_1e_19_are_certified(
    paper_system, lam, lam_e, r
):
    """N = 14 on reliable links: the optimum mixes with the never-transmit corner, which
    "always transmit" reaches with probability ((1 - lam)(1 - lam_e))^14 <= 1e-18 per step.
    Before, 11 of these 12 designs failed (a bound "violated" at rate 0, or a duality
    certificate 0.62 off) or came back up to 8.7e-10 from the dual. Each answer must meet
    its bound to ACTIVE_RTOL and close the duality gap, D(mu) from multichain policy
    iteration on the Lagrangian (independent of the design's construction), to 1e-10."""
    from secopt import Channel
    from secopt.base.tolerances import ACTIVE_RTOL

    m = known_model(paper_system, Channel(lam, lam_e), 14)
    res = solve_lp(m, Objective({"information": 1.0}), Constraint("transmission_rate", at_least=r))
    assert res.status == "optimal"
    assert res.truncated.metrics["transmission_rate"] >= r * (1 - ACTIVE_RTOL)
    assert res.certificate.gap <= 1e-10
