r"""Monte Carlo simulation of a schedule, vectorised over independent runs.

Counter level (default)
    Each run carries the counters :math:`(n, n_e)` (and for the unknown pattern the
    belief index). At each step the policy gives :math:`\nu`, and
    :math:`\gamma \sim B(\lambda)`, :math:`\gamma_e \sim B(\lambda_e)` are drawn. The
    post-decision counters are :math:`0` on a received (overheard) transmission and
    :math:`n+1` (:math:`n_e+1`) otherwise. The per-step metrics are
    :math:`\mathrm{tr} f^{n}(\bar P)`, :math:`\mathrm{tr} f^{n_e}(\bar P)`, the realised
    :math:`I_{e,k}` of eq. (19) (directed_mutual_info)
    (:math:`\tfrac12(\log\det f^{n_e^-+1} - \log\det\bar P)` when overheard, else 0) and
    :math:`\nu`.

Markov links and power levels
    The same runs on a :class:`~secopt.plant.link.MarkovChannel`, with the channel state
    drawn along (:mod:`secopt.analysis.simulate_link`).

Full
    Simulates the plant, the sensor's steady-state Kalman filter and both remote
    estimators on real :math:`x_k, y_k`, and measures the squared errors
    :math:`\|x_k - \hat x_{k|k}\|^2` and :math:`\|x_k - \hat x_{e,k|k}\|^2`, whose means are
    ``estimation_error`` and ``eavesdropper_error``. This is the end-to-end check of the
    covariance bookkeeping. Initial conditions follow the paper:
    :math:`x_0 \sim N(0, \bar P)` around estimates at 0.

Counters past the table
    The per-step metrics come from tables of :math:`\mathrm{tr} f^n(\bar P)` and
    :math:`\log\det f^n(\bar P)` indexed by the counter, which never exceeds the run's
    number of steps. The tables cover every reachable counter up to :data:`TABLE_CAP`
    steps (they were clipped at 1,200 before, which biased ``threshold:1255`` by 36 %);
    longer runs continue the trace by its last entry and the log-det linearly by its last
    increment, which is exact only when the trace is infinite or constant there and the
    increments have converged: otherwise the run is refused with the length it allows.

Randomness
    Runs are grouped in blocks of :func:`block_runs` (a function of ``runs`` alone), and
    block ``b`` draws from its own streams, children of
    ``numpy.random.SeedSequence(seed).spawn(number of blocks)[b]`` (one stream for the
    uniforms, one for the plant noise). Blocks are what an executor spreads over workers
    (:mod:`secopt.base.executor`), and the uniforms of a block are drawn in step order
    whatever the chunking, so a seed gives the same numbers, bit for bit, on one process or
    on any number of workers. Each step draws two uniforms per run (reception,
    eavesdropping), and a third only when the policy grid randomises somewhere, so a
    threshold and the 0/1 grid that spells it draw the same numbers. A threshold policy
    with at most :data:`FEW_RUNS` runs is
    simulated event by event (:mod:`secopt.analysis.along_time`): each block's stream
    draws the events of its runs one run after the other, chunk by chunk, so the numbers
    do not depend on the workers either (they do on ``chunk``, whose chunks restart
    the geometric draws).

Confidence intervals (batch means)
    Each run's horizon is cut into ``batches`` equal batches. The mean is that of all
    batch means, and the interval is :math:`\pm 1.96\,s/\sqrt{R B}` (R runs, B batches).
    If one batch holds more than 10% of a metric's total, the tail dominates and the
    interval is meaningless (e.g. :math:`E[\mathrm{tr} P_e] = \infty`). This raises a
    :class:`~secopt.base.errors.HeavyTailWarning` and flags the metric.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.along_time import counter_tables, half_logdet, threshold_runs
from secopt.analysis.batch_means import (
    HeavyTailWarning,
    PartialRuns,
    SimulationResult,
    _statistics,
    partial_statistics,
)
from secopt.analysis.runs import BlockStreams, PlantRuns, advance, end_batch
from secopt.analysis.simulate_link import link_action_grid, simulate_link_blocks
from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.executor import SERIAL
from secopt.mdp.core import MDP
from secopt.models.beliefs import eavesdrop_alphabet
from secopt.models.extension import estimation
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.metrics import PAPER_METRICS
from secopt.plant.system import System

__all__ = ["SimulationResult", "simulate", "block_runs", "check_budget", "HeavyTailWarning"]

#: the batch sums (runs x batches x metrics doubles) held at once
MAX_BATCH_BYTES = 2 * 2**30
#: run-steps per second and core in counters mode (benchmarks/simulate.py prints it)
RUN_STEPS_PER_S = 5e7
#: the largest runs x steps accepted (a few core-hours; larger is never what was meant)
MAX_RUN_STEPS = 10**12

#: runs at most for which a threshold policy is simulated event by event, run by run
#: (:mod:`secopt.analysis.along_time`); more runs step together, vectorised over runs
FEW_RUNS = 64


def check_budget(runs: int, steps: int, batches: int, names=("runs", "steps")) -> None:
    """Refuse ``runs`` runs of ``steps`` steps whose batch sums exceed
    :data:`MAX_BATCH_BYTES` or whose run-steps exceed :data:`MAX_RUN_STEPS`, before any
    run (``names``: how the caller calls the two, e.g. ``("--mc-seeds", "--mc-steps")``)."""
    r, s = names
    memory = runs * batches * len(PAPER_METRICS) * 8
    if memory > MAX_BATCH_BYTES:
        raise InputError(
            f"{r} must be at most {MAX_BATCH_BYTES // (batches * len(PAPER_METRICS) * 8):,} "
            f"with {batches} batches (the batch sums take {memory / 2**30:.1f} GiB), found {runs:,}"
        )
    if runs * steps > MAX_RUN_STEPS:
        raise InputError(
            f"{r} x {s} must be at most {MAX_RUN_STEPS:.0e} (about "
            f"{MAX_RUN_STEPS / RUN_STEPS_PER_S / 3600:.0f} core-hours at "
            f"{RUN_STEPS_PER_S:.0e} run-steps/s), found {runs * steps:.3g}"
        )


def block_runs(runs: int) -> int:
    """Runs per stream block: ``runs // 8`` clipped to ``[1, 4096]``, so that any count of
    eight runs or more splits into at least eight blocks, and large counts draw few streams
    per chunk."""
    return int(min(4096, max(1, runs // 8)))


def simulate(
    system: System,
    channel: Channel | MarkovChannel,
    policy,
    *,
    steps: int,
    runs: int = 1,
    seed: int,
    mode: str = "counters",
    batches: int = 20,
    model=None,
    progress: bool = False,
    chunk: int | None = None,
    executor=None,
    levels=None,
) -> SimulationResult:
    """Simulate ``runs`` independent runs of ``steps`` steps.

    Parameters
    ----------
    channel : Channel or MarkovChannel
        An i.i.d. link, or a Markov-modulated one with optional power levels
        (:mod:`secopt.analysis.simulate_link`; with ``model``, the unknown eavesdropper's
        schedule over ``(n, belief, c)``).
    policy : int or array
        ``T`` for "transmit iff n >= T", or a transmit-probability grid from a solve
        (``(N+1, N+1)`` over ``(n, n_e)`` for the known pattern; ``(N+1, B)`` over
        ``(n, belief)`` with ``model`` for the unknown pattern). Randomized entries are
        followed with their probability. On a :class:`MarkovChannel`: a threshold per
        channel state (or one for all), an ``(N+1, N_e+1, M)`` grid of action indices or
        an ``(N+1, N_e+1, M, L+1)`` grid of action probabilities
        (:func:`~secopt.analysis.simulate_link.link_action_grid`).
    levels : int or sequence, optional
        On a :class:`MarkovChannel` with a threshold: the level per channel state (default
        the best reception).
    mode : ``"counters"`` or ``"full"``
    seed : int
        Required: results are reproducible bit for bit, for any executor.
    executor : optional
        Where the blocks of runs are simulated (:mod:`secopt.base.executor`; default here).

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> r = simulate(s, Channel(0.9, 0.9), 0, steps=2000, runs=50, seed=1)  # light tails
    >>> abs(r.mean["transmission_rate"] - 1.0) < 1e-12
    True
    """
    steps = validate.integer(steps, "steps", minimum=1)
    runs = validate.integer(runs, "runs", minimum=1)
    batches = validate.integer(batches, "batches", minimum=2)
    seed = validate.integer(seed, "seed", minimum=0)
    if steps % batches:
        raise InputError(
            f"steps must be a multiple of batches ({batches}) so that every batch has the same "
            f"length, found {steps}"
        )
    if mode not in ("counters", "full"):
        raise InputError(f"mode must be 'counters' or 'full', found {mode!r}")
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", (Channel, MarkovChannel))
    if chunk is not None:
        chunk = validate.integer(chunk, "chunk", minimum=1)
    markov = isinstance(channel, MarkovChannel)
    if levels is not None and not markov:
        raise InputError("levels applies to a MarkovChannel (a link with power levels)")
    beliefs = None
    if markov:
        policy = link_action_grid(channel, policy, levels)
        beliefs = _link_beliefs(model, channel, policy)
    else:
        policy = _check_policy(policy, model)
    check_budget(runs, steps, batches)
    ex = SERIAL if executor is None else executor
    if not (hasattr(ex, "map") and hasattr(ex, "workers")):
        raise InputError(
            "executor must be an executor (secopt.base.executor; e.g. secopt.apps.executor."
            f"executor(workers=2)), found {validate.describe(executor)}"
        )
    unknown = model is not None and getattr(estimation(model), "family", None) == "unknown"
    R = int(runs)
    size = block_runs(R)
    n_blocks = -(-R // size)
    if ex.workers > 1:
        per_task = max(1, -(-n_blocks // (4 * ex.workers)))
        groups = [
            tuple(range(i, min(i + per_task, n_blocks))) for i in range(0, n_blocks, per_task)
        ]
    else:
        groups = [tuple(range(n_blocks))]
    per = steps // batches
    common = dict(steps=int(steps), runs=R, seed=int(seed), mode=mode, batches=int(batches))
    if markov:
        fail = (channel.failure_radius("reception")[0], channel.failure_radius("eavesdrop")[0])
        task, kwargs = simulate_link_blocks, dict(
            system=system, link=channel, grid=policy, block_size=size, chunk=chunk,
            beliefs=beliefs,
        )  # fmt: skip
    else:
        fail = (1.0 - channel.reception, 1.0 - channel.eavesdrop)
        task, kwargs = _simulate_blocks, dict(
            system=system, channel=channel, chunk=chunk, progress=progress and ex.workers == 1,
            policy=policy if isinstance(policy, (int, np.integer)) else np.asarray(policy, float),
            beliefs_next=estimation(model).params.beliefs.next if unknown else None,
        )  # fmt: skip
    try:
        parts = ex.map(task, groups, **common, **kwargs)
    except PartialRuns as stop:  # Ctrl-C: the estimates of the runs done (batch_means)
        return partial_statistics(system, fail, stop, per, mode, int(seed))
    sums = {m: np.concatenate([p[m] for p in parts], axis=0) for m in parts[0]}
    return _statistics(system, fail, sums, per, R, batches, mode, int(seed))


def _link_beliefs(model, link: MarkovChannel, grid: np.ndarray):
    """``(next, symbol)`` when ``model`` is the unknown eavesdropper's on ``link`` (the
    grid's second axis is then the belief), else ``None``."""
    ext = estimation(model) if isinstance(model, MDP) else None
    if ext is None or ext.family != "unknown":
        return None
    params = ext.params
    if params.channel is not link:
        raise InputError("model must be the unknown-eavesdropper model built on this channel")
    B = params.beliefs.next.shape[0]
    if grid.shape[1] != B:
        raise InputError(
            f"policy grid must have {B} beliefs on its second axis (the model's), found "
            f"shape {grid.shape}"
        )
    return params.beliefs.next, eavesdrop_alphabet(link)[1]


