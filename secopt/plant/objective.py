"""Metric names, weighted objectives and metric constraints (SPEC.md §3).

A problem minimises :math:`\\sum_j w_j\\, m_j` over the long-run averages of the
metrics :math:`m_j` (``estimation_error``, ``eavesdropper_error``, ``information``,
``transmission_rate``), subject to zero or more linear bounds
:math:`m_j \\le c` (``at_most``) or :math:`m_j \\ge c` (``at_least``). A negative weight
rewards a metric. The paper's trace trade-off is
``{estimation_error: β, eavesdropper_error: -(1-β)}`` and its information trade-off
``{estimation_error: β, information: 1-β}``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from secopt.base.errors import InputError

__all__ = ["METRICS", "Objective", "Constraint", "check_metric"]

#: metric names, in report order (public contract)
METRICS: tuple[str, ...] = (
    "estimation_error",
    "eavesdropper_error",
    "information",
    "transmission_rate",
)


def check_metric(name: str, where: str) -> str:
    """Return ``name`` if it is a metric, else raise :class:`InputError` naming ``where``."""
    if name not in METRICS:
        raise InputError(f"{where}: unknown metric {name!r}, expected one of {', '.join(METRICS)}")
    return name


def _finite(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} must be a number, found {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where} must be finite, found {value!r}")
    return v


@dataclasses.dataclass(frozen=True)
class Objective:
    """Weighted sum of metrics to minimise.

    Parameters
    ----------
    weights : mapping of metric name to float
        Non-zero weights; a negative weight rewards the metric.

    Examples
    --------
    >>> Objective.information_tradeoff(0.7).weights
    {'estimation_error': 0.7, 'information': 0.30000000000000004}
    """

    weights: Mapping[str, float]

    def __post_init__(self):
        if not isinstance(self.weights, Mapping) or not self.weights:
            raise InputError(
                f"objective.minimize must be a non-empty table of metric weights, "
                f"found {self.weights!r}"
            )
        clean = {}
        for k, v in self.weights.items():
            check_metric(k, "objective.minimize")
            clean[k] = _finite(v, f"objective.minimize.{k}")
        object.__setattr__(self, "weights", clean)

    @classmethod
    def trace_tradeoff(cls, beta: float) -> Objective:
        """``β·estimation_error − (1−β)·eavesdropper_error`` (eq. ``finite_horizon_problem_full_CSI_alt``)."""
        b = _beta(beta)
        return cls({"estimation_error": b, "eavesdropper_error": -(1.0 - b)})

    @classmethod
    def information_tradeoff(cls, beta: float) -> Objective:
        """``β·estimation_error + (1−β)·information`` (eq. ``infinite_horizon_problem_full_CSI``)."""
        b = _beta(beta)
        return cls({"estimation_error": b, "information": 1.0 - b})

    @classmethod
    def from_weights(cls, weights: Mapping[str, float]) -> Objective:
        """Objective from weights that may be zero (dropped); all-zero gives a zero objective."""
        w = {k: v for k, v in weights.items() if v != 0.0}
        return cls(w or {"transmission_rate": 0.0})

    def rewards(self, metric: str) -> bool:
        """``True`` if the objective rewards (negative weight) ``metric``."""
        return self.weights.get(metric, 0.0) < 0.0


def _beta(beta) -> float:
    b = _finite(beta, "beta")
    if not 0.0 < b < 1.0:
        raise InputError(f"beta must be in (0, 1), found {beta!r}")
    return b


@dataclasses.dataclass(frozen=True)
class Constraint:
    """Bound on a long-run metric: ``at_most`` and/or ``at_least``.

    Examples
    --------
    >>> Constraint("estimation_error", at_most=6.0)
    Constraint(metric='estimation_error', at_most=6.0, at_least=None)
    """

    metric: str
    at_most: float | None = None
    at_least: float | None = None

    def __post_init__(self):
        check_metric(self.metric, "constraint.metric")
        if self.at_most is None and self.at_least is None:
            raise InputError(
                f"constraint on {self.metric!r} needs at_most or at_least, found neither"
            )
        if self.at_most is not None:
            object.__setattr__(self, "at_most", _finite(self.at_most, "constraint.at_most"))
        if self.at_least is not None:
            object.__setattr__(self, "at_least", _finite(self.at_least, "constraint.at_least"))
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
