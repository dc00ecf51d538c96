"""Transmission of measurements (Section VI)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt import Channel, InputError, Objective, System
from secopt.io.formulation import load
from secopt.models.measurement import final_stage_check, measurement_violations, solve_measurement

ROOT = Path(__file__).resolve().parents[2] / "formulations"


def test_counterexample_reproduced():
    """Numbers from the example after theorem structural_thm_full_CSI_tx_meas."""
    p = load(ROOT / "paper-measurement-counterexample.toml")
    s = p.system
    np.testing.assert_allclose(np.round(s.P_prior, 4), [[6.2117, 4.7680], [4.7680, 5.9176]], atol=0)
    P2 = np.array([[6.4, 4.5], [4.5, 6.3]])
    chk = final_stage_check(s, p.channel, 0.73, s.P_prior, P2, s.f(s.P_prior))
    np.testing.assert_allclose(
        np.round(chk["costs"], 4), [[5.4979, 5.4427], [5.7103, 5.9216]], atol=0
    )
    assert chk["P1_leq_P2"] and chk["violates_i"]


def _tree(system, lam, lam_e, weights, K, P, Pe, k=1):
    """Independent Bellman recursion on the matrices (no words, no arrays), eq.
    finite_horizon_problem_full_CSI_tx_meas with the information term of SPEC.md §3."""
    if k > K:
        return 0.0
    f = lambda X: system.A @ X @ system.A.T + system.Q  # noqa: E731

    def upd(X):
        S = system.C @ X @ system.C.T + system.R
        return X - X @ system.C.T @ np.linalg.solve(S, system.C @ X)

    g = lambda X: f(upd(X))  # noqa: E731
    best = np.inf
    for nu in (0, 1):
        m = {
            "estimation_error": nu * lam * np.trace(g(P)) + (1 - nu * lam) * np.trace(f(P)),
            "eavesdropper_error": nu * lam_e * np.trace(g(Pe)) + (1 - nu * lam_e) * np.trace(f(Pe)),
            "information": nu
            * lam_e
            * 0.5
            * (np.linalg.slogdet(Pe)[1] - np.linalg.slogdet(upd(Pe))[1]),
            "transmission_rate": nu,
        }
        c = sum(w * m[key] for key, w in weights.items())
        if nu == 0:
            c += _tree(system, lam, lam_e, weights, K, f(P), f(Pe), k + 1)
        else:
            for a, pa in ((g, lam), (f, 1 - lam)):
                for b, pb in ((g, lam_e), (f, 1 - lam_e)):
                    c += pa * pb * _tree(system, lam, lam_e, weights, K, a(P), b(Pe), k + 1)
        best = min(best, c)
    return best


@pytest.mark.parametrize(
    "weights",
    [
        {"estimation_error": 0.7, "eavesdropper_error": -0.3},
        {"estimation_error": 0.6, "information": 0.4},
    ],
)
def test_known_dp_matches_tree_recursion(paper_system, weights):
    ch = Channel(0.6, 0.6)
    K = 4
    r = solve_measurement(paper_system, ch, Objective(weights), K)
    ref = _tree(paper_system, 0.6, 0.6, weights, K, paper_system.P_prior, paper_system.P_prior)
    assert r.objective == pytest.approx(ref, rel=1e-12)
    assert r.extra["forward_objective"] == pytest.approx(r.objective, rel=1e-12)


@pytest.mark.parametrize("beta", [0.3, 0.7, 0.9])
def test_unknown_never_better(paper_system, paper_channel, beta):
    obj = Objective.trace_tradeoff(beta)
    k = solve_measurement(paper_system, paper_channel, obj, 8).objective
    u = solve_measurement(paper_system, paper_channel, obj, 8, "unknown").objective
    assert u >= k - 1e-12 * max(1.0, abs(k))


@settings(max_examples=20, deadline=None)
@given(
    a=st.floats(0.5, 1.4),
    q=st.floats(0.3, 2.0),
    rr=st.floats(0.3, 2.0),
    lam=st.floats(0.2, 0.9),
    lam_e=st.floats(0.2, 0.9),
    beta=st.floats(0.1, 0.9),
)
def test_scalar_structure_theorems(a, q, rr, lam, lam_e, beta):
    """Theorems structural_thm_full_CSI_tx_meas (i), (ii) and fixed_Pi_e_thm_partial_CSI_tx_meas
    hold for scalar systems: no Loewner (= scalar order) violation at any stage."""
    s = System([[a]], [[1.0]], [[q]], [[rr]])
    ch = Channel(lam, lam_e)
    obj = Objective.trace_tradeoff(beta)
    v = measurement_violations(solve_measurement(s, ch, obj, 6))
    assert sum(v["i"]) == 0 and sum(v["ii"]) == 0
    vu = measurement_violations(solve_measurement(s, ch, obj, 6, "unknown"))
    assert sum(vu["i"]) == 0


def test_violation_counter_detects_a_planted_violation(paper_system, paper_channel):
    """Flip one decision against the order: the checker must count it."""
    r = solve_measurement(paper_system, paper_channel, Objective.trace_tradeoff(0.7), 4)
    X = r.covariances[3]
    act = r.policy[3].copy()
    # find a Loewner-comparable pair (a <= b) in one column where a transmits and b transmits
    from secopt.models.measurement import _loewner_leq

    M = _loewner_leq(X)
    a, b = np.argwhere(M)[0]
    col = (
        int(np.flatnonzero((act[a] == 1) & (act[b] == 1))[0])
        if np.any((act[a] == 1) & (act[b] == 1))
        else None
    )
    if col is None:
        pytest.skip("no comparable transmitting pair")
    act[b, col] = 0.0
    r.policy[3] = act
    r.qgap[3][b, col] = 1.0
    assert measurement_violations(r)["i"][3] >= 1


def test_measurement_bad_inputs(paper_system, paper_channel):
    with pytest.raises(InputError, match="limit is K = 12"):
        solve_measurement(paper_system, paper_channel, Objective.trace_tradeoff(0.7), 13)
    with pytest.raises(InputError, match="model.horizon"):
        solve_measurement(paper_system, paper_channel, Objective.trace_tradeoff(0.7), 0)


def test_reachable_vector_counterexample_confirmed(paper_system, paper_channel):
    """Beyond the paper's example (which uses an unreachable P2): on the paper's own system,
    beta = 0.5, K = 8, the final-stage decisions violate theorem
    structural_thm_full_CSI_tx_meas(i) on reachable covariances. Each reported pair is
    re-derived from the final-stage costs (no continuation at k = K), computed here with
    plain numpy: P_a <= P_b (Loewner), P_a transmits and P_b waits for the same P_e."""
    beta, K, lam = 0.5, 8, 0.6
    r = solve_measurement(paper_system, paper_channel, Objective.trace_tradeoff(beta), K)
    pairs = [p for p in measurement_violations(r)["pairs"] if p[0] == "i" and p[1] == K]
    assert pairs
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

    X = r.covariances[K - 1]
    for _, _, a, b, col in pairs:
        assert np.linalg.eigvalsh(X[b] - X[a]).min() >= -1e-12
        assert final_cost(X[a], X[col], 1) < final_cost(X[a], X[col], 0)
        assert final_cost(X[b], X[col], 1) > final_cost(X[b], X[col], 0)


@pytest.mark.parametrize("pattern", ["known", "unknown"])
@pytest.mark.parametrize("beta", [0.7, 0.9])
def test_paper_example_structure_at_other_betas(paper_system, paper_channel, pattern, beta):
    """At beta = 0.7 and 0.9 the K = 8 policies of the paper's example happen to respect the
    threshold structure on every reachable pair (contrast with beta = 0.5 above)."""
    r = solve_measurement(paper_system, paper_channel, Objective.trace_tradeoff(beta), 8, pattern)
    v = measurement_violations(r)
    assert sum(v["i"]) == 0 and sum(v["ii"]) == 0
