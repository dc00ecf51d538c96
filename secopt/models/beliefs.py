r"""Reachable beliefs of the unknown eavesdropper's counter (:mod:`secopt.models.unknown`,
"Reachable beliefs"), enumerated by their decision histories.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base import validate

__all__ = ["BeliefSet", "belief_set"]


@dataclasses.dataclass(frozen=True, eq=False)
class BeliefSet:
    """Reachable beliefs under :math:`\\Phi^N` from :math:`e_0`.

    Attributes
    ----------
    vectors : (B, N+1) ndarray
        Belief vectors (rows sum to one).
    length : (B,) int
        History length ``L`` (``N`` for all histories of length ``>= N``).
    bits : (B,) int
        The last ``min(L, N)`` decisions, most recent in the lowest bit.
    next : (B, 2) int
        ``next[b, nu]`` = index of ``Phi^N(b, nu)``.
    """

    vectors: np.ndarray
    length: np.ndarray
    bits: np.ndarray
    next: np.ndarray
    lam_e: float

    @property
    def N(self) -> int:
        return self.vectors.shape[1] - 1

    def history(self, b: int) -> str:
        """Decision history of belief ``b``, oldest first (``"..."`` marks older ones)."""
        L = int(self.length[b])
        s = format(int(self.bits[b]), f"0{L}b") if L else ""
        return ("..." if L == self.N else "") + s

    def label(self, b: int) -> str:
        """``"1177 [history ...0110]"``: the belief's index and decision history."""
        return f"{int(b)} [history {self.history(b) or 'empty'}]"


def belief_set(N: int, lam_e: float) -> BeliefSet:
    """Enumerate the ``2^(N+1) - 1`` beliefs reachable from ``e_0`` (module docstring).

    Examples
    --------
    >>> bs = belief_set(3, 0.6)
    >>> bs.vectors.shape, bool(np.allclose(bs.vectors.sum(axis=1), 1))
    ((15, 4), True)
    """
    N = validate.integer(N, "model.truncation", minimum=1)
    lam_e = validate.probability(lam_e, "lam_e")
    # index layout: histories of length L < N occupy offset(L) .. offset(L) + 2^L - 1,
    # with offset(L) = 2^L - 1; the 2^N windows of length N follow.
    lengths = np.concatenate([np.full(2**L, L) for L in range(N + 1)])
    bits = np.concatenate([np.arange(2**L) for L in range(N + 1)])
    B = lengths.size
    # next index for nu in {0, 1}
    L1 = np.minimum(lengths + 1, N)
    nxt = np.empty((B, 2), dtype=np.int64)
    for nu in (0, 1):
        b1 = ((bits << 1) | nu) & ((1 << L1) - 1)
        nxt[:, nu] = (2**L1 - 1) + b1
    # vectors by replaying the (up to N) decisions from the start of the window
    V = np.zeros((B, N + 1))
    V[:, 0] = 1.0
    for step in range(N):
        active = lengths > step
        nu = (bits >> (lengths - 1 - step)) & 1  # decision number `step` (oldest first)
        shifted = np.zeros_like(V)
        shifted[:, 1:] = V[:, :-1]
        shifted[:, N] += V[:, N]
        upd = np.where(nu[:, None] == 1, (1 - lam_e) * shifted, shifted)
        upd[:, 0] += np.where(nu == 1, lam_e, 0.0)
        V = np.where(active[:, None], upd, V)
    for a in (V, lengths, bits, nxt):
        a.setflags(write=False)
    return BeliefSet(V, lengths, bits, nxt, float(lam_e))
