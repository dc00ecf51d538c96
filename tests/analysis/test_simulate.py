"""Monte Carlo: reproducible, unbiased on light tails, end to end with the Kalman filter."""

import warnings

import numpy as np
import pytest

from secopt import Channel, InputError, System, simulate
from secopt.analysis.simulate import HeavyTailWarning
from secopt.plant.threshold import evaluate_threshold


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
    with pytest.raises(InputError):
        simulate(paper_system, Channel(0.6, 0.6), 1, **args)


@pytest.mark.parametrize("T", [0, 1, 3, 7])
def test_threshold_runs_along_time_equal_the_step_loop(T, monkeypatch):
    """A few runs of a threshold policy are simulated along time (receptions found by one
    pass over the candidate steps); with that path switched off the step loop runs on the
    same draws. Both give the same sums to the last bit, with batch boundaries inside and
    across chunks (chunk 777, 1000 steps per batch)."""
    from secopt import Channel, System
    from secopt.analysis import simulate as sim

    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    kw = dict(steps=20_000, runs=3, seed=5, chunk=777)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        along = sim.simulate(s, Channel(0.6, 0.7), T, **kw)
        monkeypatch.setattr(sim, "FEW_RUNS", 0)
        stepped = sim.simulate(s, Channel(0.6, 0.7), T, **kw)
    assert along.mean == stepped.mean and along.half_width == stepped.half_width
