"""Result types: one frozen family returned by every solver, never printed by a solver.

:class:`Result` holds what every answer has: ``status`` (one of :data:`STATUSES`),
``success``, ``message``, ``objective``, ``metrics``, the :class:`SolverInfo`, honest
``converged``/``iterations`` and ``notes``. Its three kinds add the policy in the shape
of their problem:

* :class:`StationaryResult` (infinite horizon): ``policy[s, a]`` action probabilities.
  Its ``objective`` and ``metrics`` are the values of that policy on what the model
  stands for: the model's own values, unless an extension of the model gives others by
  its hook ``metric_values`` (a truncated model's policy on the untruncated one), with a
  ``metric_status`` per metric; ``truncated`` holds the model's own values, which the
  solvers certify and cross-check. Typed parts hold constraints (:class:`Bound`), the
  basic solution (:class:`BasicSolution`), the duality certificate
  (:class:`DualityCertificate`) and the cross-check (:class:`Crosscheck`); a domain's
  finisher may return a subclass with its own reading (the estimation domain's
  ``EstimationResult``: truncation, transmit probabilities);
* :class:`FiniteResult` (finite horizon on an MDP): ``decisions[k-1, s]``, the action at
  decision ``k``; ``policy`` gives the same as probabilities ``[k-1, s, a]``;
* a domain's own finite-horizon results (the estimation domain's ``MeasurementResult``,
  Section VI, lives with the DP that returns it);
* :class:`~secopt.solvers.valued.DiscountedResult` (discounted criterion, any model),
  in :mod:`secopt.solvers.valued` with the other answers that hold a value per state.

``summary()`` is the human report and ``to_dict()``/``to_json()`` the JSON contract of
docs/output.md. Both dispatch on the result type through :func:`render_text` and
:func:`render_dict` (``functools.singledispatch``), whose implementations live in the io
layer (:mod:`secopt.io.report`, :mod:`secopt.io.contract`). The package facade names
them as providers (:mod:`secopt.base.providers`) and the first render imports them: a
result never depends on how it is shown.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import typing
from collections.abc import Mapping

import numpy as np

from secopt.base import providers, validate
from secopt.base.tolerances import RANDOMIZED_TOL
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, reachable
from secopt.mdp.objective import Objective
from secopt.solvers.parts import (
    Artefact,
    BasicSolution,
    Bound,
    Crosscheck,
    DualityCertificate,
    SolverInfo,
    TruncatedValues,
    frozen_copy,
)

__all__ = [
    "STATUSES",
    "SolverInfo",
    "Bound",
    "BasicSolution",
    "DualityCertificate",
    "Crosscheck",
    "Artefact",
    "TruncatedValues",
    "Result",
    "StationaryResult",
    "FiniteResult",
    "InfeasibleResult",
    "render_text",
    "render_dict",
    "randomized_states",
    "objective_value",
    "stationary_result",
    "SigmaMixin",
]

#: status values and their meaning (cvxpy-style status table)
STATUSES: Mapping[str, str] = {
    "optimal": "solved to the stated tolerance; objective is the exact value of the policy",
    "infeasible": "no policy meets the constraints",
    "unbounded": "the objective has no finite optimum (objective = -inf, or +inf for a "
    "maximum); a theorem or the model's graph says so",
    "diverges": "every policy has an infinite long-run cost (objective = inf)",
}


def objective_value(objective: Objective, metrics: Mapping[str, float]) -> float:
    """``Σ_j w_j m_j`` where metrics may be infinite: ``inf`` if a penalised metric is
    infinite, ``-inf`` if a rewarded one is, NaN (undefined) if both."""
    pos = any(w > 0 and math.isinf(metrics[m]) for m, w in objective.weights.items())
    neg = any(w < 0 and math.isinf(metrics[m]) for m, w in objective.weights.items())
    if pos and neg:
        return math.nan
    if pos:
        return math.inf
    if neg:
        return -math.inf
    return objective.value(metrics)


def randomized_states(
    policy: np.ndarray, distribution: np.ndarray, model: MDP | None = None
) -> np.ndarray:
    """States whose likeliest action has probability below ``1 - RANDOMIZED_TOL`` among
    those with positive long-run mass and, given the ``model``, those the start reaches
    under the policy (a transient start that randomizes counts too)."""
    mixed = policy.max(axis=1) < 1.0 - RANDOMIZED_TOL
    if not mixed.any():  # a deterministic policy
        return mixed.nonzero()[0]
    seen = distribution > 0
    if model is not None and np.any(mixed & ~seen):
        support = np.flatnonzero(model.start_distribution > 0)
        seen[reachable(model.policy_matrix(policy), support)] = True
    return np.flatnonzero(seen & mixed)


@functools.singledispatch
def render_text(result, **options) -> str:
    """Human report of ``result`` (implemented per type in :mod:`secopt.io.report`)."""
    if providers.load("renderers"):  # the first render: import the registered renderers
        return render_text(result, **options)
    raise TypeError(f"no text renderer for {type(result).__name__}; import secopt.io.report")


@functools.singledispatch
def render_dict(result) -> dict:
    """JSON contract of ``result`` (implemented per type in :mod:`secopt.io.contract`)."""
    if providers.load("renderers"):
        return render_dict(result)
    raise TypeError(f"no JSON renderer for {type(result).__name__}; import secopt.io.report")


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class Result:
    """Fields every answer has (module docstring)."""

    status: str
    method: str
    objective: float
    metrics: Mapping[str, float]
    solver: SolverInfo
    converged: bool = True
    iterations: int = 0
    message: str = ""
    notes: tuple[str, ...] = ()
    #: ``"max"`` where the objective was maximised (:func:`~secopt.solvers.maximum.read_as_maximum`)
    sense: str = "min"

    @property
    def success(self) -> bool:
        """``True`` if ``status == "optimal"``."""
        return self.status == "optimal"

    def summary(self, **options) -> str:
        """The human report (what ``secopt solve`` prints); ``options`` such as ``title``
        or ``stage`` go to the renderer."""
        return render_text(self, **options)

    def to_dict(self) -> dict:
        """The JSON contract (docs/output.md) as plain Python objects."""
        return render_dict(self)

    def to_json(self, **kwargs) -> str:
        """:meth:`to_dict` as strict JSON (infinities as the string ``"inf"``)."""
        return json.dumps(self.to_dict(), allow_nan=False, **kwargs)

    def replace(self, **changes) -> Result:
        """A copy with ``changes`` (results are frozen; :func:`~secopt.solvers.parts.frozen_copy`)."""
        return frozen_copy(self, changes)

    def _repr_fields(self) -> str:
        return ""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(status={self.status!r}, method={self.method!r}, "
            f"objective={self.objective:.12g}{self._repr_fields()})"
        )


def _sigma(policy: np.ndarray) -> np.ndarray | None:
    """The action index per state of a deterministic ``policy`` (``None`` if it
    randomizes anywhere)."""
    top = policy.max(axis=1)
    if np.any(top < 1.0 - RANDOMIZED_TOL):
        return None
    return policy.argmax(axis=1)


class SigmaMixin:
    """``sigma`` and ``sigma_names`` of a stationary policy ``policy[s, a]``."""

    @property
    def sigma(self) -> np.ndarray | None:
        """The action index in every state, where the policy is deterministic (``None``
        where it randomizes: :attr:`policy` holds the probabilities).

        Examples
        --------
        >>> import numpy as np
        >>> from secopt import MDP, Objective, solve
        >>> m = MDP.from_arrays(np.ones((2, 1, 1)), {"c": [[2.0, 1.0]]}, actions=("a", "b"))
        >>> r = solve(m, Objective({"c": 1.0}))
        >>> r.sigma.tolist(), r.sigma_names
        ([1], ('b',))
        """
        return _sigma(self.policy)

    @property
    def sigma_names(self) -> tuple[str, ...] | None:
        """:attr:`sigma` by the model's action names (``None`` where it randomizes)."""
        sigma = self.sigma
        if sigma is None:
            return None
        names = self.model.actions
        return tuple(names[a] for a in sigma)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class StationaryResult(SigmaMixin, Result):
    """Average-cost answer (infinite horizon).

    Attributes
    ----------
    objective, metrics
        The values of ``policy`` (module docstring: on what the model stands for;
        ``inf`` where infinite); for ``unbounded``/``diverges`` the objective is
        ``-inf``/``inf``.
    metric_status : mapping
        ``exact`` per metric on a model that is its own answer; an extension's
        ``metric_values`` may give others (``converged``, ``inf``, ``truncation-driven``,
        :data:`secopt.models.tails.METRIC_STATUSES`); ``metric_reasons`` explains them.
    truncated : TruncatedValues
        The model's own objective and metrics.
    model : MDP
    policy : (S, n_actions) ndarray
        Stationary action probabilities.
    distribution : (S,) ndarray
        Long-run state distribution under ``policy`` from the start.
    randomized_states : int
        States where the policy randomizes: recurrent ones, and transient ones the start
        reaches under it.
    values : (S,) ndarray or None
        Relative values (RVI) or bias (LP crossover, PI), ``values[start] = 0``.
    occupation : (L,) ndarray or None
        The LP's occupation measure over state-action pairs: the interior point, accurate
        to the solver's feasibility tolerance (1e-4 without constraints, 1e-8 with them;
        :mod:`secopt.solvers.average.lp`). ``distribution`` is the exact one of ``policy``.
    bounds : tuple of Bound
        One per constraint bound row (empty without constraints).
    basis, certificate, crosscheck : typed parts or None
    tied_states : ndarray or None
        RVI: states whose two best actions are tied (relative gap below TIE_RTOL).
    recurrent_classes : int
        Recurrent classes of the policy's chain reachable from the start.
    gain : (S,) ndarray or None
        The policy's long-run average cost in every state (multichain policy iteration);
        differs across states when the optimal gain does (a multichain model).
    artefact : Artefact or None
        For ``unbounded``/``diverges``: the truncated values, which are not the answer.
    """

    model: MDP = dataclasses.field(repr=False)
    policy: np.ndarray
    distribution: np.ndarray
    truncated: TruncatedValues
    metric_status: Mapping[str, str]
    metric_reasons: Mapping[str, str] = dataclasses.field(default_factory=dict)
    randomized_states: int = 0
    values: np.ndarray | None = None
    occupation: np.ndarray | None = None
    bounds: tuple[Bound, ...] = ()
    basis: BasicSolution | None = None
    certificate: DualityCertificate | None = None
    crosscheck: Crosscheck | None = None
    tied_states: np.ndarray | None = None
    recurrent_classes: int = 1
    gain: np.ndarray | None = None
    artefact: Artefact | None = None

    def randomized(self) -> np.ndarray:
        """Indices of the states where the policy randomizes: recurrent ones, and the
        transient ones the start reaches."""
        return randomized_states(self.policy, self.distribution, self.model)

    def _repr_fields(self) -> str:
        return f", randomized_states={self.randomized_states}"


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class FiniteResult(Result):
    """Finite-horizon answer by dynamic programming on an MDP.

    Attributes
    ----------
    model : MDP
    horizon : int
    decisions : (K, S) int8 ndarray
        Optimal action at decision ``k`` (row ``k-1``) in each state; ties go to the first
        action (waiting).
    values : (K+1, S) ndarray
        :math:`J_k`, row ``k-1``; the last row is :math:`J_{K+1} = 0`.
    distribution : (K, S) ndarray
        State distribution before decision ``k``.
    stage_metrics : mapping of str to (K,) arrays
        :math:`E[m_k]` for each stage; ``metrics`` are their time averages.
    qgap : (K, S) ndarray
        Relative gap between the best and second-best action (0 where tied).
    forward_objective : float
        The objective recomputed by forward evaluation of ``decisions``.
    """

    model: MDP = dataclasses.field(repr=False)
    horizon: int
    decisions: np.ndarray
    values: np.ndarray
    distribution: np.ndarray
    stage_metrics: Mapping[str, np.ndarray]
    qgap: np.ndarray
    forward_objective: float

    @property
    def policy(self) -> np.ndarray:
        """Action probabilities ``[k-1, s, a]`` (0/1) of the optimal Markov policy."""
        out = np.zeros(self.decisions.shape + (self.model.n_actions,))
        np.put_along_axis(out, self.decisions[..., None].astype(np.int64), 1.0, axis=-1)
        return out

    def stage_grid(self, k: int) -> np.ndarray:
        """The actions at stage ``k`` on the state layout."""
        k = validate.integer(k, "stage", minimum=1, maximum=self.horizon)
        return self.model.layout.grid(self.decisions[k - 1])

    def _repr_fields(self) -> str:
        return f", horizon={self.horizon}"


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class InfeasibleResult(Result):
    """No policy meets the constraints (status ``infeasible``; :func:`secopt.solve`).

    ``objective`` is ``nan`` and ``metrics`` empty; ``ranges`` gives, for each constrained
    metric, the ``(smallest, largest)`` value any policy achieves, ``conflict`` the bounds
    that cannot hold together and ``least`` the least value of the first of them when the
    others hold (``None`` where not known); ``message`` says it in one line.
    """

    ranges: Mapping[str, tuple[float, float]]
    conflict: object = None
    least: float | None = None

    @classmethod
    def of(cls, exc, method: str) -> InfeasibleResult:
        """The result of an :class:`~secopt.base.errors.InfeasibleError` raised by ``method``."""
        return cls(
            status="infeasible",
            method=method,
            objective=math.nan,
            metrics={},
            solver=SolverInfo(method, "infeasible"),
            message=str(exc),
            ranges=dict(exc.ranges),
            conflict=getattr(exc, "conflict", None),
            least=getattr(exc, "least", None),
        )


