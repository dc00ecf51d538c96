"""Typed parts of a result: solver information, bounds, the basic solution, certificates.

They are frozen dataclasses; :mod:`secopt.solvers.result` assembles them into results.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

__all__ = [
    "SolverInfo",
    "Bound",
    "BasicSolution",
    "DualityCertificate",
    "Crosscheck",
    "Truncation",
    "Artefact",
    "TruncatedValues",
]


@dataclasses.dataclass(frozen=True)
class SolverInfo:
    """Which numerical method ran, how it ended and how long it took.

    ``stats`` holds the solver's own raw numbers (the LP's objective, RVI's gain bracket,
    dropped coefficients, crossover steps, fallback reasons ...).
    """

    name: str
    status: str
    setup_time_s: float = 0.0
    solve_time_s: float = 0.0
    stats: Mapping[str, object] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Bound:
    """One bound row of a constraint: ``metric sense bound`` with its multiplier.

    ``value`` is the metric's untruncated value and ``truncated_value`` the truncated
    model's (the one the optimisation saw; ``active`` refers to it). ``multiplier`` is the
    shadow price (relaxing the bound by ``d`` improves the optimum by about
    ``multiplier * d``); zero for a slack bound. ``lp_multiplier`` is the interior point's
    value where it was refined.
    """

    metric: str
    sense: str
    bound: float
    value: float
    multiplier: float
    active: bool
    lp_multiplier: float | None = None
    truncated_value: float | None = None

    def slack(self, value: float | None = None) -> float:
        """``bound - value`` for ``<=`` and ``value - bound`` for ``>=`` (negative: violated)."""
        v = self.value if value is None else value
        return self.bound - v if self.sense == "<=" else v - self.bound


@dataclasses.dataclass(frozen=True)
class BasicSolution:
    """Whether the constrained optimum is basic, and how it was found.

    ``basic`` is true when the policy randomizes in at most as many recurrent states as
    there are active bounds; ``randomized`` lists those states.
    """

    basic: bool
    method: str
    randomized: tuple[int, ...] = ()
    note: str = ""


@dataclasses.dataclass(frozen=True)
class DualityCertificate:
    """``D(mu) = min_pi L(pi, mu)`` by RVI on the Lagrangian, against the primal value."""

    lagrangian_value: float
    dual_value: float
    primal_value: float
    gap: float
    error: str = ""


@dataclasses.dataclass(frozen=True)
class Crosscheck:
    """Independent methods on the same model: objectives and policy agreement."""

    objectives: Mapping[str, float]
    policy_mismatches: int
    ties: int
    relative_difference: float


@dataclasses.dataclass(frozen=True)
class Truncation:
    """Truncation level and the long-run mass on its boundary (docs/conventions.md)."""

    N: int
    boundary_mass: float


@dataclasses.dataclass(frozen=True)
class Artefact:
    """For problems with no finite optimum: the truncated values, which move with N.

    ``larger`` maps a larger truncation to its truncated optimum; ``witness`` maps
    truncations to the witness threshold policy's ``E[tr P_e]``.
    """

    truncated_objective: float
    larger: Mapping[int, float] = dataclasses.field(default_factory=dict)
    witness_threshold: int | None = None
    witness: Mapping[int, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class TruncatedValues:
    """The truncated model's own objective and metrics (what the solvers certify)."""

    objective: float
    metrics: Mapping[str, float]
