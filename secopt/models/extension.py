"""The estimation domain's extension of its MDPs: what a truncated counter model stands for.

:func:`~secopt.models.known.known_model` and :func:`~secopt.models.unknown.unknown_model`
attach an :class:`EstimationExtension` (:attr:`secopt.mdp.core.MDP.extensions`): the
system and the link the model was built from, the eavesdropper's information pattern,
how to build the same model at another truncation, and the counters' data the core does
not know: the truncation level, its boundary, which actions transmit, a resetting action
per state and how each counter continues beyond the truncation (the tails,
:mod:`secopt.models.tails`). Its finisher (:mod:`secopt.models.annotate`) gives the answers
of the core's solvers the paper's statuses and the estimation result
(:class:`secopt.models.results.EstimationResult`, :mod:`secopt.solvers.finish`).

Hooks the core calls (by name, :meth:`secopt.mdp.core.MDP.hint`)
    ``metric_values(model, policy, evaluation)``
        the policy's metrics on the untruncated model, with a status per metric
        (:func:`secopt.models.tails.untruncated`);
    ``initial_actions``
        the start of policy iteration: in each state an action that resets the counters,
        so the first policy is unichain.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Objective
from secopt.models.tails import untruncated
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.system import System

__all__ = ["EstimationExtension", "estimation", "without_tails", "TIE_BREAK", "REBUILT_KEPT_STATES"]

#: largest model :meth:`EstimationExtension.rebuilt` keeps (a few MB)
REBUILT_KEPT_STATES = 20_000

#: how a degenerate constrained optimum is made canonical (:mod:`secopt.solvers.average.cmdp.face`):
#: among equally good designs, the least own error, then the least leak, then the
#: largest eavesdropper error, then the fewest transmissions, then the least energy
TIE_BREAK: tuple[Objective, ...] = (
    Objective({"estimation_error": 1.0}),
    Objective({"information": 1.0}),
    Objective({"eavesdropper_error": -1.0}),
    Objective({"transmission_rate": 1.0}),
    Objective({"energy": 1.0}),
)


@dataclasses.dataclass(frozen=True, eq=False)
class EstimationExtension:
    """The plant behind a truncated counter model (module docstring).

    Attributes
    ----------
    system : System
    channel : Channel or MarkovChannel
    eavesdropper : ``"known"`` or ``"unknown"``
    rebuild : callable
        ``rebuild(N)``: the same model truncated at ``N`` (to show that a truncated
        optimum moves with ``N``).
    exact_horizon : int or None
        Solver hint (:meth:`secopt.mdp.core.MDP.hint`): the most decisions from the start
        that no counter is clipped in (the receiver's counter range).
    kkt_method : str or None
        Solver hint: Clarabel's KKT factorisation for the model (faer where the factors
        fill in, the unknown eavesdropper; :mod:`secopt.solvers.average.lp`, "Factorisation").
    tie_break : tuple of Objective
        Solver hint: the canonical vertex of a degenerate constrained optimum
        (:data:`TIE_BREAK`).
    coarsen : callable or None
        Solver hint: ``coarsen(level, mass_tol, previous)``, a smaller truncation of the
        model (an aggregation for belief models) for the LP by successive truncations
        (:mod:`secopt.solvers.average.successive`), or ``None``.
    lu_ordering : str or None
        Solver hint: the elimination order of the sparse solves (:mod:`secopt.mdp.linalg`,
        "Orderings"; ``"rcm"`` for belief models, whose states jump across the index).
    preferred_method : str
        Solver hint: the default average-cost method (:func:`secopt.solvers.table.default_method`):
        ``"lp"``, whose successive truncations are the fast exact route at large N.
    multichain_lp : bool
        Solver hint: whether the LP may fall back to the multichain LP
        (:mod:`secopt.solvers.average.routes`): not on these models, whose costs span
        1e40, which that unscaled LP cannot resolve.
    truncation : int
        Truncation level ``N`` of the counters.
    boundary : (S,) float array
        Weight of each state on the truncation boundary (``n = N`` or ``n_e = N``; for
        beliefs, the mass on the last component); :meth:`boundary_mass` is its average.
    transmitting : tuple of bool
        Whether each action transmits (:meth:`transmit_probability`).
    reset_action : (S,) int array
        In each state, an action that resets the counters with positive probability: a
        policy taking it everywhere is unichain (the hint ``initial_actions``).
    params : object
        The builder's parameters (system, channel, covariance chain, beliefs ...), a
        frozen dataclass documented by the builder.
    tails : tuple of CounterTail
        How each truncated counter continues beyond ``N`` (:mod:`secopt.models.tails`;
        empty: the model's own metrics are the answer).
    """

    system: System
    channel: Channel | MarkovChannel
    eavesdropper: str
    rebuild: Callable
    exact_horizon: int | None = None
    kkt_method: str | None = None
    tie_break: tuple[Objective, ...] = TIE_BREAK
    coarsen: Callable | None = None
    lu_ordering: str | None = None
    preferred_method: str = "lp"
    multichain_lp: bool = False
    truncation: int | None = None
    boundary: np.ndarray | None = None
    transmitting: tuple[bool, ...] = ()
    reset_action: np.ndarray | None = None
    params: object = None
    tails: tuple = ()
    #: models rebuilt at another truncation, kept while small (:meth:`rebuilt`)
    _rebuilt: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def rebuilt(self, N: int):
        """``rebuild(N)``, kept for the next call while it has at most
        :data:`REBUILT_KEPT_STATES` states (a sweep solves one model many times, and a
        boundary-mass answer is checked at 2N each time)."""
        model = self._rebuilt.get(N)
        if model is None:
            model = self.rebuild(N)
            if model.n_states <= REBUILT_KEPT_STATES:
                self._rebuilt[N] = model
        return model

    def __post_init__(self):
        S = None if self.boundary is None else np.shape(self.boundary)[0]
        if self.reset_action is not None and np.shape(self.reset_action) != (S,):
            raise InputError(
                f"EstimationExtension.reset_action must have shape ({S},) like the boundary, "
                f"found {np.shape(self.reset_action)}"
            )

    @property
    def family(self) -> str:
        """The model family: the eavesdropper's pattern (``"known"``, ``"unknown"``)."""
        return self.eavesdropper

    @property
    def initial_actions(self) -> np.ndarray | None:
        """Hint: policy iteration starts from the resetting actions (module docstring)."""
        return self.reset_action

    def metric_values(self, model: MDP, policy: np.ndarray, evaluation):
        """Hint: the policy's metrics on the untruncated model, each with its status
        (:func:`secopt.models.tails.untruncated`)."""
        return untruncated(model, policy, evaluation, self.tails)

    def transmit_probability(self, policy: np.ndarray) -> np.ndarray:
        """Per state (and leading axes), the probability of a transmitting action."""
        return np.asarray(policy, dtype=float) @ np.asarray(self.transmitting, dtype=float)

    def boundary_mass(self, distribution: np.ndarray) -> float:
        """Long-run mass of the truncation boundary under ``distribution``."""
        return float(np.asarray(distribution, dtype=float) @ self.boundary)

    @property
    def markov(self) -> bool:
        """Whether the link is a :class:`MarkovChannel` (Markov states or power levels)."""
        return isinstance(self.channel, MarkovChannel)


def estimation(model: MDP) -> EstimationExtension | None:
    """The :class:`EstimationExtension` of ``model``, ``None`` for a user's model.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import MDP
    >>> estimation(MDP.from_arrays(np.ones((1, 2, 2)) / 2, {"c": [[1.0], [2.0]]})) is None
    True
    """
    return next((e for e in model.extensions if isinstance(e, EstimationExtension)), None)


def without_tails(model: MDP) -> MDP:
    """``model`` whose metrics need no evaluation beyond its truncation (a coarse model of
    successive truncations: only its policy and law are used)."""
    exts = tuple(
        dataclasses.replace(e, tails=()) if isinstance(e, EstimationExtension) else e
        for e in model.extensions
    )
    return dataclasses.replace(model, extensions=exts)
