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

Full
    Simulates the plant, the sensor's steady-state Kalman filter and both remote
    estimators on real :math:`x_k, y_k`, and measures the squared errors
    :math:`\|x_k - \hat x_{k|k}\|^2` and :math:`\|x_k - \hat x_{e,k|k}\|^2`, whose means are
    ``estimation_error`` and ``eavesdropper_error``. This is the end-to-end check of the
    covariance bookkeeping. Initial conditions follow the paper:
    :math:`x_0 \sim N(0, \bar P)` around estimates at 0.

Randomness
    ``numpy.random.default_rng(seed)``. Uniforms are drawn in fixed chunks, so a seed
    reproduces the run bit for bit.

Confidence intervals (batch means)
    Each run's horizon is cut into ``batches`` equal batches. The mean is that of all
    batch means, and the interval is :math:`\pm 1.96\,s/\sqrt{R B}` (R runs, B batches).
    If one batch holds more than 10% of a metric's total, the tail dominates and the
    interval is meaningless (e.g. :math:`E[\mathrm{tr} P_e] = \infty`). This raises a
    :class:`~secopt.base.errors.HeavyTailWarning` and flags the metric.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from secopt.base.errors import InputError
from secopt.plant.channel import Channel
from secopt.plant.objective import PAPER_METRICS
from secopt.plant.system import System

__all__ = ["SimulationResult", "simulate", "HeavyTailWarning"]

_TABLE = 1200  # counters beyond this have tr f^n = inf in double precision


class HeavyTailWarning(UserWarning):
    """A metric's Monte Carlo interval is dominated by a few batches."""


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """Monte Carlo estimates: ``mean[m]``, ``half_width[m]`` (95%), ``heavy_tail[m]``."""

    mean: dict
    half_width: dict
    heavy_tail: dict
    steps: int
    runs: int
    batches: int
    mode: str
    seed: int


