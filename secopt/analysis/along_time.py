r"""A few runs of a threshold policy, counters mode, simulated event by event
(:func:`secopt.analysis.simulate.simulate` uses it for at most ``FEW_RUNS`` runs).

With "transmit iff :math:`n \ge T`" the run is a renewal process, so only the events are
drawn, never the steps between them (each run, from pre-decision counters
:math:`(n, n_e)`):

* the first transmission is at step :math:`t_0 = \max(0, T - n)`; from there the sensor
  transmits every step until a reception, :math:`G \sim \mathrm{Geom}(\lambda)` steps
  (support :math:`1, 2, \dots`); after a reception at step :math:`r` the counter is below
  :math:`T` until step :math:`r + T`, so the next transmission is at :math:`r + T + 1`.
  The receptions are :math:`r_1 = t_0 + G_1 - 1`, :math:`r_{k+1} = r_k + T + G_{k+1}`;
* each transmission is overheard independently with probability :math:`\lambda_e`, so the
  overheard ones are every :math:`H`-th transmission, :math:`H \sim
  \mathrm{Geom}(\lambda_e)`, mapped to steps through the transmission windows
  :math:`[r_k + T + 1, r_{k+1}]`.

These are the step loop's laws (receiver and eavesdropper independent given a
transmission); a chunk of steps restarts from the counters at its start, which the
memorylessness of the geometric law allows. The metrics are then sums over the
intervals between events: between consecutive receptions at distance :math:`L` the
post-decision counter runs :math:`0, \dots, L-1`, so the estimation error adds
:math:`S(L) = \sum_{j<L} \mathrm{tr} f^{j}(\bar P)` (a prefix sum of the table, counters
past the table clipped to its last entry as in the step loop); the eavesdropper's error
likewise between overheard steps; the information adds
:math:`\tfrac12(\log\det f^{g}(\bar P) - \log\det \bar P)` at an overheard step with
:math:`g = n_e^- + 1` steps since the last one; the transmission rate counts the
windows' steps. The work is proportional to the events, not the steps.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.batch_means import PartialRuns
from secopt.base.errors import InputError
from secopt.plant.metrics import PAPER_METRICS

__all__ = [
    "threshold_runs",
    "threshold_run",
    "chunk_events",
    "chunk_sums",
    "half_logdet",
    "counter_tables",
    "TABLE_CAP",
    "DEFAULT_CHUNK",
]

#: the tables of tr f^n(P_bar) and log det f^n(P_bar) cover the counters a run can reach
#: (at most its steps), up to this length; past it the trace must be constant or infinite
#: and the log-det increments converged (:mod:`secopt.analysis.simulate`, "Counters past the table")
TABLE_CAP = 20_000
#: steps simulated per chunk (a chunk draws about as many events as it has steps)
DEFAULT_CHUNK = 1 << 20


def _arrivals(rng: np.random.Generator, p: float, first: int, spacing: int, end: int):
    """Arrival steps below ``end``: ``a_1 = first + G_1 - 1``, ``a_{k+1} = a_k + spacing +
    G_{k+1}``, ``G ~ Geom(p)``; none if ``p == 0`` or ``first >= end``."""
    if p <= 0.0 or first >= end:
        return np.empty(0, dtype=np.int64)
    span = end - first
    out = []
    start = first - 1 - spacing  # a_0, so that a_1 = a_0 + spacing + G_1
    while True:
        mean_gap = spacing + 1.0 / p
        k = int(span / mean_gap * 1.05) + 16
        gaps = rng.geometric(p, size=k) + spacing
        pos = start + np.cumsum(gaps)
        if pos[-1] >= end:
            out.append(pos[: np.searchsorted(pos, end)])
            return np.concatenate(out)
        out.append(pos)
        start = int(pos[-1])
        span = end - start


def chunk_events(rng: np.random.Generator, n: int, T: int, lam: float, lam_e: float, m: int):
    """Reception steps, overheard steps and the number of transmissions in ``m`` steps
    from pre-decision counter ``n`` (module docstring)."""
    t0 = max(0, T - n)
    rec = _arrivals(rng, lam, t0, T, m)
    starts = np.concatenate(([t0], rec + T + 1)) if t0 < m else np.empty(0, dtype=np.int64)
    ends = np.concatenate((rec, [m - 1]))[: starts.size]
    keep = starts <= ends  # the window after the last reception may start past the chunk
    starts, ends = starts[keep], ends[keep]
    lengths = ends - starts + 1
    sent = int(lengths.sum())
    q = _arrivals(rng, lam_e, 0, 0, sent)  # overheard transmissions, by their index
    before = np.cumsum(lengths) - lengths  # transmissions before each window
    w = np.searchsorted(before, q, side="right") - 1
    eav = starts[w] + (q - before[w])
    return rec, eav, sent


def _prefix(table: np.ndarray):
    """``S(L) = sum_{j<L} table[min(j, len - 1)]`` for integer arrays ``L >= 0``."""
    with np.errstate(over="ignore"):  # a table that reaches 1e300 sums to inf, as it should
        cum = np.concatenate(([0.0], np.cumsum(table)))
    last, size = table[-1], table.size

    def S(L):
        L = np.asarray(L, dtype=np.int64)
        inner = cum[np.minimum(L, size)]
        over = np.maximum(L - size, 0)
        with np.errstate(invalid="ignore"):
            return np.where(over > 0, inner + over * last, inner)

    return S


def counter_tables(system, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``tr f^n(P_bar)`` and ``(log det f^n - log det P_bar) / 2`` for the counters a run of
    ``steps`` steps can reach; past :data:`TABLE_CAP` only where the tail is exact (the
    trace infinite or constant to 1e-13, the log-det increments converged to 1e-12)."""
    L = min(int(steps), TABLE_CAP) + 2
    with np.errstate(over="ignore", invalid="ignore"):
        chain = system.chain(L)
        tr = np.where(np.isfinite(chain.trace), chain.trace, np.inf)
    half = 0.5 * (chain.logdet - chain.logdet[0])
    if steps + 1 >= L:
        flat = not np.isfinite(tr[-1]) or abs(tr[-1] - tr[-2]) <= 1e-13 * abs(tr[-1])
        inc = np.diff(half[-3:])
        settled = abs(inc[1] - inc[0]) <= 1e-12 * max(1.0, abs(inc[1]))
        if not (flat and settled):
            raise InputError(
                f"steps: counters can pass {L - 1:,} in {steps:,} steps, where tr f^n(P_bar) "
                f"of this system is still changing ({tr[-1]:.6g}); simulate at most "
                f"{L - 2:,} steps per run, or use evaluate (exact)"
            )
    return tr, half


