r"""Transmission of measurements (Section VI): finite-horizon DP, both patterns.

The remote estimator and the eavesdropper run Kalman filters on the received
measurements, so the state before decision :math:`k` is the pair of prior covariances
:math:`(P_{k|k-1}, P_{e,k|k-1})`, starting from :math:`\bar P^+`, with
:math:`P_{k+1|k} = g(P_{k|k-1})` on reception and :math:`f(P_{k|k-1})` otherwise (eq.
``remote_estimator_eqns_tx_meas``). After :math:`L` steps each covariance is a composition
:math:`\mathcal F_L^i(\bar P^+)`, indexed as in the paper by the binary digits of :math:`i`
(bit :math:`t` is the :math:`t`-th map applied; :math:`g \to 0`, :math:`f \to 1`).

Metrics per stage (SPEC.md §3, measurement case):

* ``estimation_error`` :math:`\nu\lambda\,\mathrm{tr}\,g(P) + (1-\nu\lambda)\,\mathrm{tr}\,f(P)`,
* ``eavesdropper_error`` likewise with :math:`\lambda_e` and :math:`P_e`,
* ``information`` :math:`\nu\lambda_e\,\tfrac12[\log\det P_e - \log\det(P_e - P_e C^T (C P_e C^T + R)^{-1} C P_e)]`,
* ``transmission_rate`` :math:`\nu`.

Known pattern (eq. ``finite_horizon_problem_full_CSI_tx_meas``)
    DP over all word pairs :math:`(i, j)` of length :math:`k-1` (every pair is
    reachable), vectorised as :math:`2^{k-1} \times 2^{k-1}` arrays; the costs are an outer
    sum of a receiver part and an eavesdropper part.

Unknown pattern (eq. ``finite_horizon_problem_partial_CSI_tx_meas``)
    The state is the receiver's word and the decision history :math:`h`. The belief
    :math:`\Phi_k` over the eavesdropper's words is the product over past steps: bit f
    surely where :math:`\nu = 0`, and g with probability :math:`\lambda_e` where :math:`\nu = 1`.

Structure
    :func:`measurement_violations` compares the reachable covariances in the Loewner
    order: a violation of theorem ``structural_thm_full_CSI_tx_meas``(i) is a pair
    :math:`P_1 \le P_2` with the same :math:`P_e` where :math:`P_1` transmits and
    :math:`P_2` does not; (ii) is the mirror image in :math:`P_e`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from secopt.plant.channel import Channel
from secopt.base.errors import InputError
from secopt.plant.objective import METRICS, Objective
from secopt.plant.system import System

__all__ = [
    "MeasurementResult",
    "solve_measurement",
    "word_covariances",
    "stage_costs",
    "measurement_violations",
    "MAX_MEASUREMENT_HORIZON",
]

#: largest horizon (2^(2(K-1)) word pairs at the last stage)
MAX_MEASUREMENT_HORIZON = 12


def _f(sys_: System, X: np.ndarray) -> np.ndarray:
    return np.einsum("ij,njk,lk->nil", sys_.A, X, sys_.A) + sys_.Q


def _update(sys_: System, X: np.ndarray) -> np.ndarray:
    """Measurement update ``X - X C' (C X C' + R)^-1 C X`` for a stack of matrices."""
    C, R = sys_.C, sys_.R
    CX = np.einsum("ij,njk->nik", C, X)
    S = np.einsum("nij,kj->nik", CX, C) + R
    G = np.linalg.solve(S, CX)  # S^-1 C X
    out = X - np.einsum("nji,njk->nik", CX, G)
    return (out + np.swapaxes(out, 1, 2)) / 2


def _g(sys_: System, X: np.ndarray) -> np.ndarray:
    return _f(sys_, _update(sys_, X))


def word_covariances(system: System, L: int) -> np.ndarray:
    """``F_L^i(P_bar+)`` for ``i = 0..2^L - 1`` (paper's indexing), shape ``(2^L, nx, nx)``."""
    X = system.P_prior[None, :, :].copy()
    for _ in range(L):
        # the step's bit has value 2^t (t-th map applied): new words = [g(old), f(old)]
        X = np.concatenate([_g(system, X), _f(system, X)], axis=0)
    return X


def _logdet(X: np.ndarray) -> np.ndarray:
    return np.linalg.slogdet(X)[1]


def stage_costs(system: System, channel: Channel, X: np.ndarray) -> dict:
    """Per-covariance metric parts ``{metric: (value if wait, value if transmit)}``.

    For a stack ``X`` of prior covariances returns, for each side, the expectations of
    the next prior's trace and the information term, for ``nu = 0`` and ``nu = 1``.
    """
    lam, lam_e = channel.reception, channel.eavesdrop
    trf = np.einsum("nii->n", _f(system, X))
    trg = np.einsum("nii->n", _g(system, X))
    info = 0.5 * (_logdet(X) - _logdet(_update(system, X)))
    return {
        "estimation_error": (trf, lam * trg + (1 - lam) * trf),
        "eavesdropper_error": (trf, lam_e * trg + (1 - lam_e) * trf),
        "information": (np.zeros_like(info), lam_e * info),
    }


@dataclasses.dataclass(frozen=True, eq=False)
class MeasurementResult:
    """Finite-horizon solution of the measurement case.

    ``policy[k-1]`` is a ``(2^(k-1), 2^(k-1))`` 0/1 array over (receiver word, eavesdropper
    word) for the known pattern, and over (receiver word, decision history) for the
    unknown pattern. ``covariances[k-1]`` are the matching words' matrices.
    """

    status: str
    method: str
    objective: float
    metrics: dict
    stage_metrics: dict
    policy: list
    values: list
    qgap: list
    covariances: list
    horizon: int
    eavesdropper: str
    solver_stats: dict
    notes: tuple = ()
    extra: dict = dataclasses.field(default_factory=dict)


def solve_measurement(
    system: System, channel: Channel, objective: Objective, K: int, eavesdropper: str = "known"
) -> MeasurementResult:
    """Exact DP for sends = "measurement" over ``K`` stages (module docstring).

    Examples
    --------
    >>> s = System([[1.2]], [[1.0]], [[1.0]], [[1.0]])
    >>> r = solve_measurement(s, Channel(0.6, 0.6), Objective.trace_tradeoff(0.7), 4)
    >>> len(r.policy), r.policy[3].shape
    (4, (8, 8))
    """
    if isinstance(K, bool) or not isinstance(K, (int, np.integer)) or K < 1:
        raise InputError(f"model.horizon must be an integer >= 1, found {K!r}")
    if K > MAX_MEASUREMENT_HORIZON:
        raise InputError(
            f"model.horizon = {K} with sends = 'measurement' needs 4^(K-1) = {4 ** (K - 1):,} "
            f"covariance pairs at the last stage; the limit is K = {MAX_MEASUREMENT_HORIZON}"
        )
    if eavesdropper not in ("known", "unknown"):
        raise InputError(f"model.eavesdropper must be 'known' or 'unknown', found {eavesdropper!r}")
    t0 = time.perf_counter()
    lam, lam_e = channel.reception, channel.eavesdrop
    w = objective.weights
    covs = [word_covariances(system, k - 1) for k in range(1, K + 1)]
    parts = [stage_costs(system, channel, X) for X in covs]

    def costs(k):
        """(c0, c1) arrays over the stage-k state grid."""
        p = parts[k - 1]
        n = covs[k - 1].shape[0]
        out = []
        for a in (0, 1):
            rec = w.get("estimation_error", 0.0) * p["estimation_error"][a]
            c = np.broadcast_to(rec[:, None], (n, n)).copy()
            if eavesdropper == "known":
                eav = (
                    w.get("eavesdropper_error", 0.0) * p["eavesdropper_error"][a]
                    + w.get("information", 0.0) * p["information"][a]
                )
                c += eav[None, :]
            else:
                E = _belief(k - 1, lam_e)  # (history, eaves word)
                eav = w.get("eavesdropper_error", 0.0) * (E @ p["eavesdropper_error"][a]) + w.get(
                    "information", 0.0
                ) * (E @ p["information"][a])
                c += eav[None, :]
            c += w.get("transmission_rate", 0.0) * a
            out.append(c)
        return out

    J = np.zeros((2**K, 2**K))
    values, pols, gaps = [None] * K, [None] * K, [None] * K
    for k in range(K, 0, -1):
        L = k - 1
        h = 2**L
        c0, c1 = costs(k)
        if eavesdropper == "known":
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
        act = (q1 < q0).astype(float)
        Jk = np.where(act > 0, q1, q0)
        values[k - 1], pols[k - 1] = Jk, act
        gaps[k - 1] = np.abs(q1 - q0) / np.maximum(np.maximum(np.abs(q0), np.abs(q1)), 1.0)
        J = Jk
    dp_time = time.perf_counter() - t0
    # forward pass
    stage = {m: np.zeros(K) for m in METRICS}
    d = np.ones((1, 1))
    for k in range(1, K + 1):
        L = k - 1
        h = 2**L
        p = parts[k - 1]
        act = pols[k - 1]
        for m in ("estimation_error", "eavesdropper_error", "information"):
            v0, v1 = p[m]
            if m == "estimation_error":
                V0, V1 = v0[:, None], v1[:, None]
            elif eavesdropper == "known":
                V0, V1 = v0[None, :], v1[None, :]
            else:
                E = _belief(L, lam_e)
                V0, V1 = (E @ v0)[None, :], (E @ v1)[None, :]
            stage[m][k - 1] = float(np.sum(d * ((1 - act) * V0 + act * V1)))
        stage["transmission_rate"][k - 1] = float(np.sum(d * act))
        nd = np.zeros((2 * h, 2 * h))
        if eavesdropper == "known":
            nd[h:, h:] += d * (1 - act) + d * act * (1 - lam) * (1 - lam_e)
            nd[:h, :h] += d * act * lam * lam_e
            nd[:h, h:] += d * act * lam * (1 - lam_e)
            nd[h:, :h] += d * act * (1 - lam) * lam_e
        else:
            nd[h:, :h] += d * (1 - act)
            nd[:h, h:] += d * act * lam
            nd[h:, h:] += d * act * (1 - lam)
        d = nd
    metrics = {m: float(stage[m].mean()) for m in METRICS}
    value = float(values[0][0, 0])
    forward = float(sum(wt * stage[m].sum() for m, wt in w.items()))
    return MeasurementResult(
        status="optimal",
        method="dp",
        objective=value,
        metrics=metrics,
        stage_metrics=stage,
        policy=pols,
        values=values,
        qgap=gaps,
        covariances=covs,
        horizon=K,
        eavesdropper=eavesdropper,
        solver_stats={
            "name": "dp",
            "status": "optimal",
            "setup_time_s": 0.0,
            "solve_time_s": dp_time,
        },
        extra={"forward_objective": forward},
    )


def _belief(L: int, lam_e: float) -> np.ndarray:
    """``E[h, w]`` = P(eavesdropper word w | decision history h), both of length ``L``."""
    n = 2**L
    h = np.arange(n)[:, None]
    wd = np.arange(n)[None, :]
    E = np.ones((n, n))
    for t in range(L):
        nu = (h >> t) & 1
        bit = (wd >> t) & 1  # 1 = f
        E *= np.where(nu == 0, bit == 1, np.where(bit == 0, lam_e, 1 - lam_e))
    return E


def _loewner_leq(X: np.ndarray) -> np.ndarray:
    """``M[a, b] = X[a] <= X[b]`` in the Loewner order (``X[b] - X[a]`` PSD), ``a != b``."""
    D = X[None, :, :, :] - X[:, None, :, :]
    ev = np.linalg.eigvalsh(D)
    scale = 1e-12 * max(1.0, float(np.abs(X).max()))
    M = ev.min(axis=-1) >= -scale
    np.fill_diagonal(M, False)
    return M


def measurement_violations(res: MeasurementResult, tol: float = 1e-9) -> dict:
    """Loewner-order violations of the threshold theorems at each stage.

    Returns ``{"i": [...], "ii": [...], "pairs": [...]}``: a count per stage (part (ii)
    only for the known pattern) and the first violations as ``(part, k, smaller word,
    larger word, other index)``. Cells whose two actions are tied (relative gap
    ``<= tol``) are skipped.
    """
    out = {"i": [], "ii": [], "pairs": []}
    for k in range(1, res.horizon + 1):
        X = res.covariances[k - 1]
        act = res.policy[k - 1]
        firm = res.qgap[k - 1] > tol
        T = act * firm  # surely transmit
        W = (1 - act) * firm  # surely wait
        M = _loewner_leq(X).astype(float)
        if res.eavesdropper == "unknown":
            # reachable (receiver word, history): positions with nu = 0 must carry f
            n = X.shape[0]
            i = np.arange(n)[:, None]
            h = np.arange(n)[None, :]
            reach = ((~h) & (n - 1) & ~i) == 0
            T, W = T * reach, W * reach
        # (i): P1 <= P2, same column, P1 transmits and P2 waits
        out["i"].append(int(np.sum(M * (T @ W.T))))
        if out["i"][-1] and len(out["pairs"]) < 50:
            for a, b in np.argwhere(M * (T @ W.T) > 0)[:10]:
                col = int(np.flatnonzero((T[a] > 0) & (W[b] > 0))[0])
                out["pairs"].append(("i", k, int(a), int(b), col))
        if res.eavesdropper == "known":
            # (ii): Pe1 <= Pe2, same row, Pe1 waits and Pe2 transmits
            out["ii"].append(int(np.sum(M * (W.T @ T))))
            if out["ii"][-1] and len(out["pairs"]) < 50:
                for a, b in np.argwhere(M * (W.T @ T) > 0)[:10]:
                    row = int(np.flatnonzero((W[:, a] > 0) & (T[:, b] > 0))[0])
                    out["pairs"].append(("ii", k, int(a), int(b), row))
    return out


def final_stage_check(system: System, channel: Channel, beta: float, P1, P2, Pe) -> dict:
    """Final-stage trace costs (the example after theorem ``structural_thm_full_CSI_tx_meas``).

    Returns the costs ``beta tr P+ - (1 - beta) tr Pe+`` for ``nu = 0, 1`` at ``(P1, Pe)`` and
    ``(P2, Pe)``, whether ``P1 <= P2`` in the Loewner order, and whether the pair violates
    part (i) (``P1`` transmits, the larger ``P2`` waits).
    """
    X = np.stack([np.asarray(P1, float), np.asarray(P2, float)])
    Xe = np.stack([np.asarray(Pe, float)] * 2)
    pr, pe = stage_costs(system, channel, X), stage_costs(system, channel, Xe)
    cost = np.array(
        [
            [
                beta * pr["estimation_error"][a][i] - (1 - beta) * pe["eavesdropper_error"][a][i]
                for a in (0, 1)
            ]
            for i in (0, 1)
        ]
    )
    leq = bool(np.linalg.eigvalsh(X[1] - X[0]).min() >= 0)
    t1, t2 = cost[0, 1] < cost[0, 0], cost[1, 1] < cost[1, 0]
    return {"costs": cost, "P1_leq_P2": leq, "violates_i": bool(leq and t1 and not t2)}
