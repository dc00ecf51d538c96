"""Structure checks: the theorems hold where the paper proves them, and the checkers can fail."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from secopt import Channel, Objective, System, finite_model, known_model, solve_dp, solve_rvi
from secopt.analysis.structure import (
    belief_violations,
    check_finite_belief_thresholds,
    check_finite_thresholds,
    check_thresholds,
    final_stage_check,
    measurement_violations,
)
from secopt.io.formulation import load
from secopt.models.measurement import measurement_model
from secopt.models.measurement_dp import solve_measurement
from tests.helpers import FORMULATIONS


def test_threshold_checker_finds_violations():
    grid = np.array([[0, 0, 0], [1, 0, 1], [0, 1, 1]])
    rep = check_thresholds(grid)
    assert (1, 0) in rep.violations_n  # transmits at n = 1 but not at n = 2 (n_e = 0)
    assert (1, 1) in rep.violations_ne  # waits at n_e = 1 but transmits at n_e = 2 (n = 1)


def test_belief_checker_skips_unreachable_cells():
    g = np.array([[1, 0], [0, 1], [1, 1]])
    mask = np.array([[True, True], [False, True], [True, True]])
    assert belief_violations(g, mask) == []  # the 1 -> 0 drop in column 0 is at a masked cell
    mask[1, 0] = True
    assert belief_violations(g, mask) == [(0, 0)]


@pytest.mark.parametrize("beta", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("lams", [(0.6, 0.6), (0.7, 0.4), (0.5, 0.8)])
def test_optimal_stationary_policy_has_threshold_structure(paper_system, beta, lams):
    """Theorem 5.7 (infinite_horizon_thm): transmit iff n above T(n_e); iff n_e below T_e(n)."""
    r = solve_rvi(
        known_model(paper_system, Channel(*lams), 40), Objective.information_tradeoff(beta)
    )
    rep = check_thresholds(r.grid())
    assert rep.ok, (rep.violations_n[:5], rep.violations_ne[:5])


@pytest.mark.parametrize("kind", ["trace", "information"])
@pytest.mark.parametrize("beta", [0.5, 0.7, 0.9])
def test_finite_structure_theorems_paper_example(paper_system, channel, kind, beta):
    """Theorems 3.3 and 5.1 (known) and 4.2 (unknown) on the paper's system, K = 10."""
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    r = solve_dp(finite_model(paper_system, channel, 10), obj, 10)
    assert all(rep.ok for rep in check_finite_thresholds(r))
    u = solve_dp(finite_model(paper_system, channel, 10, "unknown"), obj, 10)
    assert not any(check_finite_belief_thresholds(u))


def test_finite_structure_nontrivial(paper_system, paper_channel):
    """The checks are not vacuous: stage 4 waits and transmits (paper's Fig. threshold_plot)."""
    r = solve_dp(finite_model(paper_system, paper_channel, 10), Objective.trace_tradeoff(0.7), 10)
    g = r.stage_grid(4)[:4, :4]
    assert 0 < g.sum() < 16


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    a=st.floats(0.5, 1.4),
    q=st.floats(0.3, 2.0),
    rr=st.floats(0.3, 2.0),
    lam=st.floats(0.2, 0.9),
    lam_e=st.floats(0.2, 0.9),
    beta=st.floats(0.1, 0.9),
    kind=st.sampled_from(["trace", "information"]),
)
def test_finite_structure_theorems_random_scalar(a, q, rr, lam, lam_e, beta, kind):
    system = System([[a]], [[1.0]], [[q]], [[rr]])
    ch = Channel(lam, lam_e)
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    K = 6
    assert all(
        rep.ok for rep in check_finite_thresholds(solve_dp(finite_model(system, ch, K), obj, K))
    )
    assert not any(
        check_finite_belief_thresholds(solve_dp(finite_model(system, ch, K, "unknown"), obj, K))
    )


def test_measurement_counterexample_reproduced():
    """Numbers from the example after Theorem 6.1 (structural_thm_full_CSI_tx_meas)."""
    p = load(FORMULATIONS / "paper-measurement-counterexample.toml")
    s = p.system
    P2 = np.array([[6.4, 4.5], [4.5, 6.3]])
    chk = final_stage_check(s, p.channel, 0.73, s.P_prior, P2, s.f(s.P_prior))
    np.testing.assert_allclose(
        np.round(chk["costs"], 4), [[5.4979, 5.4427], [5.7103, 5.9216]], atol=0
    )
    assert chk["P1_leq_P2"] and chk["violates_i"]


@settings(max_examples=20, deadline=None)
@given(
    a=st.floats(0.5, 1.4),
    q=st.floats(0.3, 2.0),
    rr=st.floats(0.3, 2.0),
    lam=st.floats(0.2, 0.9),
    lam_e=st.floats(0.2, 0.9),
    beta=st.floats(0.1, 0.9),
)
def test_scalar_measurement_structure_theorems(a, q, rr, lam, lam_e, beta):
    """Theorems 6.1 (i), (ii) and 6.3 hold for scalar systems: no violation at any stage."""
    s = System([[a]], [[1.0]], [[q]], [[rr]])
    ch = Channel(lam, lam_e)
    obj = Objective.trace_tradeoff(beta)
    v = measurement_violations(solve_measurement(measurement_model(s, ch, 6), obj))
    assert sum(v["i"]) == 0 and sum(v["ii"]) == 0
    assert (
        sum(
            measurement_violations(solve_measurement(measurement_model(s, ch, 6, "unknown"), obj))[
                "i"
            ]
        )
        == 0
    )