def half_logdet(half: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``half[g]``, continued linearly past the table by its last increment: the increments
    of log det f^n(P_bar) converge (to 0 for a stable A, to log|det A|^2 on the unstable
    part otherwise), and :func:`secopt.analysis.simulate.simulate` builds a table long enough
    that they have (it refuses otherwise)."""
    last = half.size - 1
    g = np.asarray(g)
    if g.size and g.max() <= last:  # inside the table: one gather, no continuation
        return half.take(g)
    slope = half[last] - half[last - 1] if last >= 1 else 0.0
    return np.where(g <= last, half[np.minimum(g, last)], half[last] + (g - last) * slope)


def _counter_sum(S, events: np.ndarray, c0: int, m: int) -> tuple[float, int]:
    """Sum over ``m`` steps of ``table[post-decision counter]`` for a counter reset at
    ``events`` and starting from pre-decision ``c0``; and the counter after the last step."""
    first = m if events.size == 0 else int(events[0])
    lo = S(c0 + 1)
    # counters c0+1, ..., c0+first (past an infinite entry of the table, inf)
    head = S(c0 + first + 1) - lo if np.isfinite(lo) else (np.inf if first else 0.0)
    if events.size == 0:
        return float(head), c0 + m
    gaps = np.diff(np.concatenate((events, [m])))
    return float(head + S(gaps).sum()), int(m - 1 - events[-1])


def chunk_sums(rec, eav, sent, n, e, m, S_tr, half):
    """The four metrics' sums over a chunk with these events (module docstring), and the
    counters after it."""
    est, n_next = _counter_sum(S_tr, rec, n, m)
    eve, e_next = _counter_sum(S_tr, eav, e, m)
    if eav.size:
        g = np.diff(np.concatenate(([-e - 1], eav)))  # n_e^- + 1 at each overheard step
        info = float(half_logdet(half, g).sum())
    else:
        info = 0.0
    sums = {
        "estimation_error": est,
        "eavesdropper_error": eve,
        "information": info,
        "transmission_rate": float(sent),
    }
    return sums, n_next, e_next


def threshold_run(rng, T, lam, lam_e, per, batches, tr, half, chunk=None, on_batch=None):
    """Per-batch sums (``{metric: array of batches}``) of one run of "transmit iff
    n >= T" from counters (0, 0), ``per`` steps per batch; ``on_batch(steps)`` is called
    after each batch (a progress bar)."""
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    S_tr = _prefix(tr)
    out = {name: np.zeros(batches) for name in PAPER_METRICS}
    n = e = 0
    for b in range(batches):
        done = 0
        while done < per:
            m = min(chunk, per - done)
            rec, eav, sent = chunk_events(rng, n, T, lam, lam_e, m)
            sums, n, e = chunk_sums(rec, eav, sent, n, e, m, S_tr, half)
            for name, v in sums.items():
                out[name][b] += v
            done += m
        if on_batch is not None:
            on_batch(per)
    return out


def threshold_runs(unif, widths, T, channel, per, batches, tr, half, chunk, progress):
    """Per-run batch sums (``{metric: runs x batches}``) of a threshold policy, event by
    event; the runs of a block (``widths[i]`` runs on stream ``unif[i]``) draw from its
    stream one after the other."""
    R = int(sum(widths))
    sums = {m: np.zeros((R, batches)) for m in PAPER_METRICS}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=per * batches * R, unit="step", unit_scale=True, leave=False)
    row = 0
    try:
        for rng, width in zip(unif, widths, strict=True):
            for _ in range(width):
                run = threshold_run(
                    rng,
                    T,
                    channel.reception,
                    channel.eavesdrop,
                    per,
                    batches,
                    tr,
                    half,
                    chunk=chunk,
                    on_batch=None if bar is None else bar.update,
                )
                for m in PAPER_METRICS:
                    sums[m][row] = run[m]
                row += 1
    except KeyboardInterrupt:  # the runs done, one after the other (batch_means, "Interrupted")
        raise PartialRuns({m: v[:row] for m, v in sums.items()}) from None
    finally:
        if bar is not None:
            bar.close()
    return sums
