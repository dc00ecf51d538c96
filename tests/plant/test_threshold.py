"""Exact threshold evaluation, Monte Carlo simulation and information bounds (issue: evaluation)."""

import math
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import Channel, Objective, System, evaluate_policy, known_model
from secopt.plant.bounds import information_bounds
from secopt.mdp.evaluate import stationary_distribution
from secopt.solvers.lp import solve_lp
from secopt.analysis.simulate import HeavyTailWarning, simulate
from secopt.plant.threshold import evaluate_threshold
from secopt.models.unknown import unknown_model


def test_always_transmit_closed_form(paper_system):
    """T = 0: both counters geometric; E[tr f^j], j ~ Geom(p), by the Kronecker resolvent
    (test_known's hand derivation); rate 1; information by the truncated chain at N = 200."""
    from tests.models.test_known import _geometric_trace

    ev = evaluate_threshold(paper_system, Channel(0.6, 0.7), 0)
    assert ev.metrics["estimation_error"] == pytest.approx(
        _geometric_trace(paper_system, 0.6), rel=1e-12
    )
    assert ev.metrics["eavesdropper_error"] == pytest.approx(
        _geometric_trace(paper_system, 0.7), rel=1e-12
    )
    assert ev.metrics["transmission_rate"] == 1.0


@pytest.mark.parametrize(
    "lams, T", [((0.6, 0.8), 1), ((0.6, 0.8), 2), ((0.9, 0.5), 1), ((0.9, 0.7), 3), ((0.6, 0.6), 0)]
)
def test_exact_equals_truncated_limit(paper_system, lams, T):
    """Finite cases: the truncated chain's value converges to the exact one as N grows."""
    ch = Channel(*lams)
    ex = evaluate_threshold(paper_system, ch, T).metrics
    errs = []
    for N in (40, 80, 160):
        m = known_model(paper_system, ch, N)
        tv = evaluate_policy(m, (m.info["grid"][0] >= T).astype(float)).metrics
        errs.append(max(abs(tv[k] - ex[k]) / abs(ex[k]) for k in ex))
    assert errs[-1] < 1e-6 and errs[-1] <= errs[0]


def test_divergent_case_inf_while_truncation_grows(paper_system):
    """T = 2, lambda = lambda_e = 0.6: the paper's condition holds (t* = 2), E[tr P_e] = inf;
    the truncated values grow without bound with N."""
    ch = Channel(0.6, 0.6)
    ev = evaluate_threshold(paper_system, ch, 2)
    assert (
        math.isinf(ev.metrics["eavesdropper_error"])
        and "diverges" in ev.reasons["eavesdropper_error"]
    )
    assert ev.paper_condition["holds"] and ev.paper_condition["min_T"] == 2
    vals = []
    for N in (20, 40, 80):
        m = known_model(paper_system, ch, N)
        vals.append(
            evaluate_policy(m, (m.info["grid"][0] >= 2).astype(float)).metrics["eavesdropper_error"]
        )
    assert vals[0] * 10 < vals[1] and vals[1] * 10 < vals[2]  # x27 per doubling here


def test_unknown_model_gives_same_threshold_metrics(paper_system):
    ch = Channel(0.7, 0.5)
    """The threshold policy ignores the eavesdropper: both truncated models give the same
    metrics at the same N, and the receiver's metric tends to the exact value."""
    mu, mk = unknown_model(paper_system, ch, 12), known_model(paper_system, ch, 12)
    tu = evaluate_policy(mu, (mu.info["grid"][0] >= 1).astype(float)).metrics
    tk = evaluate_policy(mk, (mk.info["grid"][0] >= 1).astype(float)).metrics
    for k in ("estimation_error", "transmission_rate"):
        assert tu[k] == pytest.approx(tk[k], rel=1e-12)
    ex = evaluate_threshold(paper_system, ch, 1).metrics
    assert tu["estimation_error"] == pytest.approx(ex["estimation_error"], rel=1e-3)


