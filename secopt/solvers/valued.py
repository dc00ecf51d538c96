"""Answers that hold a value per state: the discounted criterion's and the total until a target.

* :class:`DiscountedResult` is a :class:`~secopt.solvers.result.Result` with the policy
  ``policy[s, a]`` and the discounted ``values`` of every state
  (:mod:`secopt.solvers.discounted.methods`);
* :class:`TotalResult` (expected total until a target, ``until=``): ``policy[s, a]``, the
  ``values`` until the target and the ``infinite_states``
  (:mod:`secopt.solvers.total.methods`).

Both have ``sigma`` (the action per state of a deterministic policy). Their reports and
JSON live in :mod:`secopt.io.generic`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.mdp.core import MDP
from secopt.solvers.parts import Bound, Crosscheck, DualityCertificate
from secopt.solvers.result import Result, SigmaMixin, randomized_states

__all__ = ["DiscountedResult", "TotalResult"]


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class _PolicyValues(SigmaMixin, Result):
    """What both results hold: the model, a stationary policy, a value per state, and the
    LP's occupation, bounds, certificate and cross-check (see each subclass)."""

    model: MDP = dataclasses.field(repr=False)
    policy: np.ndarray
    values: np.ndarray
    occupation: np.ndarray | None = None
    bounds: tuple[Bound, ...] = ()
    certificate: DualityCertificate | None = None
    crosscheck: Crosscheck | None = None

    @property
    def randomized_states(self) -> int:
        """States with positive occupation (discounted frequency, expected visits) where
        the policy randomizes."""
        if self.occupation is None:
            return 0
        mass = np.bincount(self.model.state_of, self.occupation, self.model.n_states)
        return int(randomized_states(self.policy, mass).size)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class DiscountedResult(_PolicyValues):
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

    discount: float

    def _repr_fields(self) -> str:
        return f", discount={self.discount}"


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class TotalResult(_PolicyValues):
    r"""Expected total until a target, :math:`\min_\pi E^\pi \sum_{t < \tau} c(s_t, \nu_t)`
    with :math:`\tau` the first visit of the target (:mod:`secopt.solvers.total.methods`).

    Attributes
    ----------
    objective, metrics
        Expected totals until the target from the initial distribution; ``inf`` where the
        start may miss it (a path that never reaches the target counts as ``+inf``).
    model : MDP
    target : (S,) bool ndarray
        The target states (``until=``).
    policy : (S, n_actions) ndarray
        Stationary action probabilities (deterministic without constraints).
    values : (S,) ndarray
        The objective's total until the target from every state (0 on the target,
        ``inf``, or ``-inf`` for a maximisation's minimised negation, where infinite).
    infinite_states : (k,) int ndarray
        The states of infinite value (module docstring of the methods).
    occupation : (L,) ndarray or None
        Expected visits of each pair from the LP's weights (LP).
    bounds, certificate, crosscheck
        As for :class:`DiscountedResult`.
    """

    target: np.ndarray
    infinite_states: np.ndarray

    def _repr_fields(self) -> str:
        return f", targets={int(self.target.sum())}"