def simulate(
    system: System,
    channel: Channel,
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
) -> SimulationResult:
    """Simulate ``runs`` independent runs of ``steps`` steps.

    Parameters
    ----------
    policy : int or array
        ``T`` for "transmit iff n >= T", or a transmit-probability grid from a solve
        (``(N+1, N+1)`` over ``(n, n_e)`` for the known pattern; ``(N+1, B)`` over
        ``(n, belief)`` with ``model`` for the unknown pattern). Randomized entries are
        followed with their probability.
    mode : ``"counters"`` or ``"full"``
    seed : int
        Required: results are reproducible bit for bit.

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> r = simulate(s, Channel(0.6, 0.6), 0, steps=2000, runs=50, seed=1)
    >>> abs(r.mean["transmission_rate"] - 1.0) < 1e-12
    True
    """
    for name, v, lo in (("steps", steps, 1), ("runs", runs, 1), ("batches", batches, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise InputError(f"{name} must be an integer >= {lo}, found {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be an integer, found {seed!r}")
    if steps < batches:
        raise InputError(f"steps ({steps}) must be at least batches ({batches})")
    if mode not in ("counters", "full"):
        raise InputError(f"mode must be 'counters' or 'full', found {mode!r}")
    unknown = model is not None and model.family == "unknown"
    rng = np.random.default_rng(int(seed))
    lam, lam_e = channel.reception, channel.eavesdrop
    with np.errstate(over="ignore", invalid="ignore"):
        chain = system.chain(_TABLE)
        tr = np.where(np.isfinite(chain.trace), chain.trace, np.inf)
    half = 0.5 * (chain.logdet - chain.logdet[0])
    if isinstance(policy, (int, np.integer)):
        T = int(policy)
        grid = None
    else:
        grid = np.asarray(policy, dtype=float)
        T = None
        if unknown:
            nxt = model.params.beliefs.next
    R = int(runs)
    n = np.zeros(R, dtype=np.int64)
    e = np.zeros(R, dtype=np.int64)
    b = np.zeros(R, dtype=np.int64)
    if mode == "full":
        A, C = system.A, system.C
        nx = system.nx
        Lq = np.linalg.cholesky(system.Q)
        Lr = np.linalg.cholesky(system.R)
        Pp = system.P_prior
        Kg = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + system.R)
        x = rng.standard_normal((R, nx)) @ np.linalg.cholesky(system.P_bar).T
        xs = np.zeros((R, nx))  # sensor x_hat_{k|k}
        xr = np.zeros((R, nx))
        xe = np.zeros((R, nx))
    per = steps // batches
    if chunk is None:
        chunk = max(1, (1 << 21) // (3 * R))  # ~50 MB of uniforms per chunk
    sums = {m: np.zeros((R, batches)) for m in PAPER_METRICS}
    acc = {m: np.zeros(R) for m in PAPER_METRICS}  # contiguous per-run sums of the current batch
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", unit_scale=True, leave=False, desc="simulate")
        except ImportError:  # progress is optional
            bar = None
    k = 0
    while k < per * batches:
        m_ = min(chunk, per * batches - k)
        U = rng.random((m_, 3, R))
        RD = U[:, 0] < lam
        ED = U[:, 1] < lam_e
        for i in range(m_):
            step = k + i
            if T is not None:
                nu = n >= T
            else:
                col = b if unknown else np.minimum(e, grid.shape[1] - 1)
                p = grid[np.minimum(n, grid.shape[0] - 1), col]
                nu = U[i, 2] < p
            rec = nu & RD[i]
            eav = nu & ED[i]
            info = half.take(e + 1, mode="clip") * eav
            n += 1
            n *= ~rec
            e += 1
            e *= ~eav
            if unknown:
                b = nxt[b, nu.astype(np.int64)]
            if mode == "full":
                w = rng.standard_normal((R, nx)) @ Lq.T
                v = rng.standard_normal((R, C.shape[0])) @ Lr.T
                x = x @ A.T + w
                y = x @ C.T + v
                pred = xs @ A.T
                xs = pred + (y - pred @ C.T) @ Kg.T
                xr = np.where(rec[:, None], xs, xr @ A.T)
                xe = np.where(eav[:, None], xs, xe @ A.T)
                acc["estimation_error"] += np.sum((x - xr) ** 2, axis=1)
                acc["eavesdropper_error"] += np.sum((x - xe) ** 2, axis=1)
                # moving frame: shift the state and every estimate by -x_hat^s. All three
                # estimators are equivariant under a common shift (the shift propagates as
                # -A d for everyone), so errors are unchanged and x cannot overflow for
                # unstable A.
                d = xs.copy()
                x -= d
                xs -= d
                xr -= d
                xe -= d
            else:
                acc["estimation_error"] += tr.take(n, mode="clip")
                acc["eavesdropper_error"] += tr.take(e, mode="clip")
            acc["information"] += info
            acc["transmission_rate"] += nu
            if (step + 1) % per == 0:
                j = step // per
                for m in PAPER_METRICS:
                    sums[m][:, j] = acc[m]
                    acc[m][:] = 0.0
        k += m_
        if bar is not None:
            bar.update(m_)
    if bar is not None:
        bar.close()
    mean, hw, heavy = {}, {}, {}
    rho4 = system.spectral_radius**4
    # per-step variance of tr f^n is infinite for every policy when the counter's tail,
    # at best (1 - lambda)^n (transmit always), loses against rho(A)^(4n)
    infinite_var = {
        "estimation_error": (1 - lam) * rho4 >= 1,
        "eavesdropper_error": (1 - lam_e) * rho4 >= 1,
    }
    for m in PAPER_METRICS:
        bm = sums[m] / per
        tot = float(np.sum(sums[m]))
        mean[m] = float(np.mean(bm))
        sd = float(np.std(bm, ddof=1)) if bm.size > 1 else math.inf
        hw[m] = 1.96 * sd / math.sqrt(bm.size)
        share = float(np.max(np.abs(sums[m]))) / abs(tot) if tot else 0.0
        heavy[m] = bool(share > 0.1 or not math.isfinite(mean[m]) or infinite_var.get(m, False))
        if heavy[m]:
            why = (
                "its per-step variance is infinite ((1 - p) rho(A)^4 >= 1)"
                if infinite_var.get(m, False)
                else f"one batch holds {share:.0%} of the total"
            )
            warnings.warn(
                f"{m}: {why}; the tail dominates and the confidence interval is not reliable",
                HeavyTailWarning,
                stacklevel=2,
            )
    return SimulationResult(mean, hw, heavy, per * batches, R, batches, mode, int(seed))