class _OwnValues(typing.NamedTuple):
    """The values of a model that is its own answer (no ``metric_values`` hook)."""

    metrics: dict
    status: dict
    reasons: dict


def stationary_result(
    *,
    model: MDP,
    policy: np.ndarray,
    evaluation: Evaluation,
    objective: Objective,
    method: str,
    solver: SolverInfo,
    **fields,
) -> StationaryResult:
    """A :class:`StationaryResult` of ``policy``: the model's own values from
    ``evaluation``, and those the model's extension gives by its hook ``metric_values``
    (module docstring; the model's own, all ``exact``, without one)."""
    hook = model.hint("metric_values")
    if hook is None:
        unt = _OwnValues(dict(evaluation.metrics), dict.fromkeys(evaluation.metrics, "exact"), {})
    else:
        unt = hook(model, policy, evaluation)
    return StationaryResult(
        status=fields.pop("status", "optimal"),
        method=method,
        objective=objective_value(objective, unt.metrics),
        metrics=unt.metrics,
        metric_status=unt.status,
        metric_reasons=unt.reasons,
        truncated=TruncatedValues(evaluation.value(objective), dict(evaluation.metrics)),
        solver=solver,
        model=model,
        policy=policy,
        distribution=evaluation.distribution,
        randomized_states=int(randomized_states(policy, evaluation.distribution, model).size),
        recurrent_classes=len(evaluation.recurrent_classes),
        **fields,
    )
