"""LP, RVI and policy iteration against each other and against brute force."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt import Channel, Objective, SolverError, known_model, solve_rvi
from secopt.solvers.lp import solve_lp
from secopt.solvers.pi import solve_pi
from secopt.problem import crosscheck
from secopt.analysis.structure import check_thresholds
from tests.helpers import random_problem

OBJECTIVES = (
    [Objective.information_tradeoff(b) for b in (0.01, 0.05, 0.3, 0.7)]
    + [Objective.trace_tradeoff(b) for b in (0.5, 0.9)]
    + [Objective({"estimation_error": 1.0, "transmission_rate": 3.0})]
)


def _brute_force(system, lam, lam_e, N, weights):
    """Best deterministic stationary policy on {0..N}^2, built independently of secopt:
    transitions from eq. Bellman_eqn with clipped counters, costs from SPEC.md §3 with
    f^n(P_bar) by direct recursion and numpy slogdet (exact enough for n <= 3), and the
    long-run distribution from the start as a row of ((I + P)/2)^(2^30), renormalised after
    each squaring (the lazy chain has no periodicity; 2^30 steps is far past mixing)."""
    X = [system.P_bar]
    for _ in range(N):
        X.append(system.A @ X[-1] @ system.A.T + system.Q)
    tr = [np.trace(x) for x in X]
    ld = [np.linalg.slogdet(x)[1] for x in X]
    S = (N + 1) ** 2
    c = lambda k: min(k + 1, N)  # noqa: E731
    idx = lambda n, e: n * (N + 1) + e  # noqa: E731
    P = np.zeros((2, S, S))
    cost = np.zeros((2, S))
    for n in range(N + 1):
        for e in range(N + 1):
            s = idx(n, e)
            P[0, s, idx(c(n), c(e))] = 1
            for (rn, re), p in (
                ((0, 0), lam * lam_e),
                ((0, c(e)), lam * (1 - lam_e)),
                ((c(n), 0), (1 - lam) * lam_e),
                ((c(n), c(e)), (1 - lam) * (1 - lam_e)),
            ):
                P[1, s, idx(rn, re)] += p
            for nu in (0, 1):
                m = {
                    "estimation_error": nu * lam * tr[0] + (1 - nu * lam) * tr[c(n)],
                    "eavesdropper_error": nu * lam_e * tr[0] + (1 - nu * lam_e) * tr[c(e)],
                    "information": nu * lam_e * 0.5 * (ld[c(e)] - ld[0]),
                    "transmission_rate": nu,
                }
                cost[nu, s] = sum(w * m[k] for k, w in weights.items())
    best = np.inf
    for acts in itertools.product((0, 1), repeat=S):
        a = np.array(acts)
        Pp = P[a, np.arange(S)]
        M = (np.eye(S) + Pp) / 2
        for _ in range(30):
            M = M @ M
            M /= M.sum(axis=1, keepdims=True)
        best = min(best, float(M[0] @ cost[a, np.arange(S)]))
    return best


@pytest.mark.parametrize("obj", OBJECTIVES[:4] + OBJECTIVES[5:])
def test_lp_rvi_pi_equal_brute_force_tiny(paper_system, obj):
    lam, lam_e, N = 0.6, 0.6, 2
    m = known_model(paper_system, Channel(lam, lam_e), N)
    bf = _brute_force(paper_system, lam, lam_e, N, obj.weights)
    for solver in (solve_lp, solve_rvi, solve_pi):
        r = solver(m, obj)
        assert r.objective == pytest.approx(bf, rel=1e-11, abs=1e-12), solver.__name__


@pytest.mark.parametrize("N", [10, 30, 60, 100])
@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3, 0.7])
def test_lp_matches_rvi_on_paper_information_objective(paper_system, paper_channel, N, beta):
    m = known_model(paper_system, paper_channel, N)
    obj = Objective.information_tradeoff(beta)
    lp, rvi = solve_lp(m, obj), solve_rvi(m, obj)
    assert lp.solver_stats["status"] == "optimal" and lp.status == "optimal"
    cc = crosscheck(lp, rvi)  # raises on disagreement
    assert cc["policy_mismatches"] == 0
    assert abs(lp.objective - rvi.objective) <= 1e-8 * abs(rvi.objective)
    # the solver's own value is close to the exact value of its policy
    assert abs(lp.solver_stats["lp_objective"] - rvi.objective) <= 1e-6 * abs(rvi.objective)
    # RVI's exact value lies in its own Odoni bracket
    lo, hi = rvi.solver_stats["gain_bracket"]
    assert lo - 1e-9 <= rvi.objective <= hi + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3, 0.7])
def test_lp_matches_rvi_n200(paper_system, paper_channel, beta):
    m = known_model(paper_system, paper_channel, 200)
    obj = Objective.information_tradeoff(beta)
    cc = crosscheck(solve_lp(m, obj), solve_rvi(m, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8


def test_pi_matches_rvi_everywhere(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 40)
    for obj in OBJECTIVES:
        pi, rvi = solve_pi(m, obj), solve_rvi(m, obj)
        assert pi.objective == pytest.approx(rvi.objective, rel=1e-12)


@pytest.mark.parametrize("beta", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("lams", [(0.6, 0.6), (0.7, 0.4), (0.5, 0.8)])
def test_optimal_policy_has_threshold_structure(paper_system, beta, lams):
    """Theorem infinite_horizon_thm: transmit iff n above T(n_e); iff n_e below T_e(n)."""
    m = known_model(paper_system, Channel(*lams), 40)
    r = solve_rvi(m, Objective.information_tradeoff(beta))
    rep = check_thresholds(r.grid())
    assert rep.ok, (rep.violations_n[:5], rep.violations_ne[:5])


def test_threshold_checker_finds_violations():
    grid = np.array([[0, 0, 0], [1, 0, 1], [0, 1, 1]])
    rep = check_thresholds(grid)
    assert (1, 0) in rep.violations_n  # transmits at n = 1 but not at n = 2 (n_e = 0)
    assert (1, 1) in rep.violations_ne  # waits at n_e = 1 but transmits at n_e = 2 (n = 1)


def test_nontrivial_policy_at_small_beta(paper_system, paper_channel):
    """At beta = 0.01 waiting is optimal somewhere (else the structure tests are vacuous)."""
    r = solve_rvi(
        known_model(paper_system, paper_channel, 30), Objective.information_tradeoff(0.01)
    )
    assert 0 < r.transmit_probability.sum() < r.model.n_states


def test_rvi_never_returns_silent_max_iter(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 30)
    with pytest.raises(SolverError, match="did not meet the span rule"):
        solve_rvi(m, Objective.information_tradeoff(0.01), max_iter=5)


def test_lp_randomized_states_zero_unconstrained(paper_system, paper_channel):
    r = solve_lp(known_model(paper_system, paper_channel, 20), Objective.information_tradeoff(0.05))
    assert r.randomized_states == 0
    np.testing.assert_allclose(r.occupation.sum(), 1.0, atol=1e-7)


def test_drop_negligible_by_hand():
    """Row [1, 1e-17, -0.5]: |1e-17| < eps * 1 (eps = 2.2e-16) is dropped, -0.5 is kept.
    Row [1e-20, 2e-20, 0]: relative to its own largest entry nothing is negligible."""
    import scipy.sparse as sp

    from secopt.solvers.lp import _drop_negligible

    A = sp.csr_array(np.array([[1.0, 1e-17, -0.5], [1e-20, 2e-20, 0.0]]))
    B, n = _drop_negligible(A, np.finfo(float).eps)
    assert n == 1
    np.testing.assert_array_equal(B.toarray(), [[1.0, 0.0, -0.5], [1e-20, 2e-20, 0.0]])
    assert _drop_negligible(A, 0.0)[1] == 0


@pytest.mark.parametrize("beta", [0.01, 0.7])
def test_fast_lp_path_equals_plain_lp_and_rvi(paper_system, paper_channel, beta):
    """The default unconstrained path (tolerance 1e-6, negligible coefficients dropped)
    and the plain one (Clarabel's defaults, every coefficient) both reproduce RVI, an
    independent algorithm. At N = 100 the reset coefficients w(0, n_e)/w(n, n_e) ~
    rho(A)^(-2n) fall below machine epsilon for n >~ 65, so some are dropped."""
    from secopt.solvers.lp import CLARABEL_FAST_SETTINGS, CLARABEL_SETTINGS

    m = known_model(paper_system, paper_channel, 100)
    obj = Objective.information_tradeoff(beta)
    rvi = solve_rvi(m, obj)
    fast = solve_lp(m, obj)
    plain = solve_lp(m, obj, settings=CLARABEL_SETTINGS, drop_tol=0.0)
    assert fast.solver_stats["settings"] == CLARABEL_FAST_SETTINGS
    assert fast.solver_stats["dropped_coefficients"] > 0
    assert plain.solver_stats["dropped_coefficients"] == 0
    for r in (fast, plain):
        cc = crosscheck(r, rvi)
        assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8


def test_fast_lp_failure_falls_back_to_plain(paper_system, paper_channel, monkeypatch):
    """A fast attempt stopped after 3 iterations cannot be 'optimal'; solve_lp repeats it
    with Clarabel's defaults and every coefficient, and the answer still equals RVI's."""
    import secopt.solvers.lp as lp

    monkeypatch.setattr(lp, "CLARABEL_FAST_SETTINGS", {**lp.CLARABEL_FAST_SETTINGS, "max_iter": 3})
    m = known_model(paper_system, paper_channel, 30)
    obj = Objective.information_tradeoff(0.05)
    r = solve_lp(m, obj)
    assert "first_attempt_error" in r.solver_stats
    assert r.solver_stats["settings"] == lp.CLARABEL_SETTINGS and r.solver_stats["drop_tol"] == 0
    cc = crosscheck(r, solve_rvi(m, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8


def test_constrained_lp_uses_default_tolerances(paper_system, paper_channel):
    from secopt import Constraint
    from secopt.solvers.lp import CLARABEL_SETTINGS

    m = known_model(paper_system, paper_channel, 10)
    r = solve_lp(m, Objective({"information": 1.0}), [Constraint("estimation_error", at_most=6.0)])
    assert r.solver_stats["settings"] == CLARABEL_SETTINGS


def test_unconstrained_lp_policy_is_deterministic():
    """Scalar system found by a random sweep: at the fast tolerance the interior point
    left 2.3e-7 of transmit probability at a state with mass 0.04, which the cross-check
    flagged as a mismatch. Some deterministic policy is optimal (no constraints), so the
    LP's policy must be deterministic and equal RVI's on visited states."""
    from secopt import System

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
    cc = crosscheck(lp, solve_rvi(m, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8


@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_lp_equals_rvi_on_random_problems(seed):
    """Property: on random bounded problems the LP (fast path) and RVI, two independent
    algorithms, agree to 1e-8 with the same actions on visited states (cross-check)."""
    prob = random_problem(seed)
    if prob is None:
        return
    m, obj = prob
    lp = solve_lp(m, obj)
    cc = crosscheck(lp, solve_rvi(m, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8
    assert lp.randomized_states == 0
