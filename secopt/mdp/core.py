r"""Finite MDP in state-action form, and the layout of its states.

After QuantEcon's ``DiscreteDP`` with ``s_indices``: a model has ``S`` states and ``L``
admissible state-action pairs; pair ``l`` is action ``action_of[l]`` in state
``state_of[l]``, with the pairs sorted by state and, within a state, by action (the
vectorised solvers reduce over each state's pairs with ``numpy.ufunc.reduceat``, which
needs that order; it is checked). Actions have names (``"wait"``, ``"transmit"``, power
levels ...), any number per state. Transitions are a sparse row-stochastic ``(L, S)``
matrix ``P`` with ``P[l, s'] = Pr(s' | state_of[l], action_of[l])``. Each metric is a
vector over pairs: the conditional expectation of the per-stage quantity given the state
before the decision and the decision. A weighted objective is the linear combination of
these vectors, so every average-cost solver sees the MDP

.. math:: \min_\pi \lim_K \frac1K \sum_{k=1}^K E^\pi[c(s_k, \nu_k)].

:class:`~secopt.mdp.layout.StateLayout` (re-exported here) owns the state coordinates.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.tolerances import ROW_SUM_ATOL
from secopt.mdp.layout import StateLayout
from secopt.plant.objective import Constraint, Objective

__all__ = ["MDP", "StateLayout", "CounterTail"]


@dataclasses.dataclass(frozen=True, eq=False)
class CounterTail:
    """How a truncated counter continues beyond its truncation level ``N``.

    Used by :func:`secopt.mdp.tails.untruncated` to evaluate a policy on the untruncated
    model (docs/conventions.md, "Untruncated metrics").

    Attributes
    ----------
    counter : str
        Name of the counter (``"n"``, ``"n_e"``).
    N : int
        Its truncation level: the model's states hold ``min(counter, N)``.
    entry : (S,) float array
        Probability that the counter equals ``N - 1`` exactly, given the state.
    survive : (L, S) sparse array
        ``survive[l, s']``: probability of moving to ``s'`` from pair ``l`` with the counter
        incremented (no reset), restricted to the moves that leave it ``>= N``.
    costs : mapping of metric name to ``(kappa, sequence)``
        The metric's cost at a state whose counter is ``c`` is ``kappa[l] * phi(c + 1)`` plus
        a part that does not depend on ``c``; the model charges ``phi(min(c + 1, N))``.
        ``sequence`` gives ``phi`` (:mod:`secopt.plant.sequences`).
    """

    counter: str
    N: int
    entry: np.ndarray
    survive: sp.csr_array
    costs: Mapping[str, tuple]


@dataclasses.dataclass(frozen=True, eq=False)
class MDP:
    """Finite average-cost MDP in state-action form (module docstring).

    Attributes
    ----------
    n_states : int
    state_of, action_of : (L,) int arrays
        State and action of each state-action pair, sorted by state, then action.
    P : (L, S) scipy.sparse.csr_array
        Row-stochastic transition matrix.
    metrics : mapping of str to (L,) float arrays
        Per-pair expectation of each metric (finite).
    start : int
        Initial state.
    boundary : (S,) float array
        Weight of each state on the truncation boundary (``n = N`` or ``n_e = N``; for
        beliefs, the mass on the last component); ``boundary_mass`` is its average.
    layout : StateLayout
        Coordinates of the states.
    actions : tuple of str
        Action names; ``action_of`` indexes into it.
    transmitting : tuple of bool
        Whether each action transmits (for the transmit probability of a policy).
    reset_action : (S,) int array
        In each state, an action that resets the counters with positive probability: a
        policy taking it wherever a solver knows nothing is unichain.
    family : str
        Model family (``"known"``, ``"unknown"``, ...).
    truncation : int or None
        Truncation level ``N`` of the counters (``None`` for an untruncated model).
    params : object
        The builder's parameters (system, channel, covariance chain, ...), a frozen
        dataclass documented by the builder.
    tails : tuple of CounterTail
        How each truncated counter continues beyond ``N`` (empty: the model is exact).
    """

    n_states: int
    state_of: np.ndarray
    action_of: np.ndarray
    P: sp.csr_array
    metrics: Mapping[str, np.ndarray]
    start: int
    boundary: np.ndarray
    layout: StateLayout
    actions: tuple[str, ...]
    transmitting: tuple[bool, ...]
    reset_action: np.ndarray
    family: str
    truncation: int | None
    params: object = None
    tails: tuple = ()

    def __post_init__(self):
        S = validate.integer(self.n_states, "MDP.n_states", minimum=1)
        state_of = np.asarray(self.state_of)
        action_of = np.asarray(self.action_of)
        L = state_of.shape[0]
        if state_of.shape != (L,) or action_of.shape != (L,) or L == 0:
            raise InputError(
                f"MDP.state_of and MDP.action_of must be equal non-empty 1-D arrays, found "
                f"shapes {state_of.shape} and {action_of.shape}"
            )
        A = len(self.actions)
        if len(self.transmitting) != A:
            raise InputError(
                f"MDP.transmitting must have {A} entries, found {len(self.transmitting)}"
            )
        if state_of.min() < 0 or state_of.max() >= S or action_of.min() < 0 or action_of.max() >= A:
            raise InputError(f"MDP pairs must have states in 0..{S - 1} and actions in 0..{A - 1}")
        step = np.diff(state_of)
        if np.any(step < 0) or np.any((step == 0) & (np.diff(action_of) <= 0)):
            raise InputError("MDP pairs must be sorted by state, then strictly by action")
        if np.unique(state_of).size != S:
            raise InputError("MDP: every state needs at least one admissible action")
        if self.P.shape != (L, S):
            raise InputError(f"MDP.P must have shape ({L}, {S}), found {self.P.shape}")
        rows = np.asarray(self.P.sum(axis=1)).ravel()
        if np.max(np.abs(rows - 1.0)) > ROW_SUM_ATOL:
            l = int(np.argmax(np.abs(rows - 1.0)))
            raise InputError(f"MDP.P row {l} sums to {rows[l]!r}, expected 1")
        if self.P.nnz and self.P.data.min() < 0:
            raise InputError("MDP.P must have non-negative entries")
        for name, v in self.metrics.items():
            if np.shape(v) != (L,) or not np.all(np.isfinite(v)):
                raise InputError(f"MDP.metrics[{name!r}] must be a finite array of shape ({L},)")
        if self.layout.n_states != S:
            raise InputError(f"MDP.layout covers {self.layout.n_states} states, the model has {S}")
        if np.shape(self.boundary) != (S,) or np.shape(self.reset_action) != (S,):
            raise InputError(f"MDP.boundary and MDP.reset_action must have shape ({S},)")
        validate.integer(self.start, "MDP.start", minimum=0, maximum=S - 1)
        for tail in self.tails:
            if tail.entry.shape != (S,) or tail.survive.shape != (L, S):
                raise InputError(
                    f"MDP tail {tail.counter!r} must have entry ({S},) and survive ({L}, {S})"
                )
            for name, (kappa, _) in tail.costs.items():
                if name not in self.metrics or np.shape(kappa) != (L,):
                    raise InputError(
                        f"MDP tail {tail.counter!r}: cost {name!r} needs a metric and ({L},) weights"
                    )

    # ---------------------------------------------------------------- sizes
    @property
    def n_pairs(self) -> int:
        return self.state_of.shape[0]

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @cached_property
    def state_starts(self) -> np.ndarray:
        """Index of each state's first pair (pairs are sorted by state)."""
        return np.flatnonzero(np.r_[True, self.state_of[1:] != self.state_of[:-1]])

    @cached_property
    def regular(self) -> bool:
        """Every state admits every action (pairs form an ``(S, A)`` grid)."""
        return self.n_pairs == self.n_states * self.n_actions

    def pair_index(self) -> np.ndarray:
        """``(S, n_actions)`` table of pair indices, ``-1`` where not admissible."""
        idx = -np.ones((self.n_states, self.n_actions), dtype=np.int64)
        idx[self.state_of, self.action_of] = np.arange(self.n_pairs)
        return idx

    # ------------------------------------------------------- pair reductions
    def greedy_pairs(self, q: np.ndarray) -> np.ndarray:
        """Per state, the pair index of the first minimiser of the pair values ``q``."""
        starts = self.state_starts
        best = np.minimum.reduceat(q, starts)
        L = q.size
        cand = np.where(q <= best[self.state_of], np.arange(L), L)
        return np.minimum.reduceat(cand, starts)

    def state_min(self, q: np.ndarray) -> np.ndarray:
        """Per state, ``min`` over its pairs of ``q``."""
        return np.minimum.reduceat(q, self.state_starts)

    def state_max(self, q: np.ndarray) -> np.ndarray:
        """Per state, ``max`` over its pairs of ``q``."""
        return np.maximum.reduceat(q, self.state_starts)

    def cost(self, objective: Objective) -> np.ndarray:
        """Per-pair cost ``Σ_j w_j m_j`` of ``objective``."""
        c = np.zeros(self.n_pairs)
        for name, w in objective.weights.items():
            if name not in self.metrics:
                raise InputError(
                    f"this model has no metric {name!r} (it has {', '.join(self.metrics)})"
                )
            c += w * self.metrics[name]
        return c

    # -------------------------------------------------------------- policies
    def deterministic(self, actions: np.ndarray) -> np.ndarray:
        """``(S, A)`` policy taking ``actions[s]`` in state ``s``."""
        pol = np.zeros((self.n_states, self.n_actions))
        pol[np.arange(self.n_states), np.asarray(actions, dtype=np.int64)] = 1.0
        return pol

    def transmit_probability(self, policy: np.ndarray) -> np.ndarray:
        """Per state (and leading axes), the probability of a transmitting action."""
        mask = np.asarray(self.transmitting, dtype=float)
        return np.asarray(policy, dtype=float) @ mask

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_array:
        """Transition matrix ``(S, S)`` of a stationary ``(S, n_actions)`` policy."""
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

        ``max_a |m(s,a)|`` of each metric the objective weighs and each constrained metric,
        each normalised by its value at the start state; floored at 1. It depends on which
        metrics matter, not on the weights, so the objectives of a trade-off (a beta sweep)
        share one scaling and one compiled LP (:mod:`secopt.solvers.cvxpy_lp`).
        """
        names = [m for m, w in objective.weights.items() if w != 0]
        names += [c.metric for c in constraints if c.metric not in names]
        for m in names:
            if m not in self.metrics:
                raise InputError(
                    f"this model has no metric {m!r} (it has {', '.join(self.metrics)})"
                )
        parts = [np.abs(self.metrics[m]) for m in names]
        mag = np.ones(self.n_states)
        for v in parts:
            per_state = self.state_max(v)
            ref = per_state[self.start]
            if ref <= 0:
                ref = max(
                    float(np.median(per_state[per_state > 0])) if np.any(per_state > 0) else 1.0,
                    1e-300,
                )
            mag = np.maximum(mag, per_state / ref)
        return mag