def test_paper_table_estimation_error_within_monte_carlo(paper_system):
    """Table Pk_Pek_table_infinite_horizon, lambda = 0.6: the paper's Monte Carlo values are
    within a few percent of the exact ones (MC of an infinite-variance quantity)."""
    paper = {1: 5.59, 2: 7.53, 3: 10.76, 4: 15.36, 5: 23.57, 6: 35.07}
    for T, v in paper.items():
        ex = evaluate_threshold(paper_system, Channel(0.6, 0.6), T).metrics["estimation_error"]
        assert abs(ex - v) / ex < 0.03, T


def test_simulation_reproducible_and_matches_light_tailed_exact():
    s = System([[0.9, 0.2], [0.0, 0.7]], [[1, 1]], np.eye(2), [[1]])  # stable: light tails
    ch = Channel(0.7, 0.5)
    a = simulate(s, ch, 1, steps=4000, runs=200, seed=11)
    b = simulate(s, ch, 1, steps=4000, runs=200, seed=11)
    assert a.mean == b.mean
    ex = evaluate_threshold(s, ch, 1).metrics
    for k, v in ex.items():
        assert abs(a.mean[k] - v) <= 4 * a.half_width[k] + 1e-12, k


def test_full_simulation_matches_counters_and_exact(paper_system):
    """End to end: Kalman filter, remote estimator and eavesdropper on real x_k, y_k."""
    ch = Channel(0.95, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HeavyTailWarning)
        full = simulate(paper_system, ch, 0, steps=3000, runs=400, seed=5, mode="full")
    ex = evaluate_threshold(paper_system, ch, 0).metrics
    assert (
        abs(full.mean["estimation_error"] - ex["estimation_error"])
        <= 4 * full.half_width["estimation_error"]
    )
    assert full.mean["transmission_rate"] == 1.0


def test_heavy_tail_warned(paper_system):
    with pytest.warns(HeavyTailWarning, match="eavesdropper_error"):
        simulate(paper_system, Channel(0.6, 0.6), 2, steps=2000, runs=20, seed=1)


@pytest.mark.parametrize("kw", [dict(steps=0), dict(runs=0), dict(seed=None), dict(mode="nope")])
def test_simulation_bad_inputs(paper_system, kw):
    args = dict(steps=100, runs=2, seed=1) | kw
    with pytest.raises(ValueError):
        simulate(paper_system, Channel(0.6, 0.6), 1, **args)


def test_information_bounds_and_lp_respects_epsilon(paper_system, paper_channel):
    b = information_bounds(paper_system, paper_channel)
    assert (
        0 < b["paper"]["Delta_L"] <= b["tight"]["inf"] <= b["tight"]["sup"] <= b["paper"]["Delta_U"]
    )
    # a_N -> sum of log|unstable eigenvalues| (eigenvalue 1 + sqrt(0.1))
    assert b["tight"]["limit"] == pytest.approx(math.log(1 + math.sqrt(0.1)), rel=1e-12)
    m = known_model(paper_system, paper_channel, 40)
    for beta in (0.01, 0.05, 0.3):
        r = solve_lp(m, Objective.information_tradeoff(beta))
        assert r.metrics["information"] >= b["paper"]["epsilon"]


def test_stationary_vs_gth_on_stiff_chain():
    """GTH (Grassmann-Taksar-Heyman) reference, written here, on a chain whose masses span
    1e-30: secopt's scaled sparse solve agrees componentwise."""
    n = 16
    rng = np.random.default_rng(0)
    P = np.zeros((n, n))
    for k in range(n):
        P[k, 0] = 0.9
        if k + 1 < n:
            P[k, k + 1] = 1e-2 * rng.uniform(0.5, 1)
        P[k, k] = 1 - P[k].sum()

    def gth(P):
        A = P.copy()
        m = A.shape[0]
        for k in range(m - 1, 0, -1):
            s = A[k, :k].sum()
            A[:k, k] /= s
            A[:k, :k] += np.outer(A[:k, k], A[k, :k])
        x = np.zeros(m)
        x[0] = 1.0
        for k in range(1, m):
            x[k] = x[:k] @ A[:k, k]
        return x / x.sum()

    ref = gth(P)
    assert ref.min() < 1e-28
    p = stationary_distribution(sp.csr_array(P), np.arange(n))
    np.testing.assert_allclose(p, ref, rtol=1e-9)
