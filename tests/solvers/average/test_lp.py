"""The LP (scaled dual, fast path, fallbacks, crossover) against brute force and RVI."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from secopt import (
    Channel,
    InputError,
    Objective,
    System,
    known_model,
    solve_lp,
    solve_rvi,
    unknown_model,
)
from secopt.models.extension import estimation
from secopt.solvers.average.lp import CLARABEL_FAST_SETTINGS, CLARABEL_SETTINGS
from secopt.solvers.crosscheck import crosscheck
from secopt.solvers.solve import solve_pi
from tests.helpers import brute_force_known, random_problem

OBJECTIVES = (
    [Objective.information_tradeoff(b) for b in (0.01, 0.05, 0.3, 0.7)]
    + [Objective.trace_tradeoff(b) for b in (0.5, 0.9)]
    + [Objective({"estimation_error": 1.0, "transmission_rate": 3.0})]
)


@pytest.mark.parametrize("obj", OBJECTIVES[:4] + OBJECTIVES[5:])
def test_lp_rvi_pi_equal_brute_force_tiny(paper_system, obj):
    lam, lam_e, N = 0.6, 0.4, 2
    m = known_model(paper_system, Channel(lam, lam_e), N)
    bf = brute_force_known(paper_system, lam, lam_e, N, obj.weights)
    for solver in (solve_lp, solve_rvi, solve_pi):
        r = solver(m, obj)
        assert r.truncated.objective == pytest.approx(bf, rel=1e-11, abs=1e-12), solver.__name__


@pytest.mark.parametrize("N", [10, 30, 60, 100])
@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3, 0.7])
def test_lp_matches_rvi_on_paper_information_objective(paper_system, paper_channel, N, beta):
    m = known_model(paper_system, paper_channel, N)
    obj = Objective.information_tradeoff(beta)
    lp, rvi = solve_lp(m, obj), solve_rvi(m, obj)
    assert lp.solver.status == "optimal" and lp.status == "optimal" and lp.success
    crosscheck(lp, rvi)  # raises on disagreement
    # the solver's own value is within its gap tolerance of the exact value of its policy
    v = rvi.truncated.objective
    tol = CLARABEL_FAST_SETTINGS["tol_gap_rel"]
    assert abs(lp.solver.stats["lp_objective"] - v) <= tol * abs(v)


@pytest.mark.slow
@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3, 0.7])
def test_lp_matches_rvi_n200(paper_system, paper_channel, beta):
    m = known_model(paper_system, paper_channel, 200)
    obj = Objective.information_tradeoff(beta)
    assert crosscheck(solve_lp(m, obj), solve_rvi(m, obj)).relative_difference <= 1e-8


def test_unconstrained_lp_policy_is_deterministic():
    """Scalar system found by a random sweep: at the fast tolerance the interior point
    left 2.3e-7 of transmit probability at a state with mass 0.04, which the cross-check
    flagged as a mismatch. Some deterministic policy is optimal (no constraints), so the
    LP's policy must be deterministic and equal RVI's on visited states."""
    s = System(
        A=[[0.8446186272088745]],
        C=[[0.34703010205437973]],
        Q=[[0.24425499343733537]],
        R=[[1.710424727071007]],
    )
    m = known_model(s, Channel(0.4696728774828486, 0.16448262445267736), 20)
    obj = Objective({"estimation_error": 0.18413101865133566, "information": 0.8158689813486644})
    lp = solve_lp(m, obj)
    assert set(np.unique(lp.policy)) <= {0.0, 1.0} and lp.randomized_states == 0
    crosscheck(lp, solve_rvi(m, obj))


def test_occupation_is_a_distribution(paper_system, channel):
    """The LP's occupation measure is a distribution to the solver's feasibility tolerance;
    the returned policy's exact stationary distribution to rounding, and its state sums
    agree with the occupation's to that tolerance."""
    m = known_model(paper_system, channel, 20)
    r = solve_lp(m, Objective.information_tradeoff(0.05))
    tol = CLARABEL_FAST_SETTINGS["tol_feas"]
    assert abs(r.occupation.sum() - 1.0) <= tol and r.occupation.min() >= 0.0
    assert abs(r.distribution.sum() - 1.0) <= 1e-12 and r.distribution.min() >= 0.0
    per_state = np.bincount(m.state_of, weights=r.occupation, minlength=m.n_states)
    assert np.max(np.abs(per_state - r.distribution)) <= 10 * tol


