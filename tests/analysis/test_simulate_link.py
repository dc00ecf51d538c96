"""Monte Carlo on Markov links and with power levels (:mod:`secopt.analysis.simulate_link`)
against the exact evaluation of the same schedule (:mod:`secopt.models.link_theory`, the
model's untruncated tails), an independent computation."""

import numpy as np
import pytest

from secopt import Channel, InputError, System, evaluate_threshold, simulate
from secopt.analysis.simulate_link import link_action_grid
from secopt.models.link_theory import evaluate_link_threshold
from secopt.plant.link import MarkovChannel

#: rho(A) = 1.05: rho^4 = 1.22, so a counter that fails with probability at most 0.8 per
#: transmission has a finite per-step variance (light tails: the intervals are reliable)
LIGHT = System([[1.05, 0.1], [0.0, 0.7]], [[1, 1]], np.eye(2), [[1]])
GE_T = [[0.9, 0.1], [0.3, 0.7]]


def _within(sim, exact, k=4.5):
    for m, v in sim.mean.items():
        assert not sim.heavy_tail[m], m
        assert abs(v - exact[m]) <= k * sim.half_width[m] + 1e-12, (m, v, exact[m])


@pytest.mark.parametrize("observed", ["current", "previous"])
@pytest.mark.parametrize("mode", ["counters", "full"])
def test_threshold_on_a_gilbert_elliott_link_matches_the_exact_values(observed, mode):
    link = MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4], observed=observed)
    exact = evaluate_link_threshold(LIGHT, link, (1, 2)).metrics
    sim = simulate(LIGHT, link, (1, 2), steps=8000, runs=100, seed=11, mode=mode)
    assert set(sim.mean) == {
        "estimation_error",
        "eavesdropper_error",
        "information",
        "transmission_rate",
    }
    _within(sim, exact)


def test_power_levels_report_energy_within_the_exact_interval():
    link = MarkovChannel(
        GE_T, [[0.6, 0.3], [0.9, 0.6]], [[0.3, 0.2], [0.5, 0.4]], powers=[1.0, 3.0]
    )
    exact = evaluate_link_threshold(LIGHT, link, (0, 1), levels=(1, 2)).metrics
    sim = simulate(LIGHT, link, (0, 1), levels=(1, 2), steps=8000, runs=100, seed=5)
    assert "energy" in sim.mean
    _within(sim, exact)


def test_a_one_state_link_is_the_iid_link():
    """A MarkovChannel with one state goes through the link simulation; the exact values of
    the i.i.d. threshold evaluation (eq. (11), the paper's closed forms) are its reference."""
    link = MarkovChannel([[1.0]], [0.7], [0.5])
    sim = simulate(LIGHT, link, 2, steps=8000, runs=100, seed=2)
    _within(sim, evaluate_threshold(LIGHT, Channel(0.7, 0.5), 2).metrics)


def test_the_same_seed_gives_the_same_numbers_whatever_the_chunk():
    link = MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4], observed="previous")
    a = simulate(LIGHT, link, (1, 2), steps=400, runs=30, seed=9)
    b = simulate(LIGHT, link, (1, 2), steps=400, runs=30, seed=9, chunk=7)
    assert a.mean == b.mean and a.half_width == b.half_width


def test_a_randomized_grid_is_followed_with_its_probabilities():
    """Transmit with probability 1/2 in every state: the transmission rate is 1/2."""
    link = MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4])
    grid = np.full((3, 3, 2, 2), 0.5)
    sim = simulate(LIGHT, link, grid, steps=4000, runs=50, seed=4)
    rate = sim.mean["transmission_rate"]
    assert abs(rate - 0.5) <= 4.5 * sim.half_width["transmission_rate"]


@pytest.mark.parametrize(
    "policy, needle",
    [
        (np.zeros((3, 3)), r"shape \(N\+1, N_e\+1, 2\)"),
        (np.full((3, 3, 2), 5), "action indices 0..1"),
        (np.full((3, 3, 2, 2), 0.7), "sum to 1"),
        ((1, 2, 3), "thresholds"),
        (-1, "thresholds"),
    ],
)
def test_bad_link_schedules_name_the_shape_or_values(policy, needle):
    link = MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4])
    with pytest.raises(InputError, match=needle):
        link_action_grid(link, policy)


def test_levels_need_a_link():
    with pytest.raises(InputError, match="levels applies to a MarkovChannel"):
        simulate(LIGHT, Channel(0.6, 0.6), 1, steps=20, seed=1, levels=1)


UNKNOWN_LINKS = {
    "current": MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4], observed="current"),
    "previous": MarkovChannel(GE_T, [0.95, 0.5], [0.7, 0.4], observed="previous"),
    "levels": MarkovChannel.iid([0.6, 0.9], [0.3, 0.7], powers=[1.0, 3.0]),
}


@pytest.mark.parametrize("which", list(UNKNOWN_LINKS))
def test_unknown_eavesdropper_schedule_tracks_its_belief(which):
    """A schedule solved on the unknown-eavesdropper model acts on (n, belief, c); the runs
    track the belief along and the true n_e apart. Reference: the solve's exact untruncated
    metrics of the same policy (the model's tails, the hidden counter's included)."""
    from secopt import Objective, solve_rvi, unknown_model

    link = UNKNOWN_LINKS[which]
    model = unknown_model(LIGHT, link, 5)
    w = {"estimation_error": 0.2, "information": 0.8} | (
        {"energy": 0.1} if which == "levels" else {}
    )
    res = solve_rvi(model, Objective(w))
    grid = res.policy.reshape(model.layout.shape + (model.n_actions,))
    assert 0.05 < res.metrics["transmission_rate"] < 0.95  # the schedule does wait
    assert set(res.metric_status.values()) == {"exact"}
    exact = res.metrics
    mode = "full" if which == "previous" else "counters"  # the plant and Kalman filter too
    sim = simulate(LIGHT, link, grid, model=model, steps=8000, runs=100, seed=3, mode=mode)
    _within(sim, exact)
    with pytest.raises(InputError, match="beliefs on its second axis"):
        simulate(LIGHT, link, grid[:, :5], model=model, steps=100, seed=1)
