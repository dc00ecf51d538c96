"""Typed parts of a result: solver information, bounds, the basic solution, certificates.

They are frozen dataclasses; :mod:`secopt.solvers.result` assembles them into results.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

__all__ = [
    "SolverInfo",
    "Bound",
    "merge_equalities",
    "BasicSolution",
    "DualityCertificate",
    "Crosscheck",
    "Artefact",
    "TruncatedValues",
    "frozen_copy",
]


def frozen_copy(record, changes: Mapping[str, object]):
    """``dataclasses.replace(record, **changes)`` for a frozen dataclass whose fields are
    its whole state and that checks nothing in ``__post_init__`` (the results and their
    parts): a copy of its ``__dict__``, not a second ``__init__`` (1 µs against 10 for a
    result of 27 fields: a small model's solve replaces its result twice). An unknown
    field is a ``TypeError``, as ``dataclasses.replace`` raises.

    Examples
    --------
    >>> info = SolverInfo("pi", "converged")
    >>> frozen_copy(info, {"route": "chosen"}).route, info.route
    ('chosen', '')
    """
    unknown = changes.keys() - record.__dataclass_fields__.keys()
    if unknown:
        raise TypeError(f"{type(record).__name__} has no field {', '.join(sorted(unknown))}")
    copy = object.__new__(type(record))
    copy.__dict__.update(record.__dict__)
    copy.__dict__.update(changes)
    return copy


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
    #: which route :func:`secopt.solve` took and why (``method=`` given, or the default's
    #: choice by structure and size: :mod:`secopt.solvers.default_route`)
    route: str = ""

    def with_stats(self, **extra) -> SolverInfo:
        """The same record with ``extra`` added to (or replacing entries of) ``stats``."""
        return frozen_copy(self, {"stats": {**self.stats, **extra}})

    def with_route(self, why: str) -> SolverInfo:
        """The same record, saying which route ran and why."""
        return frozen_copy(self, {"route": why})


@dataclasses.dataclass(frozen=True)
class Bound:
    """One bound of a constraint: ``metric sense bound`` with its multiplier; ``sense`` is
    ``"<="``, ``">="`` or ``"=="`` (an equality, one signed multiplier).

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
        """``bound - value`` for ``<=``, ``value - bound`` for ``>=`` and ``-|value - bound|``
        for ``==`` (negative: violated)."""
        v = self.value if value is None else value
        if self.sense == "==":
            return -abs(v - self.bound)
        return self.bound - v if self.sense == "<=" else v - self.bound


def merge_equalities(bounds) -> tuple[Bound, ...]:
    """One :class:`Bound` per equality: the rows ``m <= b`` and ``m >= b`` of a constraint
    with ``at_most == at_least`` become ``m == b`` with one multiplier, the signed shadow
    price ``mu_le - mu_ge`` (raising ``b`` by ``d`` improves the optimum by about
    ``multiplier * d``; negative: it worsens it). Other bounds are kept as they are.

    Examples
    --------
    >>> le = Bound("x", "<=", 1.0, 1.0, 0.0, True)
    >>> ge = Bound("x", ">=", 1.0, 1.0, 2.5, True)
    >>> merge_equalities([le, ge])[0].sense, merge_equalities([le, ge])[0].multiplier
    ('==', -2.5)
    """
    out: list[Bound] = []
    for b in bounds:
        prev = out[-1] if out else None
        if (
            prev is not None
            and b.sense == ">="
            and prev.sense == "<="
            and (prev.metric, prev.bound) == (b.metric, b.bound)
        ):
            lp = None
            if prev.lp_multiplier is not None or b.lp_multiplier is not None:
                lp_le = prev.multiplier if prev.lp_multiplier is None else prev.lp_multiplier
                lp_ge = b.multiplier if b.lp_multiplier is None else b.lp_multiplier
                lp = lp_le - lp_ge
            out[-1] = dataclasses.replace(
                prev,
                sense="==",
                multiplier=prev.multiplier - b.multiplier,
                active=prev.active or b.active,
                lp_multiplier=lp,
            )
            continue
        out.append(b)
    return tuple(out)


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
    """``D(mu) = min_pi L(pi, mu)`` by policy iteration on the Lagrangian, against the
    primal value."""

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
