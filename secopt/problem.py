r"""A complete problem (system, channel, model options, objective, constraints) and its solve.

:meth:`Problem.solve` does three things, once each:

1. **classify** the problem by the paper's theory
   (:func:`secopt.models.annotate.classify_problem`): ``diverges`` (eq. (13),
   stability_condition, fails and the objective penalises ``estimation_error``),
   ``unbounded`` (Theorem 3.4, infinite_horizon_unbounded_thm) or ordinary; a
   constrained problem with no finite optimum is solved uncertified (its truncated
   optimum is an artefact);
2. **dispatch** to the method through the one door, :func:`secopt.solve` (the method
   table, :mod:`secopt.solvers.table`): the default is the exact method that applies
   (the LP for infinite horizons, which the counter models prefer, DP for finite
   horizons and measurement transmission);
3. the result is **finished** by the model's extension (:mod:`secopt.models.annotate`,
   through :mod:`secopt.solvers.finish`), as any solve on the model is: the status
   ``diverges``/``unbounded``, the artefact, the witness rule and the truncation notes.

A problem with no finite optimum may have a truncated optimum that sits on the truncation
boundary, where the LP's scaling no longer holds. If the method fails there, the
truncated values come from RVI (no constraints) or from the witness threshold policy
(constraints), with a note. A problem with a finite answer never falls back: there a
failure is an error.
"""

from __future__ import annotations

import dataclasses
import warnings

from secopt.base import validate
from secopt.base.errors import CrosscheckError, InputError, SolverError, warn
from secopt.base.tolerances import TIE_RTOL
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import Constraint, Objective, bound_rows
from secopt.models import measurement_dp as _measurement  # noqa: F401 (registers its kind)
from secopt.models.annotate import classify_problem, witness_levels_of
from secopt.models.extension import estimation
from secopt.models.finite import finite_model
from secopt.models.known import known_model
from secopt.models.link_theory import threshold_policy
from secopt.models.measurement import MeasurementModel, measurement_model
from secopt.models.unknown import unknown_model, unknown_state_count
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.metrics import check_metric
from secopt.plant.system import System
from secopt.plant.theory import Classification
from secopt.solvers.average.rvi import rvi_result
from secopt.solvers.finish import finish, inner
from secopt.solvers.result import Result, SolverInfo, StationaryResult, stationary_result
from secopt.solvers.solve import solve
from secopt.solvers.table import planned_method, row_of

__all__ = ["Problem", "Comparison", "DEFAULT_TRUNCATION"]

#: truncation of infinite-horizon models when model.truncation is not given (the paper's)
DEFAULT_TRUNCATION = 10


