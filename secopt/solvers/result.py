"""Frozen result objects returned by every solver (never printed by the solver)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

__all__ = ["SolveResult", "STATUSES"]

#: status values and their meaning (cvxpy-style status table)
STATUSES: Mapping[str, str] = {
    "optimal": "solved to the stated tolerance; objective is the exact value of the policy",
    "infeasible": "no policy meets the constraints",
    "unbounded": "the objective has no finite optimum as the truncation grows (a theorem)",
    "diverges": "every policy has an infinite long-run estimation error",
}


@dataclasses.dataclass(frozen=True, eq=False)
class SolveResult:
    """Solution of an average-cost problem on a truncated model.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES`.
    method : str
        ``"lp"``, ``"rvi"``, ``"dp"`` or ``"all"``.
    objective : float
        Exact long-run average of the objective under ``policy`` (for ``"unbounded"``
        the truncated value, which is not the answer).
    metrics : dict
        Long-run averages of every metric under ``policy``.
    policy : (S, n_actions) ndarray
        Stationary action probabilities; ``policy[s, 1]`` is the transmit probability.
    occupation : ndarray or None
        LP occupation measure ``x(s, ν)`` over state-action pairs.
    values : ndarray or None
        RVI relative values ``h(s)`` (``h(start) = 0``).
    converged : bool
    iterations : int
    randomized_states : int
        Recurrent states with ``0 < transmit probability < 1``.
    boundary_mass : float
        Long-run mass of the truncation boundary (SPEC.md §2).
    distribution : ndarray
        Long-run state distribution under ``policy``.
    solver_stats : dict
        Solver name, status, timings and raw numbers (LP value, gain bounds, ...).
    model : MDP
        The model solved.
    notes : tuple of str
        Human-readable diagnostics (truncation, unboundedness, ties).
    extra : dict
        Method-specific data (multipliers, crosscheck, ...).
    """

    status: str
    method: str
    objective: float
    metrics: dict
    policy: np.ndarray
    occupation: np.ndarray | None
    values: np.ndarray | None
    converged: bool
    iterations: int
    randomized_states: int
    boundary_mass: float
    distribution: np.ndarray
    solver_stats: dict
    model: object = dataclasses.field(repr=False)
    notes: tuple = ()
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def transmit_probability(self) -> np.ndarray:
        """Transmit probability per state (``policy[:, 1]``)."""
        return self.policy[:, 1]

    def grid(self) -> np.ndarray:
        """Known model: transmit probabilities as an ``(N+1, N+1)`` array ``[n, n_e]``."""
        N = self.model.info["N"]
        return self.transmit_probability.reshape(N + 1, N + 1)

    def replace(self, **changes) -> SolveResult:
        return dataclasses.replace(self, **changes)
