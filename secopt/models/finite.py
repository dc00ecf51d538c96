r"""Finite-horizon problems by exact dynamic programming (Sections III-A, IV-B, V).

Backward induction (eqs. ``J_fn_defn`` and ``Jhat_fn_defn``):

.. math:: J_{K+1} \equiv 0, \qquad
          J_k(s) = \min_\nu \Big\{ c(s,\nu) + \sum_{s'} P(s'|s,\nu)\, J_{k+1}(s') \Big\},
          \quad k = K, \dots, 1,

and the optimal value is :math:`J_1` at the start state, the paper's sum over
:math:`k = 1..K`. ``metrics`` are time averages :math:`\frac1K\sum_{k=1}^K E[m_k]`,
computed by pushing the start distribution forward under the optimal Markov policy.

Exactness of the state spaces
    At decision :math:`k` the counters satisfy :math:`n, n_e \le k-1 \le K-1`. So the
    known-eavesdropper model with truncation :math:`N = K` (:func:`secopt.models.known.known_model`)
    never clips a reachable state, and the DP over it is exact. For the unknown
    eavesdropper the belief after :math:`k-1` decisions is one of the :math:`2^{k-1}`
    beliefs of histories of length :math:`k-1`. :func:`secopt.models.unknown.unknown_model` with
    :math:`N = K` holds all of them and never merges mass before stage :math:`K+1`, so it
    is the exact update :math:`\Phi`. With ``truncation = N < K`` the beliefs use
    :math:`\Phi^N` of remark ``belief_discret_remark``; the receiver's counter still runs to
    :math:`K`.

Size limit
    The exact unknown pattern has :math:`(K+1)(2^{K+1}-1)` states: K = 14 is 491,505
    states (DP in well under a second), and K = 16 is the largest under the memory guard
    :data:`secopt.models.unknown.MAX_UNKNOWN_STATES`. Beyond that, give ``model.truncation = N``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from secopt.base.errors import InputError
from secopt.models.known import known_model
from secopt.mdp.core import MDP
from secopt.plant.objective import METRICS, Objective
from secopt.models.unknown import MAX_UNKNOWN_STATES, unknown_model

__all__ = ["FiniteResult", "solve_dp", "finite_model"]


@dataclasses.dataclass(frozen=True, eq=False)
class FiniteResult:
    """Solution of a finite-horizon problem.

    Attributes
    ----------
    status : str
        ``"optimal"``.
    objective : float
        :math:`J_1(s_0) = \\sum_{k=1}^K E[\\text{cost}_k]` (the paper's objective).
    metrics : dict
        Time averages :math:`\\frac1K \\sum_k E[m_k]`.
    stage_metrics : dict of (K,) arrays
        :math:`E[m_k]` for each stage.
    policy : (K, S) ndarray
        Transmit probability at decision ``k`` (row ``k-1``) in each state (0/1; ties
        broken towards waiting).
    values : (K+1, S) ndarray
        :math:`J_k`, row ``k-1``; the last row is :math:`J_{K+1} = 0`.
    distribution : (K, S) ndarray
        State distribution before decision ``k``.
    model : MDP
    """

    status: str
    method: str
    objective: float
    metrics: dict
    stage_metrics: dict
    policy: np.ndarray
    values: np.ndarray
    distribution: np.ndarray
    model: MDP
    horizon: int
    solver_stats: dict
    notes: tuple = ()
    extra: dict = dataclasses.field(default_factory=dict)

    def stage_grid(self, k: int) -> np.ndarray:
        """Known pattern: ``nu*_k`` as a ``(K+1, K+1)`` array over ``(n, n_e)``."""
        if self.model.kind != "known":
            raise InputError("stage_grid applies to the known eavesdropper")
        if not 1 <= k <= self.horizon:
            raise InputError(f"stage k must be in 1..{self.horizon}, found {k!r}")
        K = self.horizon
        return self.policy[k - 1].reshape(K + 1, K + 1)


def finite_model(
    system, channel, K: int, eavesdropper: str = "known", truncation: int | None = None
) -> MDP:
    """The exact state space for horizon ``K`` (module docstring)."""
    if isinstance(K, bool) or not isinstance(K, (int, np.integer)) or K < 1:
        raise InputError(f"model.horizon must be 'infinite' or an integer >= 1, found {K!r}")
    K = int(K)
    if eavesdropper == "known":
        return known_model(system, channel, K)
    N = K if truncation is None or truncation >= K else int(truncation)
    S = (K + 1) * (2 ** (N + 1) - 1)
    if S > MAX_UNKNOWN_STATES:
        raise InputError(
            f"model.horizon = {K} with eavesdropper = 'unknown' needs (K+1)(2^(N+1)-1) = {S:,} "
            f"states with N = {N} (limit {MAX_UNKNOWN_STATES:,}, i.e. exact up to K = 16); "
            "set model.truncation = N < K to use the truncated update Phi^N"
        )
    return unknown_model(system, channel, N, counter_max=K)


def solve_dp(model: MDP, objective: Objective, K: int) -> FiniteResult:
    """Backward induction over ``K`` stages on ``model`` (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> r = solve_dp(finite_model(s, Channel(0.6, 0.6), 10), Objective.trace_tradeoff(0.7), 10)
    >>> r.policy.shape
    (10, 121)
    """
    t0 = time.perf_counter()
    S, A = model.n_states, model.n_actions
    c = model.cost(objective)
    J = np.zeros((K + 1, S))
    pol = np.zeros((K, S))
    qgap = np.zeros((K, S))
    for k in range(K, 0, -1):
        q = (c + model.P @ J[k]).reshape(S, A)
        act = np.argmin(q, axis=1)  # ties -> first action (wait)
        J[k - 1] = q[np.arange(S), act]
        pol[k - 1] = act
        qgap[k - 1] = np.abs(q[:, 1] - q[:, 0]) / np.maximum(np.abs(q).max(axis=1), 1.0)
    dp_time = time.perf_counter() - t0
    # forward pass: distributions and per-stage metrics
    d = np.zeros(S)
    d[model.start] = 1.0
    dist = np.zeros((K, S))
    stage = {m: np.zeros(K) for m in METRICS}
    for k in range(K):
        dist[k] = d
        p1 = pol[k]
        for m in METRICS:
            v = model.metrics[m].reshape(S, A)
            stage[m][k] = d @ ((1 - p1) * v[:, 0] + p1 * v[:, 1])
        policy = np.column_stack([1 - p1, p1])
        d = model.policy_matrix(policy).T @ d
    metrics = {m: float(stage[m].mean()) for m in METRICS}
    value = float(J[0, model.start])
    check = float(sum(w * stage[m].sum() for m, w in objective.weights.items()))
    extra = {"forward_objective": check, "qgap": qgap}
    return FiniteResult(
        status="optimal",
        method="dp",
        objective=value,
        metrics=metrics,
        stage_metrics=stage,
        policy=pol,
        values=J,
        distribution=dist,
        model=model,
        horizon=K,
        solver_stats={
            "name": "dp",
            "status": "optimal",
            "setup_time_s": 0.0,
            "solve_time_s": dp_time,
            "total_time_s": time.perf_counter() - t0,
        },
        extra=extra,
    )
