"""Finite horizon: exact DP against brute force, information patterns, structure theorems."""

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from secopt import Channel, InputError, Objective, System
from secopt.models.finite import finite_model, solve_dp
from secopt.problem import Problem
from secopt.analysis.structure import check_finite_thresholds, check_thresholds


def _brute_force_known(system, lam, lam_e, K, weights):
    """Enumerate every Markov deterministic policy on the states reachable at each stage
    (stage k: n, n_e <= k-1), written from eq. J_fn_defn with the covariance matrices
    themselves: the expected cost of a policy is computed by expanding all outcomes."""
    f = lambda X: system.A @ X @ system.A.T + system.Q  # noqa: E731
    Pb = system.P_bar

    def cost(P, Pe, nu):
        m = {
            "estimation_error": nu * lam * np.trace(Pb) + (1 - nu * lam) * np.trace(f(P)),
            "eavesdropper_error": nu * lam_e * np.trace(Pb) + (1 - nu * lam_e) * np.trace(f(Pe)),
            "information": nu
            * lam_e
            * 0.5
            * (np.linalg.slogdet(f(Pe))[1] - np.linalg.slogdet(Pb)[1]),
            "transmission_rate": nu,
        }
        return sum(w * m[k] for k, w in weights.items())

    mats = [Pb]
    for _ in range(K):
        mats.append(f(mats[-1]))
    stages = [[(n, e) for n in range(k) for e in range(k)] for k in range(1, K + 1)]
    best = np.inf
    sizes = [len(s) for s in stages]
    for bits in itertools.product((0, 1), repeat=sum(sizes)):
        pol, i = [], 0
        for s, size in zip(stages, sizes, strict=True):
            pol.append(dict(zip(s, bits[i : i + size], strict=True)))
            i += size

        def value(k, n, e, pol=pol):
            if k > K:
                return 0.0
            nu = pol[k - 1][(n, e)]
            v = cost(mats[n], mats[e], nu)
            if nu == 0:
                return v + value(k + 1, n + 1, e + 1)
            return v + (
                lam * lam_e * value(k + 1, 0, 0)
                + lam * (1 - lam_e) * value(k + 1, 0, e + 1)
                + (1 - lam) * lam_e * value(k + 1, n + 1, 0)
                + (1 - lam) * (1 - lam_e) * value(k + 1, n + 1, e + 1)
            )

        best = min(best, value(1, 0, 0))
    return best


@pytest.mark.parametrize(
    "weights",
    [
        {"estimation_error": 0.7, "eavesdropper_error": -0.3},
        {"estimation_error": 0.7, "information": 0.3},
        {"estimation_error": 0.2, "information": 0.8},
    ],
)
def test_dp_equals_brute_force_k3(paper_system, weights):
    K = 3
    r = solve_dp(finite_model(paper_system, Channel(0.6, 0.6), K), Objective(weights), K)
    bf = _brute_force_known(paper_system, 0.6, 0.6, K, weights)
    assert r.objective == pytest.approx(bf, rel=1e-12)


@pytest.mark.parametrize("beta", [0.3, 0.5, 0.7, 0.9])
@pytest.mark.parametrize("kind", ["trace", "information"])
def test_unknown_never_better_than_known(paper_system, paper_channel, beta, kind):
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    K = 10
    k = solve_dp(finite_model(paper_system, paper_channel, K, "known"), obj, K).objective
    u = solve_dp(finite_model(paper_system, paper_channel, K, "unknown"), obj, K).objective
    assert u >= k - 1e-12 * max(1.0, abs(k))


def test_value_equals_forward_evaluation_and_time_average(paper_system, paper_channel):
    K = 10
    obj = Objective.trace_tradeoff(0.7)
    r = solve_dp(finite_model(paper_system, paper_channel, K), obj, K)
    assert r.extra["forward_objective"] == pytest.approx(r.objective, rel=1e-13)
    avg = sum(w * r.metrics[m] for m, w in obj.weights.items())
    assert avg * K == pytest.approx(r.objective, rel=1e-13)


def test_truncated_belief_update_sizes(paper_system, paper_channel):
    """truncation >= K is the exact update (same model); truncation N < K gives
    (K+1)(2^(N+1)-1) states (remark belief_discret_remark), the counter still reaching K."""
    K = 8
    obj = Objective.trace_tradeoff(0.7)
    exact = solve_dp(finite_model(paper_system, paper_channel, K, "unknown"), obj, K).objective
    same = solve_dp(
        finite_model(paper_system, paper_channel, K, "unknown", truncation=12), obj, K
    ).objective
    assert same == exact
    m = finite_model(paper_system, paper_channel, K, "unknown", truncation=4)
    assert m.n_states == (K + 1) * (2**5 - 1) and m.info["M"] == K


@pytest.mark.parametrize("kind", ["trace", "information"])
@pytest.mark.parametrize("beta", [0.5, 0.7, 0.9])
def test_structure_theorems_paper_example(paper_system, paper_channel, kind, beta):
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    r = solve_dp(finite_model(paper_system, paper_channel, 10), obj, 10)
    assert all(rep.ok for rep in check_finite_thresholds(r))


def test_structure_nontrivial(paper_system, paper_channel):
    """The checks above are not vacuous: stage 4 waits and transmits (paper's Fig. 2)."""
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
def test_structure_theorems_random_scalar(a, q, rr, lam, lam_e, beta, kind):
    """Theorems structural_thm_full_CSI_alt / structural_thm_full_CSI (known, both parts) and
    fixed_Pi_e_thm_partial_CSI_alt (unknown, threshold in n per belief) on random scalar systems."""
    system = System([[a]], [[1.0]], [[q]], [[rr]])
    ch = Channel(lam, lam_e)
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    K = 6
    r = solve_dp(finite_model(system, ch, K), obj, K)
    assert all(rep.ok for rep in check_finite_thresholds(r))
    u = solve_dp(finite_model(system, ch, K, "unknown"), obj, K)
    B = u.model.info["beliefs"].vectors.shape[0]
    for k in range(1, K + 1):
        grid = u.policy[k - 1].reshape(K + 1, B)
        mask = (u.distribution[k - 1] > 0).reshape(K + 1, B) & (
            u.extra["qgap"][k - 1] > 1e-9
        ).reshape(K + 1, B)
        # compare only along n within one belief: reachable n at stage k is 0..k-1
        assert not check_thresholds(grid, mask).violations_n


def test_bad_finite_inputs(paper_system, paper_channel):
    with pytest.raises(InputError, match="model.horizon"):
        Problem(paper_system, paper_channel, Objective.trace_tradeoff(0.7), horizon=0)
    with pytest.raises(InputError, match="Phi\\^N"):
        finite_model(paper_system, paper_channel, 17, "unknown")
    finite_model(paper_system, paper_channel, 17, "unknown", truncation=10)  # suggested fix works
    p = Problem(paper_system, paper_channel, Objective.trace_tradeoff(0.7), horizon=5)
    with pytest.raises(InputError, match="'dp'"):
        p.solve("lp")


@pytest.mark.parametrize("kind", ["trace", "information"])
def test_unknown_structure_paper_example(paper_system, paper_channel, kind):
    """Theorem fixed_Pi_e_thm_partial_CSI_alt on the paper's example, K = 10."""
    from secopt.analysis.structure import check_finite_belief_thresholds

    for beta in (0.5, 0.7, 0.9):
        obj = getattr(Objective, f"{kind}_tradeoff")(beta)
        r = solve_dp(finite_model(paper_system, paper_channel, 10, "unknown"), obj, 10)
        assert not any(check_finite_belief_thresholds(r))
