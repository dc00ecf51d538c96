r"""Batch-means statistics of Monte Carlo runs (:mod:`secopt.analysis.simulate`).

Each run's horizon is cut into ``batches`` equal batches. The mean is that of all batch
means, and the interval is :math:`\pm 1.96\,s/\sqrt{R B}` (R runs, B batches). If one
batch holds more than 10% of a metric's total, or the counter's survival rate times
:math:`\rho(A)^4` reaches 1 (the per-step variance of :math:`\mathrm{tr} f^n(\bar P)` is
infinite for every policy), the tail dominates and the interval is meaningless: a
:class:`HeavyTailWarning` flags the metric.

Interrupted runs
    Ctrl-C during the runs (serial: the executor's own workers stop as their pool does)
    raises :class:`PartialRuns`, a :class:`KeyboardInterrupt` that carries the batch sums
    completed so far: every run's first batches (all runs advance together), or the runs
    done (a threshold with few runs runs them one after the other). The estimates of
    those are returned with ``interrupted = True`` (:func:`partial_statistics`); with fewer
    than two batches or no run done the interrupt stands.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

__all__ = ["HeavyTailWarning", "PartialRuns", "SimulationResult", "partial_statistics"]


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
    #: stopped by Ctrl-C: the estimates cover the ``runs`` x ``steps`` completed
    interrupted: bool = False


class PartialRuns(KeyboardInterrupt):
    """Ctrl-C during the runs, with ``sums`` (``{metric: runs x batches}``) completed so
    far (module docstring, "Interrupted runs")."""

    def __init__(self, sums: dict):
        super().__init__("interrupted")
        self.sums = sums


def partial_statistics(system, fail, stop: PartialRuns, per, mode, seed) -> SimulationResult:
    """The estimates of the runs an interrupt left (module docstring); re-raises the
    interrupt if they are fewer than one run of two batches."""
    first = next(iter(stop.sums.values()))
    R, done = first.shape
    if R < 1 or done < 2:
        raise KeyboardInterrupt from None
    return dataclasses.replace(
        _statistics(system, fail, stop.sums, per, R, done, mode, seed), interrupted=True
    )


def _statistics(system, fail, sums, per, R, batches, mode, seed) -> SimulationResult:
    """Batch means, 95% intervals and heavy-tail flags (module docstring); ``fail`` holds
    the counters' best survival rates (``1 - lambda``, ``1 - lambda_e`` on the i.i.d. link,
    the failure kernels' spectral radii on a Markov link)."""
    mean, hw, heavy = {}, {}, {}
    rho4 = system.spectral_radius**4
    # per-step variance of tr f^n is infinite for every policy when the counter's tail,
    # at best fail^n (transmit always), loses against rho(A)^(4n)
    infinite_var = {
        "estimation_error": fail[0] * rho4 >= 1,
        "eavesdropper_error": fail[1] * rho4 >= 1,
    }
    for m in sums:
        bm = sums[m] / per
        tot = float(np.sum(sums[m]))
        mean[m] = float(np.mean(bm))
        sd = float(np.std(bm, ddof=1)) if bm.size > 1 else math.inf
        hw[m] = 1.96 * sd / math.sqrt(bm.size)
        share = float(np.max(np.abs(sums[m]))) / abs(tot) if tot else 0.0
        heavy[m] = bool(share > 0.1 or not math.isfinite(mean[m]) or infinite_var.get(m, False))
        if heavy[m]:
            why = (
                "its per-step variance is infinite (survival rate x rho(A)^4 >= 1)"
                if infinite_var.get(m, False)
                else f"one batch holds {share:.0%} of the total"
            )
            warnings.warn(
                f"{m}: {why}; the tail dominates and the confidence interval is not reliable",
                HeavyTailWarning,
                stacklevel=2,
            )
    return SimulationResult(mean, hw, heavy, per * batches, R, batches, mode, int(seed))
