r"""Backward induction for sends = "measurement" on a Markov link or with power levels.

The arrays (:mod:`secopt.models.measurement`, "Markov links and power levels") are indexed
``[receiver word i, column, o]``: the column is the eavesdropper's word ``j`` (known
pattern) or the symbol history ``h`` (unknown pattern), ``o`` the observed channel state.
Stage ``k`` has words of length :math:`L = k-1`; a word extends to ``i`` (g, received) or
``i + 2^L`` (f, missed), a history by symbol ``s`` to ``h + s Q^L``. Action :math:`\ell`
(0 waits) in observed state :math:`o` has the Q-value

.. math:: c_k(i, \cdot, o, \ell) + \sum_{c} D_{oc} \sum_{r} p_r(\ell, c) \sum_{o'} E_{co'}
   \Big[\sum_{e} p_e(\ell, c)\, J_{k+1}(i \oplus r, j \oplus e, o')
   \ \text{(known)}, \quad J_{k+1}(i \oplus r, h \oplus s(\ell, c), o')\ \text{(unknown)}\Big],

with :math:`D`, :math:`E` the slot and next laws of :mod:`secopt.plant.link` (the known
pattern's terms are the outcome kernels :math:`D\,\mathrm{diag}(p_r p_e)\,E`); the unknown
pattern's eavesdropper costs are expectations over the history's belief. The minimum
over actions breaks ties to the smallest action (waiting first). The forward pass pushes
the start mass (:math:`\bar P^+`, :math:`\bar P^+`, :math:`o_0`) through the decisions
for the stage metrics, and a support through every action for ``reachable`` (the states
some decisions reach, which the structure check compares).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.models.beliefs import eavesdrop_alphabet
from secopt.models.measurement import MeasurementModel

__all__ = ["DPAnswer", "solve_on_link"]


@dataclasses.dataclass(frozen=True)
class DPAnswer:
    """What a measurement DP computes (wrapped as a ``MeasurementResult`` by
    :func:`secopt.models.measurement_dp.solve_measurement`); ``reachable`` is ``None`` on
    the i.i.d. link, where every word pair is reachable."""

    objective: float
    decisions: list
    values: list
    qgap: list
    stage_metrics: dict
    forward_objective: float
    reachable: list | None


def _stage_parts(model: MeasurementModel, k: int) -> dict:
    """Per action: the metric values over the stage-``k`` array ``(rows, cols, M)``."""
    link = model.link
    p = model.parts[k - 1]
    lam, lam_e = link.effective("reception"), link.effective("eavesdrop")  # (A, M)
    if model.eavesdropper == "unknown":
        E = model.beliefs[k - 1]
        eav = {key: E @ p[key] for key in ("trf", "trg", "info")}
    else:
        eav = p
    rows, cols = p["trf"].size, eav["trf"].size
    out = []
    for a in range(link.n_levels + 1):
        m = {
            "estimation_error": (lam[a] * p["trg"][:, None] + (1 - lam[a]) * p["trf"][:, None])[
                :, None, :
            ],
            "eavesdropper_error": (
                lam_e[a] * eav["trg"][:, None] + (1 - lam_e[a]) * eav["trf"][:, None]
            )[None, :, :],
            "information": (lam_e[a] * eav["info"][:, None])[None, :, :],
            "transmission_rate": np.full((1, 1, 1), float(a > 0)),
        }
        if link.has_energy:
            m["energy"] = np.full((1, 1, 1), link.power[a])
        out.append({key: np.broadcast_to(v, (rows, cols, link.n_states)) for key, v in m.items()})
    return out


def _moves(model: MeasurementModel, a: int, h: int, nh: int):
    """``(row block, column block, (M, M) kernel)`` of action ``a``'s moves from stage
    arrays of ``h`` rows and ``nh`` columns: the next state's rows and columns are
    ``slice`` blocks of the next stage's arrays."""
    link = model.link
    g, f = slice(0, h), slice(h, 2 * h)
    if model.eavesdropper == "known":
        if a == 0:
            return [(f, f, link.transition)]
        K = link.outcome_kernels(a)  # (r, e) = (1, 1), (1, 0), (0, 1), (0, 0)
        return [(g, g, K[0]), (g, f, K[1]), (f, g, K[2]), (f, f, K[3])]
    D, E = link.slot_law, link.next_law
    lam = np.vstack([np.zeros(link.n_states), link.reception])[a]
    out = []
    for c in range(link.n_states):
        s = int(model.symbol[a, c])
        col = slice(s * nh, (s + 1) * nh)
        for rows, p_r in ((g, lam[c]), (f, 1.0 - lam[c])):
            kernel = np.outer(D[:, c] * p_r, E[c])
            if kernel.any():
                out.append((rows, col, kernel))
    return out


def solve_on_link(model: MeasurementModel, weights: dict) -> DPAnswer:
    """Backward induction and forward evaluation (module docstring)."""
    link = model.link
    K, M, A = model.horizon, link.n_states, link.n_levels + 1
    # columns grow by the eavesdropper's two words, or by the Q symbols of a history
    Q = 2 if model.eavesdropper == "known" else eavesdrop_alphabet(link)[0].size
    parts = [_stage_parts(model, k) for k in range(1, K + 1)]
    J = None  # the value after stage K is zero
    values, decisions, gaps = [None] * K, [None] * K, [None] * K
    for k in range(K, 0, -1):
        h, nh = 2 ** (k - 1), Q ** (k - 1)
        q = np.empty((A, h, nh, M))
        for a in range(A):
            q[a] = sum(w * parts[k - 1][a][m] for m, w in weights.items())
            for rows, col, kernel in _moves(model, a, h, nh) if J is not None else ():
                q[a] += J[rows, col] @ kernel.T
        act = np.argmin(q, axis=0)
        best = np.take_along_axis(q, act[None], axis=0)[0]
        second = np.sort(q, axis=0)[1] if A > 1 else best
        gaps[k - 1] = np.abs(second - best) / np.maximum(
            np.maximum(np.abs(best), np.abs(second)), 1.0
        )
        values[k - 1], decisions[k - 1] = best, act.astype(np.int8)
        J = best
    stage = {m: np.zeros(K) for m in parts[0][0]}
    d = np.zeros((1, 1, M))
    d[0, 0, link.initial_index] = 1.0
    reach = d > 0
    reachable = []
    for k in range(1, K + 1):
        h, nh = 2 ** (k - 1), Q ** (k - 1)
        act = decisions[k - 1]
        reachable.append(reach)
        masses = [np.where(act == a, d, 0.0) for a in range(A)]
        for a, da in enumerate(masses):
            for m in stage:
                stage[m][k - 1] += float(np.sum(da * parts[k - 1][a][m]))
        if k == K:  # nothing to push beyond the horizon
            break
        d = np.zeros((2 * h, Q * nh, M))
        nr = np.zeros((2 * h, Q * nh, M), dtype=bool)
        for a, da in enumerate(masses):
            for rows, col, kernel in _moves(model, a, h, nh):
                d[rows, col] += da @ kernel
                nr[rows, col] |= (reach.astype(float) @ (kernel > 0)) > 0
        reach = nr
    forward = float(sum(w * stage[m].sum() for m, w in weights.items()))
    return DPAnswer(
        objective=float(values[0][0, 0, link.initial_index]),
        decisions=decisions,
        values=values,
        qgap=gaps,
        stage_metrics=stage,
        forward_objective=forward,
        reachable=reachable,
    )
