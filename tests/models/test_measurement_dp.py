"""Measurement-case DP (Section VI) against an independent tree recursion."""

import numpy as np
import pytest

from secopt import Channel, Objective
from secopt.models.measurement import measurement_model
from secopt.models.measurement_dp import solve_measurement


def _tree(system, lam, lam_e, weights, K, P, Pe, k=1):
    """Independent Bellman recursion on the matrices (no words, no arrays), eq. (28)
    (finite_horizon_problem_full_CSI_tx_meas) with the information term of
    docs/conventions.md."""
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
    lam, lam_e, K = 0.6, 0.4, 4
    r = solve_measurement(
        measurement_model(paper_system, Channel(lam, lam_e), K), Objective(weights)
    )
    ref = _tree(paper_system, lam, lam_e, weights, K, paper_system.P_prior, paper_system.P_prior)
    assert r.objective == pytest.approx(ref, rel=1e-12)
    assert r.forward_objective == pytest.approx(r.objective, rel=1e-12)


@pytest.mark.parametrize("beta", [0.3, 0.7, 0.9])
def test_unknown_never_better(paper_system, channel, beta):
    obj = Objective.trace_tradeoff(beta)
    k = solve_measurement(measurement_model(paper_system, channel, 8), obj).objective
    u = solve_measurement(measurement_model(paper_system, channel, 8, "unknown"), obj).objective
    assert u >= k - 1e-12 * max(1.0, abs(k))
