"""Finite-horizon DP against brute force; forward evaluation; information patterns."""

import itertools

import numpy as np
import pytest

from secopt import Channel, InputError, Objective, finite_model, known_model, solve_dp


def _brute_force_known(system, lam, lam_e, K, weights):
    """Enumerate every Markov deterministic policy on the states reachable at each stage
    (stage k: n, n_e <= k-1), written from eq. (8) (J_fn_defn) with the covariance
    matrices themselves: the expected cost of a policy is computed by expanding all
    outcomes."""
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
    sizes = [len(s) for s in stages]
    best = np.inf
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
        pytest.param({"estimation_error": 0.7, "information": 0.3}, marks=pytest.mark.slow),
        pytest.param({"estimation_error": 0.2, "information": 0.8}, marks=pytest.mark.slow),
    ],
)
def test_dp_equals_brute_force_k3(paper_system, weights):
    lam, lam_e, K = 0.6, 0.4, 3
    r = solve_dp(finite_model(paper_system, Channel(lam, lam_e), K), Objective(weights), K)
    assert r.objective == pytest.approx(
        _brute_force_known(paper_system, lam, lam_e, K, weights), rel=1e-12
    )


@pytest.mark.parametrize("beta", [0.3, 0.7, 0.9])
@pytest.mark.parametrize("kind", ["trace", "information"])
def test_unknown_never_better_than_known(paper_system, channel, beta, kind):
    """The known pattern sees more: its optimum is never worse (and strictly better
    somewhere, so the comparison can fail)."""
    obj = getattr(Objective, f"{kind}_tradeoff")(beta)
    K = 10
    k = solve_dp(finite_model(paper_system, channel, K, "known"), obj, K).objective
    u = solve_dp(finite_model(paper_system, channel, K, "unknown"), obj, K).objective
    assert u >= k - 1e-12 * max(1.0, abs(k))
    if kind == "trace" and beta == 0.7:
        assert u > k + 1e-6


def test_value_equals_forward_evaluation_and_time_average(paper_system, channel):
    K = 10
    obj = Objective.trace_tradeoff(0.7)
    r = solve_dp(finite_model(paper_system, channel, K), obj, K)
    assert r.forward_objective == pytest.approx(r.objective, rel=1e-13)
    avg = sum(w * r.metrics[m] for m, w in obj.weights.items())
    assert avg * K == pytest.approx(r.objective, rel=1e-13)
    assert r.decisions.shape == (K, r.model.n_states) and r.policy.shape == (K, r.model.n_states, 2)


def test_truncated_belief_update_equals_exact_when_N_reaches_K(paper_system, channel):
    K = 8
    obj = Objective.trace_tradeoff(0.7)
    exact = solve_dp(finite_model(paper_system, channel, K, "unknown"), obj, K).objective
    same = solve_dp(
        finite_model(paper_system, channel, K, "unknown", truncation=12), obj, K
    ).objective
    assert same == exact
    coarse = solve_dp(
        finite_model(paper_system, channel, K, "unknown", truncation=3), obj, K
    ).objective
    assert coarse != exact


def test_horizon_beyond_the_model_is_refused(paper_system, channel):
    """K = 7 on a model built for K = 5 would clip reachable counters."""
    with pytest.raises(InputError, match="exceeds the model's counter range 5"):
        solve_dp(known_model(paper_system, channel, 5), Objective.trace_tradeoff(0.7), 7)
    with pytest.raises(InputError, match="horizon must be an integer >= 1"):
        solve_dp(known_model(paper_system, channel, 5), Objective.trace_tradeoff(0.7), -1)