@dataclasses.dataclass(frozen=True)
class Problem:
    """One secure-scheduling problem (a formulation file, docs/formulations.md).

    Parameters
    ----------
    system : System
    channel : Channel or MarkovChannel
        An i.i.d. link, or a Markov-modulated one with optional power levels.
    objective : Objective
    constraints : Constraint or sequence of Constraint
    sends : ``"estimate"`` or ``"measurement"``
    eavesdropper : ``"known"`` or ``"unknown"``
    horizon : ``"infinite"`` or int
    truncation : int, optional
        ``N`` (default :data:`DEFAULT_TRUNCATION` for infinite horizons).
    method : str, optional
        Default method of :meth:`solve` (``None``: the exact method that applies).

    Examples
    --------
    >>> import numpy as np
    >>> p = Problem(System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]]),
    ...             Channel(0.6, 0.5), Objective.information_tradeoff(0.7), truncation=30)
    >>> p.solve().status
    'optimal'
    """

    system: System
    channel: Channel | MarkovChannel
    objective: Objective
    constraints: tuple = ()
    sends: str = "estimate"
    eavesdropper: str = "known"
    horizon: int | str = "infinite"
    truncation: int | None = None
    method: str | None = None
    name: str = ""
    description: str = ""

    def __post_init__(self):
        validate.instance(self.system, "system", System)
        validate.instance(self.channel, "channel", (Channel, MarkovChannel))
        validate.instance(self.objective, "objective", Objective)
        cons = (self.constraints,) if isinstance(self.constraints, Constraint) else self.constraints
        bound_rows(cons)  # checks every entry is a Constraint
        object.__setattr__(self, "constraints", tuple(cons))
        for m in self.objective.weights:  # the paper's models have the paper's metrics
            check_metric(m, "objective.minimize")
        for c in self.constraints:
            check_metric(c.metric, "constraint.metric")
        validate.choice(self.sends, "model.sends", ("estimate", "measurement"))
        validate.choice(self.eavesdropper, "model.eavesdropper", ("known", "unknown"))
        self._check_link()
        h = self.horizon
        if h != "infinite":
            if isinstance(h, str):
                raise InputError(
                    f"model.horizon must be 'infinite' or an integer >= 1, found {h!r}"
                )
            object.__setattr__(self, "horizon", validate.integer(h, "model.horizon", minimum=1))
        if self.sends == "measurement" and self.horizon == "infinite":
            raise InputError(
                "model.horizon = 'infinite' is not available with model.sends = 'measurement' "
                "(Section VI is finite horizon only); give an integer horizon"
            )
        N = self.truncation
        if N is None and self.horizon == "infinite" and self.sends == "estimate":
            N = DEFAULT_TRUNCATION
        if N is not None:
            N = validate.integer(N, "model.truncation", minimum=1)
        object.__setattr__(self, "truncation", N)
        validate.instance(self.name, "name", str)
        validate.instance(self.description, "description", str)
        self._check_method(self.method)

    def _check_link(self) -> None:
        """What a Markov link or power levels admit (docs/conventions.md, "Markov channels")."""
        markov = isinstance(self.channel, MarkovChannel)
        used = set(self.objective.weights) | {c.metric for c in self.constraints}
        if "energy" in used and not (markov and self.channel.has_energy):
            raise InputError(
                "metric 'energy' needs power levels: add a [power] table with levels "
                "(MarkovChannel(..., powers=...) in Python)"
            )

    @property
    def markov(self) -> bool:
        """Whether the link is a :class:`MarkovChannel` (Markov states or power levels)."""
        return isinstance(self.channel, MarkovChannel)

    @property
    def criterion(self) -> str:
        """The criterion of the method table (:mod:`secopt.solvers.table`): ``average``
        for an infinite horizon, ``finite`` otherwise."""
        return "average" if self.kind == "infinite" else "finite"

    def _check_method(self, method: str | None, options=None) -> dict:
        """``method`` (``None``: the default) and its ``options`` against the method table,
        before anything is built; the validated options."""
        if self.constraints and self.kind != "infinite":
            raise InputError(
                "[[constraint]] is supported with an infinite horizon only "
                f"(model.horizon = 'infinite'), found a {self.kind} problem"
            )
        if method is None:
            return dict(options or {})
        what = {
            "infinite": "an infinite horizon (model.horizon = 'infinite')",
            "finite": f"a finite horizon (model.horizon = {self.horizon})",
            "measurement": "sends = 'measurement' (a finite horizon)",
        }[self.kind]
        row = row_of(self.criterion, method, bool(self.constraints), what, "solve.method")
        return validate.options(dict(options or {}), row.options, f"solve.method {method!r}")

    @property
    def kind(self) -> str:
        """``"infinite"``, ``"finite"`` or ``"measurement"`` (what the registry dispatches on)."""
        if self.sends == "measurement":
            return "measurement"
        return "infinite" if self.horizon == "infinite" else "finite"

    @property
    def finite_horizon(self) -> int | None:
        return None if self.horizon == "infinite" else self.horizon

    def replace(self, **changes) -> Problem:
        """A copy with ``changes`` (problems are frozen); an unknown field is an error naming
        the fields."""
        fields = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise InputError(
                f"Problem has no field {', '.join(map(repr, unknown))} (its fields: {', '.join(fields)})"
            )
        return dataclasses.replace(self, **changes)

    def model(
        self, truncation: int | None = None, eavesdropper: str | None = None
    ) -> MDP | MeasurementModel:
        """The model solved (``truncation``/``eavesdropper`` override the problem's)."""
        pattern = eavesdropper or self.eavesdropper
        if self.kind == "measurement":
            return measurement_model(self.system, self.channel, self.horizon, pattern)
        N = truncation or self.truncation
        if self.kind == "finite":
            return finite_model(self.system, self.channel, self.horizon, pattern, N)
        if pattern == "unknown":
            return unknown_model(self.system, self.channel, N)
        return known_model(self.system, self.channel, N)

    def state_count(self) -> int:
        """States of the infinite-horizon model, without building it: (N+1)^2 per channel
        state with the eavesdropper known, (N+1) B per channel state unknown (B beliefs,
        :func:`~secopt.models.unknown.unknown_state_count`)."""
        N = self.truncation
        if self.eavesdropper == "unknown":
            return unknown_state_count(N, self.channel)
        return (N + 1) ** 2 * (self.channel.n_states if self.markov else 1)

    def classify(self) -> Classification:
        """What the theory says (:func:`secopt.plant.theory.classify`); finite horizons are ordinary."""
        if self.kind != "infinite":
            return Classification("optimal")
        return classify_problem(self.system, self.channel, self.objective, self.constraints)

    def solve(self, method: str | None = None, *, model=None, **options) -> Result:
        """Classify, dispatch to ``method`` (default: ``self.method``, then the exact method
        that applies) with validated ``options``, and annotate (module docstring).

        ``model`` is this problem's :meth:`model`, built once and reused (a sweep solves
        many problems that differ only in the objective or the budgets); it must be the
        model of this problem (its size and truncation are checked)."""
        method = method or self.method
        self._check_method(method, options)
        if model is None:
            if self.kind == "infinite":  # refuse an LP that cannot fit before building
                # (both counter models offer a coarsening: secopt.solvers.average.successive)
                n = self.state_count()
                smaller = "a smaller model.truncation"
                planned_method("average", bool(self.constraints), method, n, "lp", True, smaller)
            model = self.model()
        else:
            self._check_model(model)
        verdict = self.classify()
        if not verdict.ordinary and self.constraints and method in (None, "lp", "all"):
            # no finite optimum: the truncated LP optimum is shown as an artefact, not certified
            method, options = "lp", {**options, "certify": False}
        horizon = self.finite_horizon if self.kind == "finite" else None
        try:  # finished by the model's extension
            return solve(
                model, self.objective, self.constraints, horizon=horizon, method=method, **options
            )
        except (SolverError, CrosscheckError) as exc:
            if verdict.ordinary:
                raise
            with inner():
                res, note = self._artefact_fallback(model, method or "lp", exc, verdict)
            return finish(model, res, self.objective, self.constraints, (note,))

    def _check_model(self, model) -> None:
        """A reused model must be this problem's: same kind, system and truncation."""
        measurement = self.kind == "measurement"
        validate.instance(model, "model", MeasurementModel if measurement else MDP)
        ext = None if measurement else estimation(model)
        system = model.system if measurement else getattr(ext, "system", None)
        truncation_ok = (
            self.kind != "infinite" or getattr(ext, "truncation", None) == self.truncation
        )
        if system is not self.system or not truncation_ok:
            raise InputError(
                "model must be this problem's model (Problem.model()), found one built for "
                "another system or truncation"
            )

    def _artefact_fallback(self, model: MDP, method: str, exc: Exception, verdict: Classification):
        """Truncated values to show when the problem has no finite optimum and ``method``
        failed on its truncation: RVI's optimum without constraints, else the witness
        threshold policy of eq. (14) (lambda_e_condition_infinite_horizon)."""
        why = f"{method} could not solve the truncated problem ({exc})"
        if not self.constraints and method != "rvi":
            res = rvi_result(model, self.objective)
            return res, why + "; the truncated values shown come from RVI"
        t = verdict.witness_threshold
        if self.constraints and verdict.status == "unbounded" and t is not None:
            pol = threshold_policy(model, t, witness_levels_of(self.channel))
            res = stationary_result(
                model=model,
                policy=pol,
                evaluation=evaluate_policy(model, pol, self.objective),
                objective=self.objective,
                method=method,
                solver=SolverInfo("witness", "not solved"),
                converged=False,
            )
            return res, why + f"; shown instead: the witness threshold policy t={t}"
        raise exc

    def compare_known(self, method: str | None = None) -> Comparison:
        """Unknown-pattern optimum beside the known-pattern one (value of information).

        The known pattern sees more, so its optimum can never be worse; a violation is a
        :class:`CrosscheckError`.
        """
        if self.eavesdropper != "unknown":
            raise InputError("compare_known applies to model.eavesdropper = 'unknown'")
        unknown = self.solve(method)
        with warnings.catch_warnings(record=True) as caught:  # said whose they are
            warnings.simplefilter("always")
            known = self.replace(eavesdropper="known").solve(method)
        for w in caught:
            warn(f"known-eavesdropper benchmark: {w.message}", w.category)
        u, k = _optimum(unknown), _optimum(known)
        gap = u - k
        if gap < -TIE_RTOL * max(1.0, abs(k)):
            raise CrosscheckError(
                f"unknown-pattern optimum {u:.15g} is better than the known-pattern optimum {k:.15g}"
            )
        notes = []
        ku, kk = unknown.objective, known.objective  # untruncated (stationary results)
        if isinstance(unknown, StationaryResult) and kk > ku + TIE_RTOL * max(1.0, abs(ku)):
            notes.append(
                f"the known benchmark's policy, extended beyond N, has objective {kk:.10g}, "
                f"above the unknown optimum's {ku:.10g}: the truncation decides this (the "
                f"known pattern is never worse: on the truncated models {k:.10g} <= "
                f"{u:.10g}); increase model.truncation"
            )
        return Comparison(unknown, known, gap, tuple(notes))


def _optimum(res: Result) -> float:
    """The optimum a solver certified: the truncated model's for stationary results."""
    return res.truncated.objective if isinstance(res, StationaryResult) else res.objective


@dataclasses.dataclass(frozen=True)
class Comparison:
    """:meth:`Problem.compare_known`: both optima and ``unknown - known`` (>= 0), computed
    on the models solved (the truncated models' optima for infinite horizons)."""

    unknown: Result
    known: Result
    value_of_information: float
    #: what a reader of the two optima needs to know (e.g. the truncation deciding them)
    notes: tuple[str, ...] = ()
