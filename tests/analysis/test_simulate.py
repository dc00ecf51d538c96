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


def test_threshold_and_its_zero_one_grid_draw_the_same_numbers():
    """A deterministic grid draws the same two uniforms per step as the threshold it spells
    (the third uniform is drawn only for a randomised action), so a seed gives both the same
    runs, bit for bit. 100 runs: more than FEW_RUNS, the vectorised loop."""
    s = System([[0.9, 0.2], [0.0, 0.7]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(0.7, 0.5)
    grid = np.zeros((6, 6))
    grid[2:, :] = 1.0  # transmit iff n >= 2
    a = simulate(s, ch, 2, steps=300, runs=100, seed=3)
    b = simulate(s, ch, grid, steps=300, runs=100, seed=3)
    assert a.mean == b.mean and a.half_width == b.half_width


def test_randomised_grid_matches_its_geometric_closed_form():
    """Transmit with probability q at every state. A transmission is received with
    probability p = q*lam each step, independently of the past, so the post-decision counter
    n is geometric in steady state: P(n = k) = p (1 - p)^k, and E tr f^n = sum_k p (1-p)^k
    tr_k; the same with p_e = q*lam_e for n_e. The information of a step is
    1/2 (log det f^{n_e^- + 1} - log det P_bar) when it is overheard (probability q*lam_e),
    where the pre-decision n_e^- is the previous step's post-decision counter, independent
    of this step's draws: E I = q lam_e sum_k p_e (1 - p_e)^k half_{k+1}."""
    s = System([[0.9, 0.2], [0.0, 0.7]], [[1, 1]], np.eye(2), [[1]])
    lam, lam_e, q = 0.7, 0.5, 0.5
    chain = s.chain(400)
    k = np.arange(400)
    law, law_e = (q * x * (1 - q * x) ** k for x in (lam, lam_e))
    half = 0.5 * (chain.logdet - chain.logdet[0])
    exact = {
        "estimation_error": law @ chain.trace[:400],
        "eavesdropper_error": law_e @ chain.trace[:400],
        "information": q * lam_e * (law_e @ half[1:401]),
        "transmission_rate": q,
    }
    sim = simulate(s, Channel(lam, lam_e), np.full((6, 6), q), steps=2000, runs=200, seed=8)
    for key, value in exact.items():
        assert abs(sim.mean[key] - value) <= 4 * sim.half_width[key] + 1e-12, key


def _interrupt_after(monkeypatch, module, name, calls):
    """Make ``module.name`` raise KeyboardInterrupt on its ``calls + 1``-th call (Ctrl-C)."""
    real = getattr(module, name)
    count = {"n": 0}

    def wrapped(*args, **kwargs):
        count["n"] += 1
        if count["n"] > calls:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)


def _same_estimates(a, b):
    for m in a.mean:
        assert a.mean[m] == b.mean[m] and a.half_width[m] == b.half_width[m], m


def test_ctrl_c_keeps_the_batches_every_run_completed(monkeypatch):
    """Runs stepped together (80 runs of "transmit iff n >= 2"), Ctrl-C in step 2,500 of
    batches of 1,000: the estimates of the first two batches, equal to those of a run
    asked for 2,000 steps in two batches (the same streams, drawn a batch at a time)."""
    import secopt.analysis.simulate as simulate_module

    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(0.7, 0.6)
    kw = dict(runs=80, seed=3, chunk=1000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HeavyTailWarning)
        reference = simulate(s, ch, 2, steps=2000, batches=2, **kw)
        _interrupt_after(monkeypatch, simulate_module, "advance", 2500)
        partial = simulate(s, ch, 2, steps=20000, batches=20, **kw)
    assert partial.interrupted and not reference.interrupted
    assert (partial.steps, partial.batches, partial.runs) == (2000, 2, 80)
    _same_estimates(partial, reference)


def test_ctrl_c_keeps_the_runs_done_one_after_the_other(monkeypatch):
    """Few runs of a threshold are simulated one after the other: Ctrl-C in the third of
    three keeps the first two, equal to asking for two runs (a block per run, and
    SeedSequence.spawn gives the first two blocks the same streams either way)."""
    import secopt.analysis.along_time as along_time

    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(0.7, 0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HeavyTailWarning)
        reference = simulate(s, ch, 1, steps=4000, runs=2, seed=5)
        _interrupt_after(monkeypatch, along_time, "threshold_run", 2)
        partial = simulate(s, ch, 1, steps=4000, runs=3, seed=5)
    assert partial.interrupted and (partial.runs, partial.steps) == (2, 4000)
    _same_estimates(partial, reference)


def test_ctrl_c_before_two_batches_is_the_interrupt(monkeypatch):
    import secopt.analysis.simulate as simulate_module

    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    _interrupt_after(monkeypatch, simulate_module, "advance", 1500)
    with pytest.raises(KeyboardInterrupt):
        simulate(s, Channel(0.7, 0.6), 2, steps=20000, runs=80, seed=3, batches=20)
