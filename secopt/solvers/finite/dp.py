r"""Finite-horizon problems by exact dynamic programming (Sections III-A, IV-B, V).

Backward induction, eqs. (8) (J_fn_defn) and (17) (Jhat_fn_defn):

.. math:: J_{K+1} \equiv 0, \qquad
          J_k(s) = \min_\nu \Big\{ c(s,\nu) + \sum_{s'} P(s'|s,\nu)\, J_{k+1}(s') \Big\},
          \quad k = K, \dots, 1,

and the optimal value is :math:`J_1` at the start state (averaged over the initial
distribution of a user's model), the paper's sum over :math:`k = 1..K`. The minimum runs
over each state's admissible actions (state-dependent action sets, as in a user's
:meth:`~secopt.mdp.core.MDP.from_arrays` model). Ties go to the first action (waiting). ``metrics`` are time averages
:math:`\frac1K\sum_{k=1}^K E[m_k]`, computed by pushing the start distribution forward
under the optimal Markov policy; the forward objective must equal :math:`J_1(s_0)` to
:data:`~secopt.base.tolerances.FORWARD_RTOL` (checked by the method table's ``dp`` row, :mod:`secopt.solvers.table`).
The exact state spaces are built by :func:`secopt.models.finite.finite_model`.
"""

from __future__ import annotations

import time

import numpy as np

from secopt.base import sizes, validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Objective
from secopt.solvers.result import FiniteResult, SolverInfo

__all__ = ["run_dp"]


def run_dp(model: MDP, objective: Objective, K: int) -> FiniteResult:
    """Backward induction over ``K`` stages on ``model`` (module docstring).

    ``K`` may not exceed the most decisions the model holds exactly from its start (its
    extension's ``exact_horizon`` hint): beyond it the model is not exact (a truncated
    counter would be clipped).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, Objective
    >>> from secopt.models.finite import finite_model
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> r = run_dp(finite_model(s, Channel(0.6, 0.5), 10), Objective.trace_tradeoff(0.7), 10)
    >>> r.decisions.shape
    (10, 121)
    """
    validate.instance(model, "model", MDP)
    validate.instance(objective, "objective", Objective)
    K = validate.integer(K, "K", minimum=1)
    limit = model.hint("exact_horizon")
    if limit is not None and K > limit:
        raise InputError(
            f"K = {K} exceeds the model's counter range {limit}: build the model with "
            f"finite_model(..., K={K}) so that no reachable state is clipped"
        )
    sizes.dp_size(K, model.n_states)
    t0 = time.perf_counter()
    S = model.n_states
    c = model.cost(objective)
    J = np.zeros((K + 1, S))
    act = np.zeros((K, S), dtype=np.int8 if model.n_actions < 128 else np.int64)
    qgap = np.zeros((K, S))
    pairs = np.arange(model.n_pairs)
    for k in range(K, 0, -1):
        q = c + model.P @ J[k]
        best = model.greedy_pairs(q)  # ties -> first action (wait)
        J[k - 1] = q[best]
        act[k - 1] = model.action_of[best]
        second = model.state_min(np.where(pairs == best[model.state_of], np.inf, q))
        scale = np.maximum(model.state_max(np.abs(q)), 1.0)
        qgap[k - 1] = np.where(np.isfinite(second), (second - J[k - 1]) / scale, 0.0)
    dp_time = time.perf_counter() - t0
    # forward pass: distributions and per-stage metrics
    d = model.start_distribution.copy()
    dist = np.zeros((K, S))
    stage = {m: np.zeros(K) for m in model.metrics}
    for k in range(K):
        dist[k] = d
        pol = model.deterministic(act[k])
        for m, v in model.metrics.items():
            stage[m][k] = d @ model.policy_average(pol, v)
        d = model.policy_matrix(pol).T @ d
    metrics = {m: float(stage[m].mean()) for m in stage}
    value = float(J[0, model.start]) if model.initial is None else float(model.initial @ J[0])
    forward = float(sum(w * stage[m].sum() for m, w in objective.weights.items()))
    return FiniteResult(
        status="optimal",
        method="dp",
        objective=value,
        metrics=metrics,
        solver=SolverInfo(
            "dp", "optimal", 0.0, dp_time, {"total_time_s": time.perf_counter() - t0}
        ),
        converged=True,
        iterations=K,
        model=model,
        horizon=K,
        decisions=act,
        values=J,
        distribution=dist,
        stage_metrics=stage,
        qgap=qgap,
        forward_objective=forward,
    )
