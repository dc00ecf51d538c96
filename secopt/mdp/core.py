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
from secopt.base.tolerances import UNIT_ROUNDOFF
from secopt.mdp import adapters, arrays
from secopt.mdp.arrays import SMALLEST_PROBABILITY
from secopt.mdp.dense import DENSE_MAX_STATES, dense_policy_rows
from secopt.mdp.layout import StateLayout, plain_layout
from secopt.mdp.linalg import policy_rows
from secopt.mdp.objective import Constraint, Objective

__all__ = ["MDP", "StateLayout", "SMALLEST_PROBABILITY"]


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
        Initial state (with ``initial``: the likeliest initial state, the solvers'
        reference state).
    actions : tuple of str
        Action names; ``action_of`` indexes into it.
    layout : StateLayout, optional
        Coordinates of the states (default: one coordinate ``"state"``).
    labels : mapping of str to (S,) bool arrays, optional
        Named sets of states (Storm's and PRISM's labels: ``"goal"``, ``"finished"``),
        e.g. the target of ``solve(..., until="goal")``.
    extensions : tuple
        A domain's typed additions, each finishing the results solved on the model
        (:mod:`secopt.solvers.finish`; empty: the core's answer is the answer); an
        extension may also carry hints for the solvers (:meth:`hint`).
    initial : (S,) float array, optional
        Initial distribution when the start is not one state (then ``start`` is its
        likeliest state). :attr:`start_distribution` is always the distribution.
    """

    n_states: int
    state_of: np.ndarray
    action_of: np.ndarray
    P: sp.csr_array
    metrics: Mapping[str, np.ndarray]
    start: int
    actions: tuple[str, ...]
    layout: StateLayout | None = None
    initial: np.ndarray | None = None
    extensions: tuple = ()
    labels: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    #: ``P``'s rows as a dense array (``P`` given as ``None``), checked with the pairs and
    #: the metrics by :func:`secopt.mdp.arrays.from_arrays`; a small model keeps them
    #: (:attr:`_P_dense`) and builds its CSR ``P`` on first use (:meth:`__getattr__`)
    _dense: dataclasses.InitVar[np.ndarray | None] = None

    def __post_init__(self, _dense: np.ndarray | None = None):
        S = self.n_states
        if _dense is None:  # a small model's build is otherwise half these second checks
            fields = (self.state_of, self.action_of, self.actions, self.P, self.metrics)
            for name, value in arrays.checked_fields(S, *fields).items():
                object.__setattr__(self, name, value)
            S = self.n_states
            validate.integer(self.start, "MDP.start", minimum=0, maximum=S - 1)
        elif S <= DENSE_MAX_STATES:  # a small solve reads the dense rows only
            object.__setattr__(self, "_P_dense", _dense)  # the cached_property's value
            del self.__dict__["P"]  # a third of the build was the CSR
        else:
            object.__setattr__(self, "P", arrays.csr_of_dense(_dense))
        if self.layout is None:
            object.__setattr__(self, "layout", plain_layout(S))
        validate.instance(self.layout, "MDP.layout", StateLayout)
        if self.layout.n_states != S:
            raise InputError(f"MDP.layout covers {self.layout.n_states} states, the model has {S}")
        if self.initial is not None:
            object.__setattr__(self, "initial", arrays.checked_initial(self.initial, S))
        validate.instance(self.extensions, "MDP.extensions", tuple)
        object.__setattr__(self, "labels", arrays.checked_labels(self.labels, S))

    def __getattr__(self, name: str):
        """Called for an attribute not found only: ``P`` of a small model from
        :meth:`from_arrays`, built from its dense rows (``_dense``) on first use."""
        if name == "P" and "_P_dense" in self.__dict__:
            object.__setattr__(self, "P", arrays.csr_of_dense(self.__dict__["_P_dense"]))
            return self.__dict__["P"]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_arrays(
        cls,
        P,
        costs: Mapping[str, object],
        *,
        start=0,
        admissible=None,
        actions=None,
        layout: StateLayout | None = None,
        labels: Mapping[str, object] | None = None,
    ) -> MDP:
        """A user's MDP from per-action transition matrices and ``(S, A)`` metric tables.

        Parameters
        ----------
        P : (A, S, S) array, or a sequence of A (S, S) dense or sparse matrices
            ``P[a][s, s']`` is the probability of moving to ``s'`` from ``s`` under ``a``.
            Rows of inadmissible pairs are ignored.
        costs : mapping of metric name to (S, A) array
            Expected per-stage value of each metric; any names (``"cost"``, ``"downtime"``).
        start : int or (S,) array
            Initial state, or an initial distribution.
        admissible : (S, A) bool array, optional
            Which actions each state admits (default: all).
        actions : sequence of str, optional
            Action names (default ``"0"``, ``"1"``, ...).
        layout : StateLayout, optional
            Named state coordinates (default: one coordinate ``"state"``).
        labels : mapping of str to (S,) bool masks or state indices, optional
            Named sets of states (:attr:`labels`), e.g. a target for ``until=``.

        Examples
        --------
        >>> P = [[[0.9, 0.1], [0.0, 1.0]], [[1.0, 0.0], [1.0, 0.0]]]    # keep, repair
        >>> m = MDP.from_arrays(P, {"cost": [[0, 5], [3, 5]]}, actions=("keep", "repair"))
        >>> m.n_states, m.n_pairs, m.actions
        (2, 4, ('keep', 'repair'))
        """
        fields = arrays.from_arrays(P, costs, start, admissible, actions, layout)
        return cls(**fields, labels=labels or {})

    @classmethod
    def from_pairs(
        cls,
        s_indices,
        a_indices,
        P,
        costs: Mapping[str, object],
        *,
        start=0,
        actions=None,
        layout: StateLayout | None = None,
        labels: Mapping[str, object] | None = None,
    ) -> MDP:
        """A user's MDP in QuantEcon's state-action form (pairs in any order).

        Parameters
        ----------
        s_indices, a_indices : (L,) int arrays
            State and action of each admissible pair.
        P : (L, S) array or sparse matrix
            ``P[l, s']`` for pair ``l``.
        costs : mapping of metric name to (L,) array
            The metrics per pair.
        labels : mapping of str to (S,) bool masks or state indices, optional
            Named sets of states (:attr:`labels`).

        Examples
        --------
        >>> m = MDP.from_pairs([1, 0, 0], [0, 1, 0], [[0, 1], [1, 0], [0, 1]], {"c": [1, 2, 3]})
        >>> m.state_of.tolist(), m.action_of.tolist(), m.metrics["c"].tolist()
        ([0, 0, 1], [0, 1, 0], [3.0, 2.0, 1.0])
        """
        fields = arrays.from_pairs(s_indices, a_indices, P, costs, start, actions, layout)
        return cls(**fields, labels=labels or {})

    @classmethod
    def from_mdptoolbox(cls, P, R, *, start=0, actions=None) -> MDP:
        """A pymdptoolbox model ``(P, R)`` (:mod:`secopt.mdp.adapters`): every form
        pymdptoolbox takes, the metric ``"reward"`` (maximise it).

        Examples
        --------
        pymdptoolbox's ``example.small()``: its discounted optimum at 0.9 (pymdptoolbox's
        ``PolicyIteration`` gives the same) takes action 1 in state 0, action 0 in state 1:

        >>> from secopt import Objective, solve
        >>> P = [[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]]
        >>> m = MDP.from_mdptoolbox(np.array(P), np.array([[5, 10], [-1, 2]]))
        >>> solve(m, Objective({"reward": 1.0}, sense="max"), discount=0.9).sigma.tolist()
        [1, 0]
        """
        mats, reward = adapters.mdptoolbox_arrays(P, R)
        return cls.from_arrays(mats, {"reward": reward}, start=start, actions=actions)

    @classmethod
    def from_quantecon(cls, ddp, *, start=0, actions=None) -> MDP:
        """A QuantEcon ``DiscreteDP`` in product or pair form (:mod:`secopt.mdp.adapters`);
        ``-inf`` rewards mark inadmissible actions; the metric ``"reward"``. The discount
        is the solve's: ``solve(m, objective, discount=ddp.beta)``.

        Examples
        --------
        >>> from quantecon.markov import DiscreteDP                     # doctest: +SKIP
        >>> R = [[5.0, 10.0], [-1.0, -np.inf]]
        >>> Q = [[[0.5, 0.5], [0.0, 1.0]], [[0.0, 1.0], [0.5, 0.5]]]
        >>> m = MDP.from_quantecon(DiscreteDP(R, Q, 0.95))              # doctest: +SKIP
        >>> m.n_pairs                                                   # doctest: +SKIP
        3
        """
        s_idx, a_idx, Q, reward = adapters.quantecon_pairs(ddp)
        return cls.from_pairs(s_idx, a_idx, Q, {"reward": reward}, start=start, actions=actions)

    @classmethod
    def from_gymnasium(cls, env, *, terminal: str = "absorb") -> MDP:
        """A gymnasium toy-text environment by its transition table
        ``env.unwrapped.P`` (:mod:`secopt.mdp.adapters`): the metric ``"reward"``, the
        start its initial distribution; a terminated transition goes to one added
        absorbing state of reward 0 (``terminal="absorb"``, the last state) or restarts
        from the initial distribution (``"restart"``).

        Examples
        --------
        >>> import gymnasium as gym                                     # doctest: +SKIP
        >>> m = MDP.from_gymnasium(gym.make("FrozenLake-v1"))           # doctest: +SKIP
        >>> m.n_states                                                  # doctest: +SKIP
        17
        """
        return cls.from_pairs(**adapters.gymnasium_pairs(env, terminal))

    @classmethod
    def from_storm(cls, model) -> MDP:
        """A stormpy sparse MDP or DTMC (a PRISM or JANI model built by
        ``stormpy.build_model``; :mod:`secopt.mdp.adapters`): a metric per reward model, a
        state mask per label in :attr:`labels`, the start its initial state(s).

        Examples
        --------
        Storm's ``R{"steps"}min=? [F "finished"]`` on its consensus example is 48:

        >>> import stormpy, stormpy.examples.files as files          # doctest: +SKIP
        >>> from secopt import Objective, solve
        >>> prog = stormpy.parse_prism_program(files.prism_mdp_coin_2_2)  # doctest: +SKIP
        >>> m = MDP.from_storm(stormpy.build_model(prog))            # doctest: +SKIP
        >>> solve(m, Objective({"steps": 1.0}), until="finished").objective  # doctest: +SKIP
        48.0
        """
        return cls.from_pairs(**adapters.storm_pairs(model))

    @property
    def start_distribution(self) -> np.ndarray:
        """The initial distribution, shape ``(S,)`` (one-hot at ``start`` unless ``initial``)."""
        if self.initial is not None:
            return self.initial
        return np.eye(1, self.n_states, self.start).ravel()

    @property
    def n_pairs(self) -> int:
        return self.state_of.shape[0]

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @cached_property
    def state_starts(self) -> np.ndarray:
        """Index of each state's first pair (pairs are sorted by state)."""
        if self.regular:  # every state's actions: a grid of pairs
            return np.arange(0, self.n_pairs, self.n_actions)
        return np.flatnonzero(np.diff(self.state_of, prepend=-1))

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
        return arrays.first_minimisers(q, self.state_of, self.state_starts, self.regular)

    def expected(self, values: np.ndarray) -> np.ndarray:
        """``P @ values``: per pair, the next state's expected ``values`` (a small model's
        by its dense copy, :data:`~secopt.mdp.dense.DENSE_MAX_STATES`: no sparse dispatch)."""
        return (self._P_dense if self.n_states <= DENSE_MAX_STATES else self.P) @ values

    def state_min(self, q: np.ndarray) -> np.ndarray:
        """Per state, ``min`` over its pairs of ``q`` (:func:`~secopt.mdp.arrays.per_state`)."""
        return arrays.per_state(np.minimum, q, self.state_starts, self.regular)

    def state_max(self, q: np.ndarray) -> np.ndarray:
        """Per state, ``max`` over its pairs of ``q``."""
        return arrays.per_state(np.maximum, q, self.state_starts, self.regular)

    def cost(self, objective: Objective) -> np.ndarray:
        """Per-pair cost ``Σ_j w_j m_j`` of ``objective`` (a maximum's: weights negated)."""
        self.check_metrics(objective.weights)
        c = np.zeros(self.n_pairs)
        with np.errstate(over="ignore", invalid="ignore"):
            for name in objective.weights:
                c += objective.cost_weight(name) * self.metrics[name]
        if not np.isfinite(c).all():
            l = int(np.flatnonzero(~np.isfinite(c))[0])
            raise InputError(
                f"objective weights {dict(objective.weights)} times the metrics overflow at "
                f"pair {l} (state {int(self.state_of[l])}): the per-stage cost is not a finite "
                "double; rescale the metrics or the weights"
            )
        return c

    def check_metrics(self, names, where: str = "metric") -> None:
        """Raise :class:`InputError` naming the metrics it has if one of ``names`` is missing."""
        for name in names:
            if name not in self.metrics:
                raise InputError(
                    f"this model has no {where} {name!r} (it has {', '.join(self.metrics)})"
                )

    def hint(self, name: str, default=None):
        """The first extension's attribute ``name``, else ``default``: ``"kkt_method"``
        (:mod:`secopt.solvers.average.lp`), ``"exact_horizon"``
        (:func:`~secopt.solvers.finite.dp.solve_dp`), ``"tie_break"``
        (:mod:`secopt.solvers.average.cmdp.face`), ``"lu_ordering"`` (:attr:`lu_ordering`),
        ``"initial_actions"`` (:func:`~secopt.solvers.average.pi.pi_result`),
        ``"metric_values"`` (:func:`~secopt.solvers.result.stationary_result`),
        ``"preferred_method"`` and ``"multichain_lp"`` (:mod:`secopt.solvers.table`)."""
        found = (v for e in self.extensions if (v := getattr(e, name, None)) is not None)
        return next(found, default)

    @property
    def lu_ordering(self) -> str:
        """The sparse solves' order (:mod:`secopt.mdp.linalg`): hint, ``"natural"``, ``"auto"``."""
        return self.hint("lu_ordering", "natural" if self.extensions else "auto")  # a bare model

    # -------------------------------------------------------------- policies
    def deterministic(self, actions: np.ndarray) -> np.ndarray:
        """``(S, A)`` policy taking ``actions[s]`` in state ``s``."""
        pol = np.zeros((self.n_states, self.n_actions))
        pol[np.arange(self.n_states), np.asarray(actions, dtype=np.int64)] = 1.0
        return pol

    @cached_property
    def P_states(self) -> sp.csr_array:
        """``(S, S)`` graph of the moves any action allows (for reachability)."""
        E = sp.csr_array(
            (np.ones(self.n_pairs), (self.state_of, np.arange(self.n_pairs))),
            shape=(self.n_states, self.n_pairs),
        )
        return sp.csr_array(E @ self.P)

    def policy_matrix(self, policy: np.ndarray, dense: bool = False):
        """Transition matrix ``(S, S)`` of a stationary ``(S, n_actions)`` policy: canonical
        CSR (:func:`~secopt.mdp.linalg.policy_rows`), or with ``dense`` an array."""
        weights = policy[self.state_of, self.action_of]
        if not dense:
            return policy_rows(self.P, self.state_starts, weights)
        return dense_policy_rows(self._P_dense, self.state_starts, weights)

    @cached_property
    def _P_dense(self) -> np.ndarray:
        return self.P.toarray()  # a small model's dense copy (secopt.mdp.dense)

    def policy_average(self, policy: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Per-state average ``Σ_a π(a|s) values[pair(s, a)]``."""
        weights = policy[self.state_of, self.action_of] * values
        return np.bincount(self.state_of, weights=weights, minlength=self.n_states)

    def magnitude(
        self, objective: Objective, constraints: tuple[Constraint, ...] = ()
    ) -> np.ndarray:
        """Per-state magnitude of the costs that matter, ``>= 1`` (for scaling).

        ``max_a |m(s,a)|`` of each metric the objective weighs and each constrained metric,
        each normalised by its value at the start state (by the median of its positive
        values where the start's is 0, or negligible against that median: below the unit
        roundoff times it, where dividing by it would only overflow); floored at 1. It
        depends on which metrics matter, not on the weights, so a trade-off's objectives (a
        beta sweep) share one scaling and one LP (:mod:`secopt.solvers.backends.scaled_lp`)."""
        names = [m for m, w in objective.weights.items() if w != 0]
        names += [c.metric for c in constraints if c.metric not in names]
        self.check_metrics(names)
        parts = [np.abs(self.metrics[m]) for m in names]
        mag = np.ones(self.n_states)
        for v in parts:
            per_state = self.state_max(v)
            ref = per_state[self.start]
            if ref <= UNIT_ROUNDOFF * per_state.max():  # the median can only be larger
                positive = per_state[per_state > 0]
                typical = float(np.median(positive)) if positive.size else 1.0
                if ref <= UNIT_ROUNDOFF * typical:
                    ref = max(typical, 1e-300)
            mag = np.maximum(mag, per_state / ref)
        return mag
