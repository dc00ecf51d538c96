r"""Structure checks of optimal policies: thresholds in the counters, Loewner order.

Counter models
--------------
Theorem 5.7 (infinite_horizon_thm), and Theorems 3.3 (structural_thm_full_CSI_alt) and
5.1 (structural_thm_full_CSI) for each stage of a finite horizon:
(i) for fixed :math:`n_e` the optimal policy transmits iff :math:`n > T(n_e)`;
(ii) for fixed :math:`n` it transmits iff :math:`n_e < T_e(n)`.
On the ``(N+1) x (N+1)`` grid ``transmit[n, n_e]`` this means each column is
non-decreasing in ``n`` and each row non-increasing in ``n_e``. A randomized entry
(``0 < p < 1``) may sit on the boundary between the regions.

``T(n_e)`` is reported as the largest ``n`` that does not transmit (``-1``: transmits
everywhere; ``N``: never transmits), and ``T_e(n)`` as the smallest ``n_e`` that does not
transmit (``N+1``: transmits everywhere). For the unknown eavesdropper, Theorem 4.2
(fixed_Pi_e_thm_partial_CSI_alt) says that for each fixed belief the policy transmits iff
``n`` exceeds a threshold (:func:`check_finite_belief_thresholds`, :func:`belief_violations`).

Measurements (Section VI)
-------------------------
:func:`measurement_violations` compares the reachable covariances in the Loewner order: a
violation of Theorem 6.1 (structural_thm_full_CSI_tx_meas) part (i) is a pair
:math:`P_1 \le P_2` with the same :math:`P_e` where :math:`P_1` transmits and :math:`P_2`
does not; (ii) is the mirror image in :math:`P_e`. Tied cells (relative Q-gap at most
``tol``) are skipped everywhere.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base.errors import InputError
from secopt.base.tolerances import TIE_RTOL
from secopt.models.beliefs import eavesdrop_alphabet
from secopt.models.measurement import stage_costs
from secopt.models.measurement_dp import MeasurementResult
from secopt.plant.channel import Channel
from secopt.plant.system import System
from secopt.solvers.result import FiniteResult

__all__ = [
    "ThresholdReport",
    "check_thresholds",
    "check_finite_thresholds",
    "belief_violations",
    "check_finite_belief_thresholds",
    "measurement_violations",
    "final_stage_check",
    "covariance_word",
]


@dataclasses.dataclass(frozen=True)
class ThresholdReport:
    """Thresholds and violations of the two monotonicity properties.

    Attributes
    ----------
    n_threshold : (N+1,) int array
        ``T(n_e)``: transmit iff ``n > T(n_e)`` (largest non-transmitting ``n``).
    ne_threshold : (N+1,) int array
        ``T_e(n)``: transmit iff ``n_e < T_e(n)`` (smallest non-transmitting ``n_e``).
    violations_n : list of (n, n_e)
        Cells where ``transmit[n, n_e] > transmit[n+1, n_e]`` (part (i) fails).
    violations_ne : list of (n, n_e)
        Cells where ``transmit[n, n_e] < transmit[n, n_e+1]`` (part (ii) fails).
    """

    n_threshold: np.ndarray
    ne_threshold: np.ndarray
    violations_n: list
    violations_ne: list

    @property
    def ok(self) -> bool:
        return not self.violations_n and not self.violations_ne


def check_thresholds(grid, mask=None, tol: float = TIE_RTOL) -> ThresholdReport:
    """Check a transmit-probability grid ``grid[n, n_e]`` for threshold structure.

    Parameters
    ----------
    grid : (N+1, N+1) array_like
        Transmit probabilities.
    mask : (N+1, N+1) bool array, optional
        Only pairs of cells both inside ``mask`` are compared (e.g. visited states).

    Examples
    --------
    >>> g = np.array([[0, 0], [1, 0]])
    >>> r = check_thresholds(g)
    >>> r.ok, r.n_threshold.tolist(), r.ne_threshold.tolist()
    (True, [0, 1], [0, 1])
    """
    G = np.asarray(grid, dtype=float)
    M = np.ones_like(G, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    dn = (G[:-1, :] > G[1:, :] + tol) & M[:-1, :] & M[1:, :]
    dne = (G[:, :-1] + tol < G[:, 1:]) & M[:, :-1] & M[:, 1:]
    viol_n = [tuple(int(v) for v in ij) for ij in np.argwhere(dn)]
    viol_ne = [tuple(int(v) for v in ij) for ij in np.argwhere(dne)]
    rows, cols = G.shape
    wait = G < 0.5
    ri, ci = np.arange(rows)[:, None], np.arange(cols)[None, :]
    n_thr = np.where(wait.any(axis=0), np.max(np.where(wait, ri, -1), axis=0), -1)
    ne_thr = np.where(wait.any(axis=1), np.min(np.where(wait, ci, cols), axis=1), cols)
    return ThresholdReport(n_thr.astype(int), ne_thr.astype(int), viol_n, viol_ne)


def check_finite_thresholds(
    result: FiniteResult, tol: float = TIE_RTOL, channel_state: int | None = None
) -> list[ThresholdReport]:
    """Per-stage threshold reports of a known-pattern finite-horizon result.

    Stage ``k`` is checked on the states reachable before decision ``k``
    (``n, n_e <= k - 1``), ignoring cells where the two actions are tied (relative Q-gap
    at most ``tol``). Theorems 3.3 (structural_thm_full_CSI_alt, trace objective) and 5.1
    (structural_thm_full_CSI, information objective) say every report is ``ok``. On a
    Markov link (layout ``(n, n_e, c)``) give the ``channel_state`` whose grid is checked.
    """
    K = result.horizon
    lay = result.model.layout
    if ("c" in lay.names) != (channel_state is not None):
        raise InputError(
            "check_finite_thresholds: channel_state must be given exactly when the layout has "
            f"a channel coordinate (layout {lay.names}, found channel_state={channel_state!r})"
        )
    out = []
    for k in range(1, K + 1):
        grid = result.stage_grid(k)
        gap = lay.grid(result.qgap[k - 1])
        if channel_state is not None:
            grid, gap = grid[..., channel_state], gap[..., channel_state]
        mask = np.zeros_like(grid, dtype=bool)
        mask[:k, :k] = True
        mask &= gap > tol
        out.append(check_thresholds(grid, mask))
    return out


def belief_violations(
    grid: np.ndarray, mask: np.ndarray, tol: float = TIE_RTOL
) -> list[tuple[int, int]]:
    """Cells ``(n, b)`` after which the next cell of column ``b`` inside ``mask`` transmits
    less: violations of "transmit iff ``n`` exceeds a threshold" for each belief ``b``
    (for each ``(b, c)`` on a Markov link's ``(n, belief, c)`` grid: cells ``(n, b, c)``).

    Examples
    --------
    >>> g = np.array([[0, 1], [1, 0], [1, 1]])
    >>> belief_violations(g, np.ones_like(g, dtype=bool))
    [(0, 1)]
    """
    G0 = np.asarray(grid, dtype=float)
    if G0.ndim > 2:  # one column per (belief, channel state)
        flat = belief_violations(
            G0.reshape(G0.shape[0], -1), np.reshape(mask, (G0.shape[0], -1)), tol
        )
        return [(n, *map(int, np.unravel_index(j, G0.shape[1:]))) for n, j in flat]
    G = G0
    M = np.asarray(mask, dtype=bool)
    rows = np.arange(G.shape[0])[:, None]
    idx = np.where(M, rows, -1)
    # previous cell inside the mask, per column (forward fill of the row index)
    prev = np.full_like(idx, -1)
    prev[1:] = np.maximum.accumulate(idx, axis=0)[:-1]
    cols = np.broadcast_to(np.arange(G.shape[1])[None, :], G.shape)
    has = M & (prev >= 0)
    pv = np.where(has, G[np.maximum(prev, 0), cols], 0.0)
    bad = has & (pv > G + tol)
    return sorted((int(prev[i, j]), int(j)) for i, j in np.argwhere(bad))


def check_finite_belief_thresholds(result: FiniteResult, tol: float = TIE_RTOL) -> list[list]:
    """Unknown pattern: per stage, the :func:`belief_violations` on reachable, untied states
    (Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt says there are none)."""
    lay = result.model.layout
    out = []
    for k in range(1, result.horizon + 1):
        grid = result.stage_grid(k)
        mask = (lay.grid(result.distribution[k - 1]) > 0) & (lay.grid(result.qgap[k - 1]) > tol)
        out.append(belief_violations(grid, mask, tol))
    return out


def loewner_leq(X: np.ndarray) -> np.ndarray:
    """``M[a, b] = X[a] <= X[b]`` in the Loewner order (``X[b] - X[a]`` PSD), ``a != b``."""
    D = X[None, :, :, :] - X[:, None, :, :]
    ev = np.linalg.eigvalsh(D)
    scale = 1e-12 * max(1.0, float(np.abs(X).max()))
    M = ev.min(axis=-1) >= -scale
    np.fill_diagonal(M, False)
    return M


#: violating pairs :func:`measurement_violations` lists (the per-stage counts are exact)
MAX_LISTED_PAIRS = 1000


def covariance_word(index: int, k: int) -> str:
    """The maps that make stage ``k``'s covariance number ``index`` from ``P_bar+``, in the
    order applied (bit t of ``index`` is the t-th map: ``g`` 0, ``f`` 1; ``"-"`` at k = 1).

    Examples
    --------
    >>> covariance_word(1, 4), covariance_word(6, 4), covariance_word(0, 1)
    ('fgg', 'gff', '-')
    """
    return "".join("f" if index >> t & 1 else "g" for t in range(k - 1)) or "-"


def measurement_violations(res: MeasurementResult, tol: float = TIE_RTOL) -> dict:
    """Loewner-order violations of the threshold theorems at each stage (module docstring).

    Returns ``{"i": [...], "ii": [...], "pairs": [...], "listed_all": bool}``. ``"i"`` and
    ``"ii"`` count per stage the violating cells: triples (smaller word, larger word,
    shared word) with the two compared words in the Loewner order (part (ii) only for the
    known pattern). ``"pairs"`` lists the violating pairs of compared words, at most
    :data:`MAX_LISTED_PAIRS` (``listed_all`` says whether every pair is there), each as
    ``{"part", "stage", "smaller", "larger", "shared", "shared_count"}``: the words
    (:func:`covariance_word`) and their indices (``*_index``). Part (i) compares receiver
    words: the smaller transmits and the larger waits, at the eavesdropper word (known) or
    decision history (unknown) ``shared``; part (ii) compares eavesdropper words: the
    smaller waits and the larger transmits, at the receiver word ``shared``.
    ``shared_count`` is how many shared words show the violation; over a stage they add
    up to its count.
    """
    out: dict = {"i": [], "ii": [], "pairs": [], "listed_all": True}

    def listed(part, k, counts, small, large, channel=None):
        """List the pairs (a, b) with counts > 0; ``small[a] & large[b]`` marks the shared
        words where the smaller word and the larger one act against the theorem."""
        for a, b in np.argwhere(counts > 0):
            if len(out["pairs"]) >= MAX_LISTED_PAIRS:
                out["listed_all"] = False
                return
            c = int(np.flatnonzero(small[a] & large[b])[0])
            history = part == "i" and res.eavesdropper == "unknown" and res.link is not None
            pair = {
                "part": part,
                "stage": k,
                "smaller": covariance_word(int(a), k),
                "larger": covariance_word(int(b), k),
                "shared": _symbols(c, k, Q) if history else covariance_word(c, k),
                "smaller_index": int(a),
                "larger_index": int(b),
                "shared_index": c,
                "shared_count": int(counts[a, b]),
            }
            if channel is not None:
                pair["channel_state"] = res.link.states[channel]
            out["pairs"].append(pair)

    Q = 2 if res.link is None else eavesdrop_alphabet(res.link)[0].size  # history symbols
    for k in range(1, res.horizon + 1):
        X = res.covariances[k - 1]
        M = loewner_leq(X).astype(float)
        for channel, act, firm, reach in _slices(res, k, tol):
            T = act * firm * reach  # surely transmit
            W = (1 - act) * firm * reach  # surely wait
            # (i): P1 <= P2, same column, P1 transmits and P2 waits
            counts = np.rint(M * (T @ W.T))
            _add(out["i"], k, int(counts.sum()))
            listed("i", k, counts, T > 0, W > 0, channel)
            if res.eavesdropper == "known":
                # (ii): Pe1 <= Pe2, same row, Pe1 waits and Pe2 transmits
                counts = np.rint(M * (W.T @ T))
                _add(out["ii"], k, int(counts.sum()))
                listed("ii", k, counts, W.T > 0, T.T > 0, channel)
    return out


def _add(counts: list, k: int, value: int) -> None:
    """Add ``value`` to stage ``k``'s count (the channel states of a stage add up)."""
    if len(counts) < k:
        counts.append(0)
    counts[k - 1] += value


def _symbols(index: int, k: int, Q: int) -> str:
    """A symbol history of stage ``k`` in base ``Q``, oldest first (``"-"`` at k = 1)."""
    return "".join(str(index // Q**t % Q) for t in range(k - 1)) or "-"


def _slices(res: MeasurementResult, k: int, tol: float):
    """``(channel state or None, transmits, firm, reachable)`` 0/1 arrays over (receiver
    word, column) at stage ``k``: one slice on the i.i.d. link, one per channel state on a
    Markov link or with power levels ("transmits" = any level)."""
    act, gap = res.decisions[k - 1], res.qgap[k - 1]
    if res.link is None:
        reach = np.ones(act.shape)
        if res.eavesdropper == "unknown":
            # reachable (receiver word, history): positions with nu = 0 must carry f
            n = act.shape[0]
            i = np.arange(n)[:, None]
            h = np.arange(n)[None, :]
            reach = (((~h) & (n - 1) & ~i) == 0).astype(float)
        return [(None, act.astype(float), (gap > tol).astype(float), reach)]
    return [
        (
            c,
            (act[..., c] > 0).astype(float),
            (gap[..., c] > tol).astype(float),
            res.reachable[k - 1][..., c].astype(float),
        )
        for c in range(act.shape[-1])
    ]


def final_stage_check(system: System, channel: Channel, beta: float, P1, P2, Pe) -> dict:
    """Final-stage trace costs (the example after Theorem 6.1, structural_thm_full_CSI_tx_meas).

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
