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


def test_tables_cover_every_reachable_counter(paper_system):
    """Counters were clipped at 1,200, so "transmit iff n >= 1255" was simulated 36 % low.
    A run of S steps reaches counters up to S: the tables now reach them (the trace at
    1,255 is finite and far above the one at 1,200), and past TABLE_CAP a run is refused
    where the trace is still finite and changing (a slowly unstable A = 1.001)."""
    from secopt.analysis.along_time import TABLE_CAP
    from secopt.analysis.along_time import counter_tables as _tables

    tr, half = _tables(paper_system, 1300)
    assert tr.size >= 1302 and np.isfinite(tr[1255]) and tr[1255] > 1e6 * tr[1200]
    slow = System(A=[[1.001]], C=[[1.0]], Q=[[1.0]], R=[[1.0]])
    with pytest.raises(InputError, match=f"counters can pass {TABLE_CAP + 1:,}"):
        simulate(slow, Channel(0.6, 0.5), 2, steps=10 * TABLE_CAP, seed=1)
