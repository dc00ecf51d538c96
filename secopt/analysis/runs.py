r"""What every Monte Carlo simulation shares: the random streams of its blocks of runs and
the plant with its Kalman filter (mode ``"full"``).

Streams (:mod:`secopt.analysis.simulate`, "Randomness")
    Block ``b`` of ``block_size`` runs draws from the children of
    ``numpy.random.SeedSequence(seed).spawn(number of blocks)[b]``: one stream for the
    uniforms, one for the plant noise, each drawn in step order.

Plant (mode ``"full"``)
    :math:`x_{k+1} = A x_k + w_k`, :math:`y_k = C x_k + v_k`, the sensor's steady-state
    filter :math:`\hat x^s_{k|k} = A\hat x^s + K(y_k - C A \hat x^s)` with
    :math:`K = P^- C^T (C P^- C^T + R)^{-1}`, and the remote estimators, which take
    :math:`\hat x^s_{k|k}` on a reception (an overheard transmission) and predict
    :math:`A \hat x` otherwise. The squared errors :math:`\|x_k - \hat x_{k|k}\|^2` and
    :math:`\|x_k - \hat x_{e,k|k}\|^2` are the per-step ``estimation_error`` and
    ``eavesdropper_error``. :math:`x_0 \sim N(0, \bar P)` around estimates at 0 (the paper).
    All states are kept in the frame of the sensor's estimate: the three estimators are
    equivariant under a common shift, so the errors are unchanged and :math:`x` cannot
    overflow for an unstable :math:`A`.
"""

from __future__ import annotations

import numpy as np

from secopt.plant.system import System

__all__ = ["BlockStreams", "PlantRuns", "advance", "end_batch"]


class BlockStreams:
    """The uniform and normal streams of the blocks ``group`` of ``runs`` runs."""

    def __init__(self, group, runs: int, block_size: int, seed: int):
        n_blocks = -(-runs // block_size)
        children = np.random.SeedSequence(seed).spawn(n_blocks)
        self.widths = [min(block_size, runs - b * block_size) for b in group]
        streams = [children[b].spawn(2) for b in group]
        self.unif = [np.random.default_rng(s[0]) for s in streams]
        self.noise = [np.random.default_rng(s[1]) for s in streams]
        self.runs = int(sum(self.widths))

    def uniforms(self, steps: int, k: int) -> np.ndarray:
        """``(steps, k, runs)`` uniforms, each block's from its own stream in step order."""
        U = np.empty((steps, k, self.runs))
        lo = 0
        for g, w in zip(self.unif, self.widths, strict=True):
            U[:, :, lo : lo + w] = g.random((steps, k, w))
            lo += w
        return U

    def normals(self, dim: int) -> np.ndarray:
        """``(runs, dim)`` standard normals from the noise streams."""
        return np.concatenate(
            [g.standard_normal((w, dim)) for g, w in zip(self.noise, self.widths, strict=True)]
        )


class PlantRuns:
    """The plant, the sensor's filter and both remote estimators of every run (module
    docstring); :meth:`step` advances them one step."""

    def __init__(self, system: System, streams: BlockStreams):
        self.system, self.streams = system, streams
        C = system.C
        self.Lq = np.linalg.cholesky(system.Q)
        self.Lr = np.linalg.cholesky(system.R)
        Pp = system.P_prior
        self.K = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + system.R)
        R, nx = streams.runs, system.nx
        self.x = streams.normals(nx) @ np.linalg.cholesky(system.P_bar).T
        self.xs = np.zeros((R, nx))  # the sensor's x_hat_{k|k}
        self.xr = np.zeros((R, nx))
        self.xe = np.zeros((R, nx))

    def step(self, received: np.ndarray, overheard: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step with the given reception masks: the squared errors of both estimates."""
        A, C = self.system.A, self.system.C
        self.x = self.x @ A.T + self.streams.normals(self.system.nx) @ self.Lq.T
        y = self.x @ C.T + self.streams.normals(C.shape[0]) @ self.Lr.T
        pred = self.xs @ A.T
        self.xs = pred + (y - pred @ C.T) @ self.K.T
        self.xr = np.where(received[:, None], self.xs, self.xr @ A.T)
        self.xe = np.where(overheard[:, None], self.xs, self.xe @ A.T)
        err_r = np.sum((self.x - self.xr) ** 2, axis=1)
        err_e = np.sum((self.x - self.xe) ** 2, axis=1)
        d = self.xs.copy()  # the moving frame (module docstring)
        self.x, self.xs, self.xr, self.xe = self.x - d, self.xs - d, self.xr - d, self.xe - d
        return err_r, err_e


def advance(n, e, received, overheard, plant: PlantRuns | None, trace, acc: dict) -> None:
    """One step of every run, in place: the post-decision counters (0 on a reception, an
    overheard transmission; +1 otherwise) and the step's two errors added to ``acc``: the
    plant's squared errors in mode ``"full"``, else ``tr f^n(P̄)`` and ``tr f^{n_e}(P̄)``
    from the ``trace`` table."""
    n += 1
    n *= ~received
    e += 1
    e *= ~overheard
    if plant is not None:
        err_r, err_e = plant.step(received, overheard)
        acc["estimation_error"] += err_r
        acc["eavesdropper_error"] += err_e
    else:
        acc["estimation_error"] += trace.take(n, mode="clip")
        acc["eavesdropper_error"] += trace.take(e, mode="clip")


def end_batch(acc: dict, sums: dict, step: int, per: int) -> int:
    """The batches completed after ``step`` (0-based, batches of ``per`` steps); where a
    batch ends at ``step``, its per-run sums ``acc`` move to its column of ``sums`` and
    are zeroed."""
    if (step + 1) % per:
        return step // per
    for name, total in acc.items():
        sums[name][:, step // per] = total
        total[:] = 0.0
    return step // per + 1
