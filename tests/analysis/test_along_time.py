"""Threshold runs simulated along time (secopt/analysis/along_time.py) against the step loop."""

import warnings

import numpy as np
import pytest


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