@pytest.mark.parametrize("beta", [0.01, 0.7])
def test_fast_lp_path_equals_plain_lp_and_rvi(paper_system, paper_channel, beta):
    """The default unconstrained path (tolerance 1e-4, negligible coefficients dropped)
    and the plain one (Clarabel's defaults, every coefficient) both reproduce RVI, an
    independent algorithm. At N = 100 the reset coefficients w(0, n_e)/w(n, n_e) ~
    rho(A)^(-2n) fall below machine epsilon for n >~ 65, so some are dropped (the full LP:
    by successive truncations the LP is solved at N = 40)."""
    m = known_model(paper_system, paper_channel, 100)
    obj = Objective.information_tradeoff(beta)
    rvi = solve_rvi(m, obj)
    fast = solve_lp(m, obj, successive=False)
    plain = solve_lp(m, obj, settings=CLARABEL_SETTINGS, drop_tol=0.0)
    assert fast.solver.stats["settings"] == CLARABEL_FAST_SETTINGS
    assert fast.solver.stats["dropped_coefficients"] > 0
    assert plain.solver.stats["dropped_coefficients"] == 0
    for r in (fast, plain):
        assert crosscheck(r, rvi).relative_difference <= 1e-8


def test_fast_lp_failure_falls_back_to_plain(paper_system, paper_channel, monkeypatch):
    """A fast attempt stopped after 3 iterations cannot be 'optimal'; solve_lp repeats it
    with Clarabel's defaults and every coefficient, and the answer still equals RVI's."""
    import secopt.solvers.average.lp as lp

    monkeypatch.setattr(lp, "CLARABEL_FAST_SETTINGS", {**lp.CLARABEL_FAST_SETTINGS, "max_iter": 3})
    m = known_model(paper_system, paper_channel, 30)
    obj = Objective.information_tradeoff(0.05)
    r = solve_lp(m, obj)
    assert "first_attempt_error" in r.solver.stats
    assert r.solver.stats["settings"] == lp.CLARABEL_SETTINGS and r.solver.stats["drop_tol"] == 0
    crosscheck(r, solve_rvi(m, obj))


def test_magnitudes_that_span_1e45_fall_back_to_the_unscaled_lp():
    """Hypothesis found it: states 0 -> 1 -> 2 (each left with probability 1/4), 2 absorbing,
    costs 4e-154, 1 and 1.4e-45. The magnitudes are normalised by the typical positive
    cost (1.4e-45), so state 1's is 7e44 and Clarabel fails twice; the last attempt,
    unscaled, answers. By hand: the chain is absorbed in state 2 with probability one, so
    the Cesàro average is its cost, 1.4e-45; the one policy's exact value."""
    from secopt import MDP

    S = 27  # as found; states 3..26 are absorbing with cost 0 and never reached
    P = np.eye(S)
    P[0, :2] = P[1, 1:3] = [0.75, 0.25]
    C = np.zeros((S, 1))
    C[:3, 0] = [4.08686335984275e-154, 1.0, 1.401298464324817e-45]
    r = solve_lp(MDP.from_arrays([P], {"cost": C}), Objective({"cost": 1.0}))
    assert r.objective == pytest.approx(1.401298464324817e-45, rel=1e-12)
    assert "first_attempt_error" in r.solver.stats


def test_an_unconstrained_lp_called_infeasible_is_tried_again():
    """Hypothesis found it: state 0 (cost 2.2e-122) leaves for the absorbing state 1 (cost
    1) w.p. 1/4; state 2 (cost 1.2e-45) leaves for 1 w.p. 1/4. Clarabel called the
    unconstrained LP infeasible, which an occupation-measure LP without bounds never is,
    and the answer was an InfeasibleResult. By hand: state 1 absorbs from the start with
    probability one, so the gain is its cost, 1."""
    from secopt import MDP

    P = [[[0.75, 0.25, 0.0], [0.0, 1.0, 0.0], [0.0, 0.25, 0.75]]]
    C = [[2.2166502952587312e-122], [1.0], [1.2428047403665105e-45]]
    r = solve_lp(MDP.from_arrays(P, {"cost": C}), Objective({"cost": 1.0}))
    assert r.status == "optimal" and r.objective == pytest.approx(1.0, rel=1e-12)
    assert "infeasible" in r.solver.stats["first_attempt_error"]


