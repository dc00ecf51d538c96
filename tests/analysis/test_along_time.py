"""Threshold runs simulated event by event (secopt/analysis/along_time.py)."""

import warnings

import numpy as np
import pytest

from secopt.analysis.along_time import _prefix, chunk_events, chunk_sums


def _table(size=40):
    """A nondecreasing table standing for tr f^n(P_bar), and a log-det table."""
    tr = np.cumsum(np.linspace(1.0, 3.0, size))
    half = np.r_[0.0, np.cumsum(np.full(size - 1, 0.25))]
    return tr, half


@pytest.mark.parametrize(("T", "n", "e"), [(0, 0, 0), (1, 0, 3), (3, 1, 0), (7, 20, 45)])
@pytest.mark.parametrize(("lam", "lam_e"), [(0.6, 0.7), (0.95, 0.1), (0.2, 0.9)])
def test_chunk_events_follow_the_policy_and_sums_equal_the_step_by_step_sums(T, n, e, lam, lam_e):
    """Brute force from the definitions: walking the steps with the drawn events, every
    reception and every overheard step is a transmission step (pre-decision n >= T),
    every transmission step is counted, no transmission step after a reception-free run is
    missing, and the four sums (post-decision counters looked up in the tables: the trace
    clipped at its end, the log-det continued by its last increment, 0.25 here) equal
    chunk_sums's interval sums to rounding."""
    rng = np.random.default_rng(11)
    tr, half = _table()
    m = 3000
    rec, eav, sent = chunk_events(rng, n, T, lam, lam_e, m)
    rec_set, eav_set = set(rec.tolist()), set(eav.tolist())
    nn, ee = n, e
    want = dict.fromkeys(("estimation_error", "eavesdropper_error", "information"), 0.0)
    transmissions = 0
    for k in range(m):
        nu = nn >= T
        assert nu or (k not in rec_set and k not in eav_set)
        transmissions += nu
        if k in eav_set:
            g = ee + 1
            want["information"] += (
                half[g] if g < half.size else half[-1] + 0.25 * (g - half.size + 1)
            )
        nn = 0 if k in rec_set else nn + 1
        ee = 0 if k in eav_set else ee + 1
        want["estimation_error"] += tr[min(nn, tr.size - 1)]
        want["eavesdropper_error"] += tr[min(ee, tr.size - 1)]
    assert sent == transmissions
    got, n_next, e_next = chunk_sums(rec, eav, sent, n, e, m, _prefix(tr), half)
    assert (n_next, e_next) == (nn, ee)
    assert got["transmission_rate"] == transmissions
    for name, v in want.items():
        assert got[name] == pytest.approx(v, rel=1e-12), name


@pytest.mark.parametrize("chunk", [None, 7])
@pytest.mark.parametrize(("T", "lam", "lam_e"), [(0, 0.6, 0.7), (1, 0.6, 0.3), (3, 0.9, 0.2)])
def test_event_runs_estimate_the_exact_threshold_metrics(T, lam, lam_e, chunk):
    """Two runs of 400,000 steps, event by event (with chunks of 7 steps, each restarting
    the geometric draws, too) against evaluate_threshold's closed form: every metric with
    a finite value and no heavy-tail flag within 4.5 standard errors (a failure rate near
    1e-5 per metric for a correct sampler)."""
    from secopt import Channel, System, evaluate_threshold
    from secopt.analysis.simulate import simulate

    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(lam, lam_e)
    exact = evaluate_threshold(s, ch, T).metrics
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = simulate(
            s, ch, T, steps=400_000 if chunk is None else 40_000, runs=2, seed=9, chunk=chunk
        )
    checked = 0
    for name, v in exact.items():
        if np.isfinite(v) and not r.heavy_tail[name]:
            se = r.half_width[name] / 1.96
            assert abs(r.mean[name] - v) <= 4.5 * se + 1e-12, (name, r.mean[name], v, se)
            checked += 1
    assert checked >= 2  # information and transmission_rate are never heavy-tailed