def _check_policy(policy, model):
    """A threshold T >= 0, or a transmit-probability grid of the right shape in [0, 1]."""
    if model is not None and (not isinstance(model, MDP) or estimation(model) is None):
        raise InputError(
            "model must be an estimation model (known_model or unknown_model), found "
            f"{validate.describe(model)}"
        )
    if policy is None or isinstance(policy, (str, bytes)):
        raise InputError(
            "policy must be a threshold T (an integer >= 0) or a transmit-probability grid, "
            f"found {validate.describe(policy)}"
        )
    if np.ndim(policy) == 0:
        if isinstance(policy, (bool, np.bool_)) or not float(policy).is_integer():
            raise InputError(
                "policy must be a threshold T (an integer >= 0) or a transmit-probability "
                f"grid, found {validate.describe(policy)}"
            )
        return validate.integer(int(policy), "policy (threshold T)", minimum=0)
    grid = validate.array(policy, "policy grid")
    ext = estimation(model) if isinstance(model, MDP) else None
    if ext is not None and ext.family == "unknown":
        want = (ext.truncation + 1, len(ext.params.beliefs.length))
        shape_text = f"{want} over (n, belief)"
    else:
        n = grid.shape[0] if grid.ndim == 2 else 0
        want = (n, n) if n >= 2 else (-1, -1)
        shape_text = "(N+1, N+1) over (n, n_e) with N >= 1"
    if grid.shape != want:
        raise InputError(f"policy grid must have shape {shape_text}, found shape {grid.shape}")
    if not np.all(np.isfinite(grid)) or np.any(grid < 0) or np.any(grid > 1):
        finite = grid[np.isfinite(grid)]
        found = f"[{finite.min():.3g}, {finite.max():.3g}]" if finite.size else "none finite"
        raise InputError(
            f"policy grid must hold transmit probabilities in [0, 1], found values in {found}"
            + (" and NaN or inf" if finite.size < grid.size else "")
        )
    return grid


