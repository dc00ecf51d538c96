r"""Finite MDP in state-action form (after QuantEcon's ``DiscreteDP`` with ``s_indices``).

A model has ``S`` states and ``L`` admissible state-action pairs; pair ``l`` is action
``action_of[l]`` in state ``state_of[l]``. Transitions are a sparse row-stochastic
``(L, S)`` matrix ``P`` with ``P[l, s'] = Pr(s' | state_of[l], action_of[l])``. Each metric
of SPEC.md §3 is a vector over pairs: the conditional expectation of the per-stage
quantity given the state before the decision and the decision. A weighted objective
is the linear combination of these vectors, so every average-cost solver sees the MDP

.. math:: \min_\pi \lim_K \frac1K \sum_{k=1}^K E^\pi[c(s_k, \nu_k)].

The model also records which states lie on the truncation boundary (``boundary``) and a
positive per-state magnitude used to scale solvers (see :mod:`secopt.scaling`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp

from secopt.base.errors import InputError
from secopt.plant.objective import METRICS, Constraint, Objective

__all__ = ["MDP"]


@dataclasses.dataclass(frozen=True, eq=False)
class MDP:
    """Finite average-cost MDP in state-action form.

    Attributes
    ----------
    n_states : int
    state_of, action_of : (L,) int arrays
        State and action of each state-action pair, sorted by state.
    P : (L, S) scipy.sparse.csr_array
        Row-stochastic transition matrix.
    metrics : dict of str to (L,) float arrays
        Per-pair expectation of each metric of :data:`secopt.plant.objective.METRICS`.
    start : int
        Initial state (``(0, 0)`` for the counter models).
    boundary : (S,) bool or float array
        Weight of each state on the truncation boundary (``n = N`` or ``n_e = N``; for
        beliefs, the mass on the last component); ``boundary_mass`` is its average.
    kind : str
        ``"known"`` or ``"unknown"`` (eavesdropper information pattern).
    info : dict
        Model-specific data (``N``, the system, the channel, the state grid).
    """

    n_states: int
    state_of: np.ndarray
    action_of: np.ndarray
    P: sp.csr_array
    metrics: Mapping[str, np.ndarray]
    start: int
    boundary: np.ndarray
    kind: str
    info: Mapping

    def __post_init__(self):
        L = self.state_of.shape[0]
        if self.P.shape != (L, self.n_states):
            raise InputError(f"MDP.P must have shape ({L}, {self.n_states}), found {self.P.shape}")
        rows = np.asarray(self.P.sum(axis=1)).ravel()
        if np.max(np.abs(rows - 1.0)) > 1e-12:
            l = int(np.argmax(np.abs(rows - 1.0)))
            raise InputError(f"MDP.P row {l} sums to {rows[l]!r}, expected 1")
        if self.P.nnz and self.P.data.min() < 0:
            raise InputError("MDP.P must have non-negative entries")
        for m in METRICS:
            if m not in self.metrics or self.metrics[m].shape != (L,):
                raise InputError(f"MDP.metrics[{m!r}] must be an array of shape ({L},)")

    @property
    def n_pairs(self) -> int:
        return self.state_of.shape[0]

    @property
    def n_actions(self) -> int:
        return int(self.action_of.max()) + 1

    def pair_index(self) -> np.ndarray:
        """``(S, n_actions)`` table of pair indices, ``-1`` where not admissible."""
        idx = -np.ones((self.n_states, self.n_actions), dtype=np.int64)
        idx[self.state_of, self.action_of] = np.arange(self.n_pairs)
        return idx

    @property
    def state_starts(self) -> np.ndarray:
        """Index of each state's first pair (pairs are sorted by state)."""
        return np.flatnonzero(np.r_[True, self.state_of[1:] != self.state_of[:-1]])

    def greedy_pairs(self, q: np.ndarray) -> np.ndarray:
        """Per state, the pair index of the first minimiser of the pair values ``q``."""
        starts = self.state_starts
        best = np.minimum.reduceat(q, starts)
        L = q.size
        cand = np.where(q <= best[self.state_of], np.arange(L), L)
        return np.minimum.reduceat(cand, starts)

    def cost(self, objective: Objective) -> np.ndarray:
        """Per-pair cost ``Σ_j w_j m_j`` of ``objective``."""
        c = np.zeros(self.n_pairs)
        for name, w in objective.weights.items():
            c += w * self.metrics[name]
        return c

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_array:
        """Transition matrix ``(S, S)`` of a stationary policy.

        ``policy`` is ``(S, n_actions)`` action probabilities (rows sum to one).
        """
        weights = policy[self.state_of, self.action_of]
        W = sp.csr_array(
            (weights, (self.state_of, np.arange(self.n_pairs))),
            shape=(self.n_states, self.n_pairs),
        )
        return sp.csr_array(W @ self.P)

    def policy_average(self, policy: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Per-state average ``Σ_a π(a|s) values[pair(s, a)]``."""
        weights = policy[self.state_of, self.action_of] * values
        return np.bincount(self.state_of, weights=weights, minlength=self.n_states)

    def magnitude(
        self, objective: Objective, constraints: tuple[Constraint, ...] = ()
    ) -> np.ndarray:
        """Per-state magnitude of the costs that matter, ``>= 1`` (for scaling).

        ``max_a |c(s,a)|`` of the objective plus each constrained metric, each
        normalised by its value at the start state; floored at 1.
        """
        parts = [np.abs(self.cost(objective))]
        parts += [np.abs(self.metrics[c.metric]) for c in constraints]
        mag = np.ones(self.n_states)
        starts = self.state_starts
        for v in parts:
            per_state = np.maximum.reduceat(v, starts)  # pairs are sorted by state
            ref = per_state[self.start]
            if ref <= 0:
                ref = max(
                    float(np.median(per_state[per_state > 0])) if np.any(per_state > 0) else 1.0,
                    1e-300,
                )
            mag = np.maximum(mag, per_state / ref)
        return mag