def test_violation_counter_detects_a_planted_violation(paper_system, paper_channel):
    """Make the Loewner-larger of a comparable transmitting pair wait: part (i) is violated."""
    from secopt.analysis.structure import loewner_leq

    r = solve_measurement(
        measurement_model(paper_system, paper_channel, 4), Objective.trace_tradeoff(0.7)
    )
    act = r.decisions[3]
    M = loewner_leq(r.covariances[3])
    pairs = [
        (a, b, c) for a, b in np.argwhere(M) for c in np.flatnonzero((act[a] == 1) & (act[b] == 1))
    ]
    assert pairs
    a, b, col = pairs[0]
    act = act.copy()
    act[b, col] = 0
    gaps = [g.copy() for g in r.qgap]
    gaps[3][b, col] = 1.0
    planted = r.replace(decisions=r.decisions[:3] + [act], qgap=gaps)
    assert measurement_violations(planted)["i"][3] >= 1
    assert measurement_violations(r)["i"][3] == 0


def test_reachable_vector_counterexample_confirmed(paper_system, paper_channel):
    """Beyond the paper's example (which uses an unreachable P2): on the paper's own system,
    beta = 0.5, K = 8, the final-stage decisions violate Theorem 6.1(i) on reachable
    covariances. Each reported pair is re-derived from the final-stage costs (no
    continuation at k = K), computed here with plain numpy: P_a <= P_b (Loewner), P_a
    transmits and P_b waits for the same P_e."""
    beta, K, lam = 0.5, 8, 0.6
    r = solve_measurement(
        measurement_model(paper_system, paper_channel, K), Objective.trace_tradeoff(beta)
    )
    v = measurement_violations(r)
    pairs = [p for p in v["pairs"] if p["part"] == "i" and p["stage"] == K]
    assert pairs and v["listed_all"]
    A, C, Q, R = paper_system.A, paper_system.C, paper_system.Q, paper_system.R

    def tr_f(X):
        return np.trace(A @ X @ A.T + Q)

    def tr_g(X):
        S = C @ X @ C.T + R
        return np.trace(A @ (X - X @ C.T @ np.linalg.solve(S, C @ X)) @ A.T + Q)

    def final_cost(P, Pe, nu):
        return beta * (nu * lam * tr_g(P) + (1 - nu * lam) * tr_f(P)) - (1 - beta) * (
            nu * lam * tr_g(Pe) + (1 - nu * lam) * tr_f(Pe)
        )

    def from_word(word):  # the maps in the order applied to P_bar+
        X = paper_system.P_prior
        for letter in word:
            X = A @ X @ A.T + Q if letter == "f" else g(X)
        return X

    def g(X):
        S = C @ X @ C.T + R
        return A @ (X - X @ C.T @ np.linalg.solve(S, C @ X)) @ A.T + Q

    X = r.covariances[K - 1]
    for p in pairs:
        a, b, col = p["smaller_index"], p["larger_index"], p["shared_index"]
        for word, index in ((p["smaller"], a), (p["larger"], b), (p["shared"], col)):
            assert np.allclose(from_word(word), X[index], rtol=1e-12, atol=0)
        assert np.linalg.eigvalsh(X[b] - X[a]).min() >= -1e-12
        assert final_cost(X[a], X[col], 1) < final_cost(X[a], X[col], 0)
        assert final_cost(X[b], X[col], 1) > final_cost(X[b], X[col], 0)
    # every violating cell is in exactly one listed pair: the counts add up per part
    for part in ("i", "ii"):
        listed = sum(p["shared_count"] for p in v["pairs"] if p["part"] == part)
        assert listed == sum(v[part]) > 0


def test_the_violation_listing_stops_at_its_limit_and_says_so(
    paper_system, paper_channel, monkeypatch
):
    """With the limit at 3 the first three pairs are listed, the counts stay whole."""
    import secopt.analysis.structure as structure

    r = solve_measurement(
        measurement_model(paper_system, paper_channel, 8), Objective.trace_tradeoff(0.5)
    )
    whole = measurement_violations(r)
    monkeypatch.setattr(structure, "MAX_LISTED_PAIRS", 3)
    cut = measurement_violations(r)
    assert cut["pairs"] == whole["pairs"][:3] and not cut["listed_all"]
    assert (cut["i"], cut["ii"]) == (whole["i"], whole["ii"])


@pytest.mark.parametrize("pattern", ["known", "unknown"])
@pytest.mark.parametrize("beta", [0.7, 0.9])
def test_paper_example_structure_at_other_betas(paper_system, paper_channel, pattern, beta):
    """At beta = 0.7 and 0.9 the K = 8 policies of the paper's example happen to respect the
    threshold structure on every reachable pair (contrast with beta = 0.5 above)."""
    r = solve_measurement(
        measurement_model(paper_system, paper_channel, 8, pattern), Objective.trace_tradeoff(beta)
    )
    v = measurement_violations(r)
    assert sum(v["i"]) == 0 and sum(v["ii"]) == 0
