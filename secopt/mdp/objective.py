"""Metric names, weighted objectives and metric constraints (docs/conventions.md, "Metrics").

A problem minimises (``sense="min"``, the default) or maximises (``sense="max"``)
:math:`\\sum_j w_j\\, m_j` over the long-run averages (or discounted or
finite-horizon totals) of metrics :math:`m_j`. Any metric name is accepted here; the model
the objective is solved on must have it (:meth:`secopt.mdp.core.MDP.cost` names the ones it
has; the paper's metric names are :mod:`secopt.plant.metrics`), subject to zero or more linear bounds
:math:`m_j \\le c` (``at_most``) or :math:`m_j \\ge c` (``at_least``). A negative weight
rewards a metric. The paper's trace trade-off, eq. (7) (finite_horizon_problem_full_CSI_alt),
is ``{estimation_error: β, eavesdropper_error: -(1-β)}`` and its information trade-off,
eq. (21) (infinite_horizon_problem_full_CSI), ``{estimation_error: β, information: 1-β}``.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

from secopt.base import validate
from secopt.base.errors import InputError

__all__ = [
    "Objective",
    "SENSES",
    "MinimizedRewardWarning",
    "Constraint",
    "BoundRow",
    "bound_rows",
    "merged_constraints",
    "lagrangian",
    "metric_name",
]


def metric_name(name, where: str) -> str:
    """Return ``name`` if it can name a metric (a non-empty string), else raise
    :class:`InputError` naming ``where``. Whether a model *has* the metric is checked when
    the objective meets the model (:meth:`secopt.mdp.core.MDP.cost`)."""
    if not isinstance(name, str) or not name.strip():
        raise InputError(
            f"{where} must name a metric (a non-empty string), found {validate.describe(name)}"
        )
    return name


#: the senses an objective may have
SENSES = ("min", "max")


class MinimizedRewardWarning(UserWarning):
    """A metric named ``reward`` is minimised: the adapters name a reward so (issue 38),
    and minimising one returns the worst policy; pass ``sense="max"``."""


@dataclasses.dataclass(frozen=True)
class Objective:
    """Weighted sum of metrics to minimise (``sense="min"``) or maximise (``"max"``).

    A maximisation is solved as the minimisation of the negated weights
    (:meth:`minimized`) and read back as a maximum by :func:`secopt.solve`: its
    ``objective``, values, gains and bias are those of the sum itself.

    Parameters
    ----------
    weights : mapping of metric name to float
        Non-zero weights; with ``sense="min"`` a negative weight rewards the metric.
    sense : {"min", "max"}
        Whether the weighted sum is minimised or maximised. Solving an objective that
        minimises a metric named ``reward`` (what the adapters call one) warns
        (:class:`MinimizedRewardWarning`).

    Examples
    --------
    >>> Objective.information_tradeoff(0.7).weights
    {'estimation_error': 0.7, 'information': 0.30000000000000004}
    >>> Objective({"reward": 1.0}, sense="max").minimized().weights
    {'reward': -1.0}
    """

    weights: Mapping[str, float]
    sense: str = "min"

    def __post_init__(self):
        key = "objective.maximize" if self.sense == "max" else "objective.minimize"
        if self.sense not in SENSES:
            raise InputError(
                f"objective sense must be 'min' or 'max', found {validate.describe(self.sense)}"
            )
        if not isinstance(self.weights, Mapping) or not self.weights:
            raise InputError(
                f"{key} must be a non-empty table of metric weights, "
                f"found {validate.describe(self.weights)}"
            )
        clean = {}
        for k, v in self.weights.items():
            metric_name(k, key)
            clean[k] = validate.real(v, f"{key}.{k}")
        object.__setattr__(self, "weights", clean)

    def warn_if_minimizing_reward(self, stacklevel: int = 2) -> None:
        """Warn (:class:`MinimizedRewardWarning`) if this objective minimises a metric
        named ``reward``: :func:`secopt.solve` calls it on the user's objective."""
        if self.sense == "min" and self.weights.get("reward", 0.0) > 0.0:
            warnings.warn(
                "the objective minimises the metric 'reward'; pass sense='max' (or "
                "'maximize' in a formulation) to maximise it",
                MinimizedRewardWarning,
                stacklevel=stacklevel + 1,
            )

    @property
    def maximizes(self) -> bool:
        """``True`` for ``sense="max"``."""
        return self.sense == "max"

    def minimized(self) -> Objective:
        """The minimisation this objective is solved as: itself for ``"min"``, the
        negated weights for ``"max"``."""
        if not self.maximizes:
            return self
        return Objective({k: -w for k, w in self.weights.items()})

    def cost_weight(self, metric: str) -> float:
        """The weight of ``metric`` in the cost minimised (negated for ``"max"``)."""
        w = self.weights.get(metric, 0.0)
        return -w if self.maximizes else w

    @classmethod
    def trace_tradeoff(cls, beta: float) -> Objective:
        """``β·estimation_error − (1−β)·eavesdropper_error`` (eq. (7), finite_horizon_problem_full_CSI_alt)."""
        b = _beta(beta)
        return cls({"estimation_error": b, "eavesdropper_error": -(1.0 - b)})

    @classmethod
    def information_tradeoff(cls, beta: float) -> Objective:
        """``β·estimation_error + (1−β)·information`` (eq. (21), infinite_horizon_problem_full_CSI)."""
        b = _beta(beta)
        return cls({"estimation_error": b, "information": 1.0 - b})

    @classmethod
    def from_weights(cls, weights: Mapping[str, float]) -> Objective:
        """Objective from weights that may be zero (dropped); all-zero gives the zero
        objective (no metric, value 0 on every model)."""
        if not isinstance(weights, Mapping):
            raise InputError(
                f"weights must be a table of metric weights, found {validate.describe(weights)}"
            )
        w = {k: v for k, v in weights.items() if v != 0.0}
        if w:
            return cls(w)
        zero = object.__new__(cls)
        object.__setattr__(zero, "weights", {})
        object.__setattr__(zero, "sense", "min")
        return zero

    def weight(self, metric: str) -> float:
        """The weight of ``metric`` (0 if absent)."""
        return self.weights.get(metric, 0.0)

    def rewards(self, metric: str) -> bool:
        """``True`` if the objective rewards ``metric`` (a negative weight minimised, a
        positive one maximised)."""
        return self.cost_weight(metric) < 0.0

    def penalises(self, metric: str) -> bool:
        """``True`` if the objective penalises ``metric`` (a positive weight minimised, a
        negative one maximised)."""
        return self.cost_weight(metric) > 0.0

    def value(self, metrics: Mapping[str, float]) -> float:
        """``Σ_j w_j m_j`` for metric values ``metrics`` (a zero weight ignores its metric,
        even an infinite one: 0·inf would be NaN)."""
        return float(sum(w * metrics[m] for m, w in self.weights.items() if w != 0.0))


