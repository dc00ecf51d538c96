"""The estimation domain's extension of its MDPs: what a truncated counter model stands for.

:func:`~secopt.models.known.known_model` and :func:`~secopt.models.unknown.unknown_model`
attach an :class:`EstimationExtension` (:attr:`secopt.mdp.core.MDP.extensions`): the
system and the link the model was built from, the eavesdropper's information pattern
and how to build the same model at another truncation. Its finisher
(:mod:`secopt.models.annotate`) gives the answers of the core's solvers the paper's
statuses (:mod:`secopt.solvers.finish`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from secopt.mdp.objective import Objective
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.system import System

__all__ = ["EstimationExtension", "TIE_BREAK", "REBUILT_KEPT_STATES"]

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

    @property
    def markov(self) -> bool:
        """Whether the link is a :class:`MarkovChannel` (Markov states or power levels)."""
        return isinstance(self.channel, MarkovChannel)