def _simulate_blocks(
    group,
    *,
    system,
    channel,
    policy,
    beliefs_next,
    steps,
    runs,
    seed,
    mode,
    batches,
    chunk,
    progress,
):
    """Per-run batch sums of the blocks in ``group`` (module docstring, "Randomness")."""
    streams = BlockStreams(group, runs, block_runs(runs), seed)
    unknown = beliefs_next is not None
    lam, lam_e = channel.reception, channel.eavesdrop
    tr, half = counter_tables(system, steps)
    if isinstance(policy, (int, np.integer)):
        T, grid = int(policy), None
    else:
        T, grid = None, policy
    # the third uniform decides a randomised action; a deterministic policy draws two
    randomised = grid is not None and bool(((grid > 0.0) & (grid < 1.0)).any())
    R = streams.runs
    n = np.zeros(R, dtype=np.int64)
    e = np.zeros(R, dtype=np.int64)
    b = np.zeros(R, dtype=np.int64)
    plant = PlantRuns(system, streams) if mode == "full" else None
    per = steps // batches
    if T is not None and mode == "counters" and runs <= FEW_RUNS:
        return threshold_runs(
            streams.unif, streams.widths, T, channel, per, batches, tr, half, chunk, progress
        )
    if chunk is None:
        chunk = max(1, (1 << 21) // (3 * R))  # at most 16 MB of uniforms per chunk
    sums = {m: np.zeros((R, batches)) for m in PAPER_METRICS}
    acc = {m: np.zeros(R) for m in PAPER_METRICS}  # contiguous per-run sums of the current batch
    bar = None
    if progress:
        from tqdm import tqdm  # a dependency; loaded only for a bar

        bar = tqdm(total=steps, unit="step", unit_scale=True, leave=False, desc="simulate")
    k = done = 0
    try:
        while k < per * batches:
            m_ = min(chunk, per * batches - k)
            U = streams.uniforms(m_, 3 if randomised else 2)
            RD = U[:, 0] < lam
            ED = U[:, 1] < lam_e
            for i in range(m_):
                step = k + i
                if T is not None:
                    nu = n >= T
                else:
                    col = b if unknown else np.minimum(e, grid.shape[1] - 1)
                    p = grid[np.minimum(n, grid.shape[0] - 1), col]
                    nu = U[i, 2] < p if randomised else p > 0.5
                rec = nu & RD[i]
                eav = nu & ED[i]
                info = half_logdet(half, e + 1) * eav
                advance(n, e, rec, eav, plant, tr, acc)
                if unknown:
                    b = beliefs_next[b, nu.astype(np.int64)]
                acc["information"] += info
                acc["transmission_rate"] += nu
                done = end_batch(acc, sums, step, per)
            k += m_
            if bar is not None:
                bar.update(m_)
    except KeyboardInterrupt:  # the batches every run completed (batch_means, "Interrupted")
        raise PartialRuns({m: v[:, :done] for m, v in sums.items()}) from None
    finally:
        if bar is not None:
            bar.close()
    return sums
