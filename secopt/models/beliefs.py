r"""Reachable beliefs of the unknown eavesdropper's counter (:mod:`secopt.models.unknown`,
"Reachable beliefs"): the alphabet of eavesdrop probabilities a slot can have, and the
beliefs :math:`\Phi^N` reaches from :math:`e_0`, enumerated by their symbol histories.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel

__all__ = ["BeliefSet", "belief_set", "eavesdrop_alphabet"]


def eavesdrop_alphabet(channel: Channel | MarkovChannel) -> tuple[np.ndarray, np.ndarray]:
    r"""The belief updates' alphabet and each (action, slot channel state)'s symbol.

    Returns ``(alphabet, symbol)``: ``alphabet[0] = 0`` (no transmission), then the distinct
    eavesdrop probabilities of a transmission in increasing order; ``symbol[l, c]`` is the
    index of :math:`\lambda_e(l, c)` (``symbol[0] = 0``).

    Examples
    --------
    >>> a, sym = eavesdrop_alphabet(MarkovChannel([[0.9, 0.1], [0.3, 0.7]], 0.9, [0.5, 0.1]))
    >>> a.tolist(), sym.tolist()
    ([0.0, 0.1, 0.5], [[0, 0], [2, 1]])
    """
    link = MarkovChannel.iid(channel) if isinstance(channel, Channel) else channel
    values, inverse = np.unique(link.eavesdrop, return_inverse=True)
    symbol = np.vstack(
        [np.zeros(link.n_states, np.int64), 1 + inverse.reshape(link.eavesdrop.shape)]
    )
    return np.concatenate([[0.0], values]), symbol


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
        The last ``min(L, N)`` symbols in base ``Q``, most recent in the lowest digit
        (bits on the i.i.d. link, where the symbols are the decisions).
    next : (B, Q) int
        ``next[b, k]`` = index of ``Phi^N_{alphabet[k]}(b)``.
    alphabet : (Q,) ndarray
        The eavesdrop probability of each symbol (:func:`eavesdrop_alphabet`).
    """

    vectors: np.ndarray
    length: np.ndarray
    bits: np.ndarray
    next: np.ndarray
    alphabet: np.ndarray

    @property
    def N(self) -> int:
        return self.vectors.shape[1] - 1

    @property
    def lam_e(self) -> float:
        """The eavesdrop probability of a transmission on a two-symbol (i.i.d.) alphabet."""
        if self.alphabet.size != 2:
            raise InputError(f"lam_e needs a two-symbol alphabet, found {self.alphabet.size}")
        return float(self.alphabet[1])

    def history(self, b: int) -> str:
        """Symbol history of belief ``b``, oldest first (``"..."`` marks older ones; the
        decisions ``0``/``1`` on the i.i.d. link, digits separated by ``.`` beyond 10 symbols)."""
        L, code, Q = int(self.length[b]), int(self.bits[b]), self.alphabet.size
        digits = [(code // Q**i) % Q for i in range(L - 1, -1, -1)]
        s = ("" if Q <= 10 else ".").join(str(d) for d in digits)
        return ("..." if L == self.N else "") + s

    def label(self, b: int) -> str:
        """``"1177 [history ...0110]"``: the belief's index and decision history."""
        return f"{int(b)} [history {self.history(b) or 'empty'}]"

    def window_in(self, shorter: BeliefSet) -> np.ndarray:
        """For every belief, the index in ``shorter`` (a truncation :math:`N_c \\le N` over
        the same alphabet) of the belief that the last :math:`\\min(L, N_c)` symbols give.

        The map commutes with the updates, ``shorter.next[w[b], k] == w[next[b, k]]`` (the
        last :math:`N_c` symbols of a history followed by ``k`` are those of the window
        followed by ``k``), and the two vectors agree on indices below :math:`N_c`, where
        ``shorter`` holds the rest of the mass.

        Examples
        --------
        >>> long, short = belief_set(3, 0.6), belief_set(2, 0.6)
        >>> w = long.window_in(short)
        >>> long.history(14), short.history(int(w[14]))
        ('...111', '...11')
        """
        if not np.array_equal(shorter.alphabet, self.alphabet) or shorter.N > self.N:
            raise InputError(
                f"shorter must have the alphabet {self.alphabet.tolist()} and a truncation "
                f"of at most {self.N}, found {shorter.alphabet.tolist()} at {shorter.N}"
            )
        Q, Nc = self.alphabet.size, shorter.N
        L = np.minimum(self.length, Nc)
        return _offsets(Nc, Q)[L] + self.bits % Q**L


def belief_set(N: int, alphabet) -> BeliefSet:
    """Enumerate the beliefs reachable from ``e_0`` (module docstring, "Reachable beliefs").

    ``alphabet`` is the eavesdrop probability of each symbol, ``0`` first; a number
    ``lam_e`` stands for the i.i.d. link's ``(0, lam_e)``.

    Examples
    --------
    >>> bs = belief_set(3, 0.6)
    >>> bs.vectors.shape, bool(np.allclose(bs.vectors.sum(axis=1), 1))
    ((15, 4), True)
    >>> belief_set(3, [0.0, 0.1, 0.5]).vectors.shape    # (3^4 - 1) / 2 beliefs
    (40, 4)
    """
    N = validate.integer(N, "model.truncation", minimum=1)
    if np.ndim(alphabet) == 0:
        alphabet = (0.0, validate.probability(alphabet, "lam_e"))
    q = np.array(
        [
            validate.probability(v, f"alphabet[{i}]", open_interval=False)
            for i, v in enumerate(alphabet)
        ]
    )
    if q.size == 0 or q[0] != 0.0:
        raise InputError(f"alphabet must start with 0 (no transmission), found {q.tolist()}")
    Q = q.size
    offset = _offsets(N, Q)
    lengths = np.concatenate([np.full(Q**L, L) for L in range(N + 1)])
    bits = np.concatenate([np.arange(Q**L) for L in range(N + 1)])
    B = lengths.size
    L1 = np.minimum(lengths + 1, N)
    nxt = np.empty((B, Q), dtype=np.int64)
    for k in range(Q):
        nxt[:, k] = offset[L1] + (bits * Q + k) % (Q**L1)
    # vectors by replaying the (up to N) symbols from the start of the window
    V = np.zeros((B, N + 1))
    V[:, 0] = 1.0
    for step in range(N):
        active = lengths > step
        digit = (bits // Q ** np.maximum(lengths - 1 - step, 0)) % Q  # symbol `step`, oldest first
        qk = q[digit]
        shifted = np.zeros_like(V)
        shifted[:, 1:] = V[:, :-1]
        shifted[:, N] += V[:, N]
        upd = np.where(qk[:, None] > 0, (1 - qk[:, None]) * shifted, shifted)
        upd[:, 0] += qk
        V = np.where(active[:, None], upd, V)
    for a in (V, lengths, bits, nxt, q):
        a.setflags(write=False)
    return BeliefSet(V, lengths, bits, nxt, q)


def _offsets(N: int, Q: int) -> np.ndarray:
    """Index layout of :func:`belief_set`: histories of length ``L < N`` occupy
    ``offset[L] .. offset[L] + Q^L - 1``, ``offset[L] = sum_{j<L} Q^j``; the ``Q^N``
    windows of length ``N`` follow."""
    return np.concatenate([[0], np.cumsum([Q**L for L in range(N + 1)])])
