"""Answers that hold a value per state: the discounted criterion's.

:class:`DiscountedResult` is a :class:`~secopt.solvers.result.Result` with the policy
``policy[s, a]`` and the discounted ``values`` of every state
(:mod:`secopt.solvers.discounted.methods`); its report and JSON live in
:mod:`secopt.io.generic`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.mdp.core import MDP
from secopt.solvers.parts import Bound, Crosscheck, DualityCertificate
from secopt.solvers.result import Result, randomized_states

__all__ = ["DiscountedResult"]


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class DiscountedResult(Result):
    """Discounted answer: :math:`\\min_\\pi E^\\pi \\sum_{t \\ge 0} \\beta^t c(s_t, \\nu_t)`.

    Attributes
    ----------
    objective, metrics
        Discounted totals from the initial distribution (``objective`` is the weighted sum).
    model : MDP
    discount : float
    policy : (S, n_actions) ndarray
        Stationary action probabilities (deterministic without constraints).
    values : (S,) ndarray
        The objective's discounted total from every state, :math:`v_\\pi`.
    occupation : (L,) ndarray or None
        Discounted state-action frequencies from the initial distribution (LP).
    bounds : tuple of Bound
        One per constraint bound row, with its multiplier.
    certificate : DualityCertificate or None
        Constrained answers: the Lagrangian dual at the multipliers, by policy iteration.
    """

    model: MDP = dataclasses.field(repr=False)
    discount: float
    policy: np.ndarray
    values: np.ndarray
    occupation: np.ndarray | None = None
    bounds: tuple[Bound, ...] = ()
    certificate: DualityCertificate | None = None
    crosscheck: Crosscheck | None = None

    @property
    def randomized_states(self) -> int:
        """States with positive discounted frequency where the policy randomizes."""
        if self.occupation is None:
            return 0
        mass = np.bincount(self.model.state_of, self.occupation, self.model.n_states)
        return int(randomized_states(self.policy, mass).size)

    def _repr_fields(self) -> str:
        return f", discount={self.discount}"
