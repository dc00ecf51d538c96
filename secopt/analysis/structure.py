r"""Threshold structure of known-eavesdropper policies (theorem ``infinite_horizon_thm``).

Theorem ``infinite_horizon_thm`` (and ``structural_thm_full_CSI(_alt)`` for each stage):
(i) for fixed :math:`n_e` the optimal policy transmits iff :math:`n > T(n_e)`;
(ii) for fixed :math:`n` it transmits iff :math:`n_e < T_e(n)`.
On the ``(N+1) x (N+1)`` grid ``transmit[n, n_e]`` this means each column is
non-decreasing in ``n`` and each row non-increasing in ``n_e``. A randomized entry
(``0 < p < 1``) may sit on the boundary between the regions.

``T(n_e)`` is reported as the largest ``n`` that does not transmit (``-1``: transmits
everywhere; ``N``: never transmits), and ``T_e(n)`` as the smallest ``n_e`` that does not
transmit (``N+1``: transmits everywhere).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["ThresholdReport", "check_thresholds"]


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


def check_thresholds(grid, mask=None, tol: float = 1e-9) -> ThresholdReport:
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


def check_finite_thresholds(result, tol: float = 1e-9) -> list[ThresholdReport]:
    """Per-stage threshold reports of a known-pattern finite-horizon result.

    Stage ``k`` is checked on the states reachable before decision ``k``
    (``n, n_e <= k - 1``), ignoring cells where the two actions are tied (relative
    Q-gap below ``tol``). Theorems ``structural_thm_full_CSI_alt`` (trace objective) and
    ``structural_thm_full_CSI`` (information objective) say every report is ``ok``.
    """
    K = result.horizon
    out = []
    gap = result.extra.get("qgap")
    for k in range(1, K + 1):
        grid = result.stage_grid(k)
        mask = np.zeros_like(grid, dtype=bool)
        mask[:k, :k] = True
        if gap is not None:
            mask &= gap[k - 1].reshape(K + 1, K + 1) > tol
        out.append(check_thresholds(grid, mask))
    return out


def check_finite_belief_thresholds(result, tol: float = 1e-9) -> list[list]:
    """Unknown pattern: per stage, the violations of "transmit iff n above a threshold"
    for each fixed belief (theorem ``fixed_Pi_e_thm_partial_CSI_alt``) on reachable
    states, ignoring ties. Returns one list of ``(n, belief)`` cells per stage.
    """
    K = result.horizon
    B = result.model.info["beliefs"].vectors.shape[0]
    out = []
    for k in range(1, K + 1):
        grid = result.policy[k - 1].reshape(K + 1, B)
        mask = (result.distribution[k - 1] > 0).reshape(K + 1, B)
        gap = result.extra.get("qgap")
        if gap is not None:
            mask &= gap[k - 1].reshape(K + 1, B) > tol
        # compare each reachable cell with the next reachable n of the same belief
        viol = []
        for b in np.flatnonzero(mask.any(axis=0)):
            ns = np.flatnonzero(mask[:, b])
            g = grid[ns, b]
            bad = np.flatnonzero(g[:-1] > g[1:] + tol)
            viol += [(int(ns[i]), int(b)) for i in bad]
        out.append(viol)
    return out
