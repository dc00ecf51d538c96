"""The estimation result: the core's answer on a counter model, with what the paper reads off it.

The core's :class:`~secopt.solvers.result.StationaryResult` and
:class:`~secopt.solvers.result.FiniteResult` know states, actions and metrics. A model
built by :func:`~secopt.models.known.known_model` or
:func:`~secopt.models.unknown.unknown_model` stands for more: a truncation level with a
boundary, and actions that transmit. Its finisher (:mod:`secopt.models.annotate`) turns
the core's answer into an :class:`EstimationResult` (or :class:`EstimationFiniteResult`),
which adds

* ``truncation``: the level ``N`` and the long-run mass on its boundary
  (docs/conventions.md, "Truncation"; ``boundary_mass``);
* ``transmit_probability``: the probability of a transmitting action in each state, and
  :meth:`EstimationResult.grid`, the same on the state layout (``[n, n_e]``);
* for finite horizons, the transmit decisions per stage (:meth:`EstimationFiniteResult.stage_grid`).

A user's model keeps the core's result, which has none of these.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base import validate
from secopt.models.extension import EstimationExtension, estimation
from secopt.solvers.result import FiniteResult, Result, StationaryResult

__all__ = [
    "Truncation",
    "EstimationResult",
    "EstimationFiniteResult",
    "estimation_result",
    "as_estimation",
]


@dataclasses.dataclass(frozen=True)
class Truncation:
    """Truncation level and the long-run mass on its boundary (docs/conventions.md)."""

    N: int
    boundary_mass: float


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class EstimationResult(StationaryResult):
    """A :class:`~secopt.solvers.result.StationaryResult` on a counter model (module
    docstring).

    Attributes
    ----------
    truncation : Truncation
    extension : EstimationExtension
        What the model stands for (system, link, transmitting actions).
    """

    truncation: Truncation
    extension: EstimationExtension = dataclasses.field(repr=False)

    @property
    def boundary_mass(self) -> float:
        """Long-run mass of the truncation boundary."""
        return self.truncation.boundary_mass

    @property
    def transmit_probability(self) -> np.ndarray:
        """Probability of a transmitting action in each state, shape ``(S,)``."""
        return self.extension.transmit_probability(self.policy)

    def grid(self) -> np.ndarray:
        """Transmit probabilities on the model's state layout (e.g. ``[n, n_e]``)."""
        return self.model.layout.grid(self.transmit_probability)

    def _repr_fields(self) -> str:
        return f", N={self.truncation.N}, randomized_states={self.randomized_states}"


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class EstimationFiniteResult(FiniteResult):
    """A :class:`~secopt.solvers.result.FiniteResult` on a counter model: its decisions
    read as transmissions."""

    extension: EstimationExtension = dataclasses.field(repr=False)

    def transmit_decisions(self) -> np.ndarray:
        """``(K, S)`` 0/1: whether the action at decision ``k`` transmits."""
        return np.asarray(self.extension.transmitting, dtype=np.int8)[self.decisions]

    def stage_grid(self, k: int) -> np.ndarray:
        """Transmit decisions at stage ``k`` on the state layout (e.g. ``[n, n_e]``)."""
        k = validate.integer(k, "stage", minimum=1, maximum=self.horizon)
        return self.model.layout.grid(self.transmit_decisions()[k - 1])


def estimation_result(res: Result, ext: EstimationExtension) -> Result:
    """``res`` as the estimation result of its counter model (module docstring); any
    other result (infeasible) unchanged."""
    if isinstance(res, (EstimationResult, EstimationFiniteResult)):
        return res
    fields = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)}
    if isinstance(res, StationaryResult):
        truncation = Truncation(ext.truncation, ext.boundary_mass(res.distribution))
        return EstimationResult(**fields, truncation=truncation, extension=ext)
    if isinstance(res, FiniteResult):
        return EstimationFiniteResult(**fields, extension=ext)
    return res


def as_estimation(res: Result) -> Result | None:
    """``res`` as an estimation result when its model is a counter model, else ``None``
    (a user's model: the renderers then show states and actions by name)."""
    ext = estimation(res.model) if hasattr(res, "model") else None
    return None if ext is None else estimation_result(res, ext)