def test_lp_crossover_start_is_unichain():
    """Random problem from a sweep (rho(A) = 0.99, lambda = 0.3, N = 8): the LP's greedy
    completion of massless states waited into a closed set of its own, and the crossover
    refused the multichain start. Completing them by transmitting instead, the LP and RVI
    (independent) agree."""
    m, obj = random_problem(2045921456)
    um = unknown_model(estimation(m).params.system, estimation(m).params.channel, 8)
    crosscheck(solve_lp(um, obj), solve_rvi(um, obj))


@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3])
def test_lp_matches_rvi_on_the_unknown_model(paper_system, paper_channel, beta):
    m = unknown_model(paper_system, paper_channel, 10)
    obj = Objective.information_tradeoff(beta)
    lp = solve_lp(m, obj)
    assert crosscheck(lp, solve_rvi(m, obj)).relative_difference <= 1e-8
    assert lp.solver.status == "optimal" and lp.recurrent_classes == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mass_tol": -1.0}, "mass_tol"),
        ({"solver": 3}, "solver must be a str"),
        ({"settings": [1, 2]}, "settings must be a table"),
        ({"drop_tol": 0.5}, "drop_tol"),
        ({"value_rtol": 0.0}, "value_rtol"),
    ],
)
def test_bad_options_are_input_errors(paper_system, channel, kwargs, message):
    m = known_model(paper_system, channel, 4)
    with pytest.raises(InputError, match=message):
        solve_lp(m, Objective.information_tradeoff(0.5), **kwargs)


def test_bad_arguments(paper_system, channel):
    m = known_model(paper_system, channel, 4)
    with pytest.raises(InputError, match="objective must be a Objective"):
        solve_lp(m, {"information": 1.0})
    with pytest.raises(InputError, match="model must be a secopt.MDP"):
        solve_lp("model", Objective({"information": 1.0}))


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_lp_equals_rvi_on_random_problems(seed):
    """Property (15 draws; 60 in the slow suite): on random bounded problems the LP (fast path) and RVI, two independent
    algorithms, agree to 1e-8 with the same actions on visited states (cross-check)."""
    prob = random_problem(seed)
    assume(prob is not None)
    m, obj = prob
    lp = solve_lp(m, obj)
    crosscheck(lp, solve_rvi(m, obj))
    assert lp.randomized_states == 0


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), N=st.sampled_from([4, 6, 8]))
def test_unknown_lp_equals_rvi_on_random_problems(seed, N):
    """Property (8 draws; 25 in the slow suite): on the belief MDP of random bounded problems the LP and RVI agree."""
    prob = random_problem(seed)
    assume(prob is not None)
    m, obj = prob
    um = unknown_model(estimation(m).params.system, estimation(m).params.channel, N)
    crosscheck(solve_lp(um, obj), solve_rvi(um, obj))


def test_the_unknown_family_factorises_with_faer_and_agrees_with_rvi(paper_system, paper_channel):
    """The KKT factorisation follows the model family (secopt.solvers.average.lp, "Factorisation"):
    faer for the unknown eavesdropper, QDLDL for the known one; explicit settings are
    used as given. Each answer equals RVI's (an independent algorithm)."""
    obj = Objective.information_tradeoff(0.3)
    for model, kkt in (
        (unknown_model(paper_system, paper_channel, 6), "faer"),
        (known_model(paper_system, paper_channel, 20), "qdldl"),
    ):
        r = solve_lp(model, obj)
        assert r.solver.stats["settings"]["direct_solve_method"] == kkt
        assert crosscheck(r, solve_rvi(model, obj)).relative_difference <= 1e-10
    given_settings = {**CLARABEL_SETTINGS, "direct_solve_method": "qdldl"}
    r = solve_lp(unknown_model(paper_system, paper_channel, 6), obj, settings=given_settings)
    assert r.solver.stats["settings"]["direct_solve_method"] == "qdldl"


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_lp_equals_rvi_on_random_problems_more_draws(seed):
    test_lp_equals_rvi_on_random_problems.hypothesis.inner_test(seed)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), N=st.sampled_from([4, 6, 8]))
def test_unknown_lp_equals_rvi_on_random_problems_more_draws(seed, N):
    test_unknown_lp_equals_rvi_on_random_problems.hypothesis.inner_test(seed, N)
