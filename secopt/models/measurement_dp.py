r"""Exact DP for sends = "measurement" (Section VI) over the covariance-word arrays.

The state before decision :math:`k` is a pair of words of length :math:`k-1` (known
pattern, eq. (28), finite_horizon_problem_full_CSI_tx_meas) or a receiver word and the
decision history (unknown pattern, eq. (29), finite_horizon_problem_partial_CSI_tx_meas);
:mod:`secopt.models.measurement` builds the words, their covariances and stage costs.
Backward induction runs over :math:`2^{k-1} \times 2^{k-1}` arrays; a word ``i`` of length
``L`` extends to ``i`` (g, received) or ``i + 2^L`` (f, not received). Ties go to waiting.
The forward pass pushes the start mass through the optimal decisions and gives the
time-averaged ``metrics`` and ``forward_objective``.

On a Markov link or with power levels (:mod:`secopt.models.measurement`, "Markov links
and power levels") the arrays gain the observed channel state as a last axis and the
decisions are action indices (0 waits, :math:`\ell` transmits at level :math:`\ell`). With
:math:`J_{k+1}` over (receiver word, eavesdropper word or symbol history, :math:`o'`),

.. math:: Q_k(\cdot, o, \ell) = c_k(\cdot, o, \ell) + \sum_{c} D_{oc} \sum_{r, e}
   p_r(\ell, c)\, p_e(\ell, c) \sum_{o'} E_{co'}\, J_{k+1}(\text{extended words}, o'),

where a reception extends the receiver word by g, a miss by f; the eavesdropper's word
likewise (known pattern) or the history by the slot's symbol (unknown pattern, whose
eavesdropper costs are belief expectations). Ties go to the smallest action. The
structure check runs per channel state with "transmits" meaning any level; it compares
the states a forward pass reaches under *some* decisions (``reachable``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping

import numpy as np

from secopt.base import validate
from secopt.mdp.objective import Objective
from secopt.models.measurement import MeasurementModel
from secopt.models.measurement_link import DPAnswer, solve_on_link
from secopt.plant.metrics import PAPER_METRICS
from secopt.solvers.result import Result, SolverInfo
from secopt.solvers.table import ModelKind, register_kind

__all__ = ["MeasurementResult", "solve_measurement"]


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class MeasurementResult(Result):
    """Finite-horizon answer for sends = "measurement" (Section VI).

    ``decisions[k-1]`` is a ``(2^(k-1), 2^(k-1))`` 0/1 array over (receiver word,
    eavesdropper word) for the known pattern and over (receiver word, decision history)
    for the unknown pattern; ``covariances[k-1]`` are the words' matrices.
    """

    horizon: int
    eavesdropper: str
    decisions: list
    values: list
    qgap: list
    covariances: list
    stage_metrics: Mapping[str, np.ndarray]
    forward_objective: float
    #: on a Markov link or with power levels: the link, and per stage the states some
    #: decisions reach (``None`` on the i.i.d. link, where every word pair is reachable)
    link: object = None
    reachable: list | None = None

    def _repr_fields(self) -> str:
        return f", horizon={self.horizon}"


def _stage_costs(model: MeasurementModel, w: dict, k: int) -> list[np.ndarray]:
    """``(c0, c1)`` over the stage-``k`` state grid."""
    p = model.parts[k - 1]
    n = model.covariances[k - 1].shape[0]
    out = []
    for a in (0, 1):
        rec = w.get("estimation_error", 0.0) * p["estimation_error"][a]
        c = np.broadcast_to(rec[:, None], (n, n)).copy()
        eav = (
            w.get("eavesdropper_error", 0.0) * p["eavesdropper_error"][a]
            + w.get("information", 0.0) * p["information"][a]
        )
        if model.eavesdropper == "unknown":
            eav = model.beliefs[k - 1] @ eav  # (history, eaves word) expectation
        c += eav[None, :]
        c += w.get("transmission_rate", 0.0) * a
        out.append(c)
    return out


def solve_measurement(model: MeasurementModel, objective: Objective) -> MeasurementResult:
    """Backward induction and forward evaluation over the word arrays (module docstring).

    Examples
    --------
    >>> from secopt import System, Channel, Objective
    >>> from secopt.models.measurement import measurement_model
    >>> m = measurement_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 4)
    >>> r = solve_measurement(m, Objective.trace_tradeoff(0.7))
    >>> len(r.decisions), r.decisions[3].shape
    (4, (8, 8))
    """
    validate.instance(model, "model", MeasurementModel)
    validate.instance(objective, "objective", Objective)
    t0 = time.perf_counter()
    if model.link is not None:
        return _result(model, solve_on_link(model, objective.weights), time.perf_counter() - t0)
    K = model.horizon
    lam, lam_e = model.channel.reception, model.channel.eavesdrop
    w = objective.weights
    known = model.eavesdropper == "known"
    J = np.zeros((2**K, 2**K))
    values, pols, gaps = [None] * K, [None] * K, [None] * K
    for k in range(K, 0, -1):
        h = 2 ** (k - 1)
        c0, c1 = _stage_costs(model, w, k)
        if known:
            gg, gf, fg, ff = J[:h, :h], J[:h, h:], J[h:, :h], J[h:, h:]
            q0 = c0 + ff
            q1 = (
                c1
                + lam * lam_e * gg
                + lam * (1 - lam_e) * gf
                + (1 - lam) * lam_e * fg
                + (1 - lam) * (1 - lam_e) * ff
            )
        else:
            # J[i', h'] with h' = h + nu 2^L; receiver bit: g (0) with prob lam when nu = 1
            q0 = c0 + J[h:, :h]
            q1 = c1 + lam * J[:h, h:] + (1 - lam) * J[h:, h:]
        act = (q1 < q0).astype(np.int8)
        Jk = np.where(act > 0, q1, q0)
        values[k - 1], pols[k - 1] = Jk, act
        gaps[k - 1] = np.abs(q1 - q0) / np.maximum(np.maximum(np.abs(q0), np.abs(q1)), 1.0)
        J = Jk
    dp_time = time.perf_counter() - t0
    stage = {m: np.zeros(K) for m in PAPER_METRICS}
    d = np.ones((1, 1))
    for k in range(1, K + 1):
        h = 2 ** (k - 1)
        p = model.parts[k - 1]
        act = pols[k - 1]
        for m in ("estimation_error", "eavesdropper_error", "information"):
            v0, v1 = p[m]
            if m == "estimation_error":
                V0, V1 = v0[:, None], v1[:, None]
            elif known:
                V0, V1 = v0[None, :], v1[None, :]
            else:
                E = model.beliefs[k - 1]
                V0, V1 = (E @ v0)[None, :], (E @ v1)[None, :]
            stage[m][k - 1] = float(np.sum(d * ((1 - act) * V0 + act * V1)))
        stage["transmission_rate"][k - 1] = float(np.sum(d * act))
        nd = np.zeros((2 * h, 2 * h))
        if known:
            nd[h:, h:] += d * (1 - act) + d * act * (1 - lam) * (1 - lam_e)
            nd[:h, :h] += d * act * lam * lam_e
            nd[:h, h:] += d * act * lam * (1 - lam_e)
            nd[h:, :h] += d * act * (1 - lam) * lam_e
        else:
            nd[h:, :h] += d * (1 - act)
            nd[:h, h:] += d * act * lam
            nd[h:, h:] += d * act * (1 - lam)
        d = nd
    forward = float(sum(wt * stage[m].sum() for m, wt in w.items()))
    return _result(
        model, DPAnswer(float(values[0][0, 0]), pols, values, gaps, stage, forward, None), dp_time
    )


def _result(model: MeasurementModel, dp: DPAnswer, dp_time: float) -> MeasurementResult:
    """The result of a DP's answer: its metrics are the time averages of its stage metrics."""
    metrics = {m: float(v.mean()) for m, v in dp.stage_metrics.items()}
    return MeasurementResult(
        status="optimal",
        method="dp",
        objective=dp.objective,
        metrics=metrics,
        solver=SolverInfo("dp", "optimal", 0.0, dp_time),
        converged=True,
        iterations=model.horizon,
        horizon=model.horizon,
        eavesdropper=model.eavesdropper,
        decisions=dp.decisions,
        values=dp.values,
        qgap=dp.qgap,
        covariances=model.covariances,
        stage_metrics=dp.stage_metrics,
        forward_objective=dp.forward_objective,
        link=model.link,
        reachable=dp.reachable,
    )


register_kind(
    ModelKind(
        "measurement",
        MeasurementModel,
        "sends = 'measurement' (a finite horizon)",
        solve_measurement,
    )
)
