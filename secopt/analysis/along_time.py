"""One run of a threshold policy, counters mode, simulated along time rather than step by
step (:func:`secopt.analysis.simulate.simulate` uses it for a few runs).

With "transmit iff n >= T" the receiver's counter after a reception at step i stays below
T until step i + T, so the receptions are the steps with a receiver draw below lambda that
are at least T + 1 apart, found greedily in one pass; both counters are then the steps
since the last event, and each metric a lookup of its table. The draws and the order of
the additions are the step loop's, so the sums agree with it to the last bit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["threshold_run_chunk"]


def _since(events: np.ndarray, start: int) -> np.ndarray:
    """Post-step counter after each step: steps since the last event at or before it
    (``0`` at an event), or ``start + i + 1`` before the first one."""
    i = np.arange(events.size)
    last = np.maximum.accumulate(np.where(events, i, -1))
    return np.where(last >= 0, i - last, start + i + 1)


def threshold_run_chunk(RD, ED, n0, e0, T, k0, per, tr, half, acc, sums, r):
    """One run of "transmit iff n >= T" over a chunk of steps, vectorised along time.

    A reception needs n >= T: after one at step i the next candidate is step i + T + 1
    (before the first, step T - n0), so the receptions are found in one pass over the
    steps with RD true (a plain loop over those indices, not over steps);
    everything else is a function of the event times. Sums are accumulated sequentially
    (``cumsum``) in step order, so the result is the step loop's to the last bit."""
    m = RD.size
    rec = np.zeros(m, dtype=bool)
    accepted = []
    eligible = max(0, T - n0)
    for i in np.flatnonzero(RD).tolist():  # a plain loop over candidates: ~50 ns each
        if i >= eligible:
            accepted.append(i)
            eligible = i + T + 1
    rec[accepted] = True
    n_post = _since(rec, n0)
    n_pre = np.r_[n0, n_post[:-1]]
    nu = n_pre >= T
    eav = nu & ED
    e_post = _since(eav, e0)
    e_pre = np.r_[e0, e_post[:-1]]
    terms = {
        "estimation_error": tr.take(n_post, mode="clip"),
        "eavesdropper_error": tr.take(e_post, mode="clip"),
        "information": half.take(e_pre + 1, mode="clip") * eav,
        "transmission_rate": nu.astype(float),
    }
    # batch boundaries inside the chunk: after global steps k with (k + 1) % per == 0
    start = 0
    while start < m:
        stop = min(m, start + per - (k0 + start) % per)
        closes = (k0 + stop) % per == 0
        for name, x in terms.items():
            total = np.cumsum(np.r_[acc[name][r], x[start:stop]])[-1]
            if closes:
                sums[name][r, (k0 + stop - 1) // per] = total
                acc[name][r] = 0.0
            else:
                acc[name][r] = total
        start = stop
    return int(n_post[-1]), int(e_post[-1])