def _beta(beta) -> float:
    return validate.real(beta, "beta", minimum=0.0, maximum=1.0, strict_min=True, strict_max=True)


@dataclasses.dataclass(frozen=True)
class Constraint:
    """Bound on a long-run metric: ``at_most`` and/or ``at_least`` (equal for an equality).

    Examples
    --------
    >>> Constraint("estimation_error", at_most=6.0)
    Constraint(metric='estimation_error', at_most=6.0, at_least=None)
    """

    metric: str
    at_most: float | None = None
    at_least: float | None = None

    def __post_init__(self):
        metric_name(self.metric, "constraint.metric")
        if self.at_most is None and self.at_least is None:
            raise InputError(
                f"constraint on {self.metric!r} needs at_most or at_least, found neither"
            )
        if self.at_most is not None:
            object.__setattr__(self, "at_most", validate.real(self.at_most, "constraint.at_most"))
        if self.at_least is not None:
            object.__setattr__(
                self, "at_least", validate.real(self.at_least, "constraint.at_least")
            )
        if self.at_most is not None and self.at_least is not None and self.at_least > self.at_most:
            raise InputError(
                f"constraint on {self.metric!r}: at_least {self.at_least} exceeds "
                f"at_most {self.at_most}"
            )

    def bounds(self) -> list[tuple[str, float]]:
        """``[(sense, bound)]`` with sense ``"<="`` or ``">="``."""
        out = []
        if self.at_most is not None:
            out.append(("<=", self.at_most))
        if self.at_least is not None:
            out.append((">=", self.at_least))
        return out

    def holds(self, value: float, rtol: float = 0.0) -> bool:
        """Whether ``value`` meets every bound, allowing ``rtol`` (relative to ``max(1, |b|)``)."""
        for sense, b in self.bounds():
            slack = rtol * max(1.0, abs(b))
            if (sense == "<=" and value > b + slack) or (sense == ">=" and value < b - slack):
                return False
        return True


class BoundRow(NamedTuple):
    """One bound in LP form: ``sign * metric <= sign * bound`` (``sign = -1`` for at_least)."""

    metric: str
    sign: float
    bound: float

    @property
    def sense(self) -> str:
        return "<=" if self.sign > 0 else ">="

    def holds(self, value: float, rtol: float) -> bool:
        """Whether ``value`` meets the bound within ``rtol`` relative to ``max(1, |bound|)``."""
        return self.sign * (value - self.bound) <= rtol * max(1.0, abs(self.bound))


def bound_rows(constraints: Iterable[Constraint] | Constraint) -> list[BoundRow]:
    """The bound rows of ``constraints`` (a single :class:`Constraint` is accepted).

    Examples
    --------
    >>> bound_rows(Constraint("estimation_error", at_most=6.0, at_least=5.0))
    [BoundRow(metric='estimation_error', sign=1.0, bound=6.0), BoundRow(metric='estimation_error', sign=-1.0, bound=5.0)]
    """
    if isinstance(constraints, Constraint):
        constraints = (constraints,)
    if not isinstance(constraints, (tuple, list)) and (  # the common containers: no ABC test
        isinstance(constraints, (str, bytes, Mapping)) or not isinstance(constraints, Iterable)
    ):
        raise InputError(
            f"constraints must be a Constraint or a sequence of them, found {validate.describe(constraints)}"
        )
    rows = []
    for i, c in enumerate(constraints):
        validate.instance(c, f"constraints[{i}]", Constraint)
        for sense, b in c.bounds():
            rows.append(BoundRow(c.metric, 1.0 if sense == "<=" else -1.0, b))
    return rows


def merged_constraints(constraints) -> tuple[tuple[Constraint, ...], str | None]:
    """The same feasible set with one bound per metric and sense: the tightest
    ``at_most`` and the tightest ``at_least`` of each metric (a budget given twice, or 50
    times, is one row of the LP, not a degenerate basis), and a note saying what was
    merged (``None`` where nothing was). A metric whose tightest bounds contradict each
    other keeps both, as two constraints: the solve calls them infeasible.

    Examples
    --------
    >>> cons, note = merged_constraints([Constraint("d", at_most=5), Constraint("d", at_most=4),
    ...                                  Constraint("e", at_least=1)])
    >>> cons, note
    ((Constraint(metric='d', at_most=4.0, at_least=None), Constraint(metric='e', at_most=None, at_least=1.0)), 'the 3 constraints are merged into 2: one bound per metric and sense, the tightest')
    """
    if isinstance(constraints, tuple) and not constraints:  # no constraint: nothing to merge
        return (), None
    rows = bound_rows(constraints)
    given = len((constraints,) if isinstance(constraints, Constraint) else tuple(constraints))
    tightest: dict[str, dict[float, float]] = {}
    for r in rows:
        per = tightest.setdefault(r.metric, {})
        old = per.get(r.sign)
        tighter = min if r.sign > 0 else max  # the least at_most, the largest at_least
        per[r.sign] = r.bound if old is None else tighter(old, r.bound)
    merged = []
    for metric, per in tightest.items():
        hi, lo = per.get(1.0), per.get(-1.0)
        if hi is not None and lo is not None and lo > hi:
            merged += [Constraint(metric, at_most=hi), Constraint(metric, at_least=lo)]
        else:
            merged.append(Constraint(metric, at_most=hi, at_least=lo))
    if len(bound_rows(merged)) == len(rows):
        cons = (constraints,) if isinstance(constraints, Constraint) else tuple(constraints)
        return cons, None
    note = (
        f"the {given} constraints are merged into {len(merged)}: one bound per metric and "
        "sense, the tightest"
    )
    return tuple(merged), note


def lagrangian(objective: Objective, rows: Sequence[BoundRow], mu: Sequence[float]) -> Objective:
    """``objective + Σ_k sign_k mu_k metric_k``: the Lagrangian cost at multipliers ``mu``
    (of the minimisation a maximising objective is solved as)."""
    w = dict(objective.minimized().weights)
    for row, mu_k in zip(rows, mu, strict=True):
        w[row.metric] = w.get(row.metric, 0.0) + row.sign * float(mu_k)
    return Objective.from_weights(w)
