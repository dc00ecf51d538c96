r"""What the paper's theory says about a problem before any MDP is built.

:func:`classify` decides, once per solve, whether a problem has a finite optimum:

Divergence, eq. (13) (stability_condition)
    If :math:`A` is unstable and :math:`\lambda \le 1 - 1/\rho(A)^2`, every policy has
    :math:`E[\mathrm{tr}\,P_{k|k}] = \infty` (even "always transmit"); an objective that
    penalises ``estimation_error`` then has no finite value: status ``"diverges"``.

Unboundedness, Theorem 3.4 (infinite_horizon_unbounded_thm)
    If :math:`A` is unstable and :math:`\lambda > 1 - 1/\rho(A)^2`, the threshold policies
    "transmit iff :math:`n \ge t`" keep :math:`E[\mathrm{tr}\,P]` finite, while for
    :math:`t` large enough that eq. (14) (lambda_e_condition_infinite_horizon) holds,
    :math:`E[\mathrm{tr}\,P_e] = \infty`. An objective that rewards ``eavesdropper_error``
    is therefore unbounded below: without constraints always; with constraints when
    that witness threshold policy meets every one of them (its metrics are evaluated
    exactly, :func:`secopt.plant.threshold.evaluate_threshold`) and none bounds
    ``eavesdropper_error`` from above. Status ``"unbounded"``.

Otherwise the status is ``"optimal"`` (a finite optimum exists; whether a truncated
model approximates it is the solvers' and the truncation report's business).
"""

from __future__ import annotations

import dataclasses

from secopt.base.paper import cite
from secopt.plant.channel import Channel
from secopt.plant.objective import Constraint, Objective
from secopt.plant.system import System
from secopt.plant.threshold import evaluate_threshold, min_threshold_unbounded

__all__ = ["Classification", "classify", "diverges", "unbounded_witness"]


@dataclasses.dataclass(frozen=True)
class Classification:
    """The theory's verdict on a problem.

    Attributes
    ----------
    status : str
        ``"optimal"`` (a finite optimum exists), ``"diverges"`` or ``"unbounded"``.
    reason : str
        Why, citing the paper (empty for ``"optimal"``).
    witness_threshold : int or None
        For ``"unbounded"``: the threshold ``t`` of the witness policy "transmit iff
        ``n >= t``" (``None`` when any threshold policy witnesses it).
    """

    status: str
    reason: str = ""
    witness_threshold: int | None = None

    @property
    def ordinary(self) -> bool:
        """``True`` if the problem has a finite optimum."""
        return self.status == "optimal"


def diverges(system: System, channel: Channel, objective: Objective) -> bool:
    """Every policy has infinite long-run cost: eq. (13) fails and ``estimation_error`` is penalised."""
    unstable_est = system.is_unstable and channel.reception <= system.critical_reception()
    return bool(unstable_est and objective.penalises("estimation_error"))


def unbounded_witness(
    system: System, channel: Channel, objective: Objective, constraints: tuple[Constraint, ...]
) -> tuple[bool, int | None]:
    """Whether Theorem 3.4 makes the problem unbounded below, and the witness threshold."""
    if not (system.is_unstable and channel.reception > system.critical_reception()):
        return False, None
    if not objective.rewards("eavesdropper_error"):
        return False, None
    t = min_threshold_unbounded(system, channel)
    if not constraints:
        return True, t
    if t is None:
        return False, None
    if any(c.metric == "eavesdropper_error" and c.at_most is not None for c in constraints):
        return False, None
    ev = evaluate_threshold(system, channel, t)  # exact, no truncation
    for c in constraints:
        if c.metric != "eavesdropper_error" and not c.holds(ev.metrics[c.metric], rtol=1e-9):
            return False, None
    return True, t


def classify(
    system: System,
    channel: Channel,
    objective: Objective,
    constraints: tuple[Constraint, ...] = (),
) -> Classification:
    """Classify a problem by the paper's theory (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> classify(s, Channel(0.6, 0.6), Objective.trace_tradeoff(0.7)).status
    'unbounded'
    >>> classify(s, Channel(0.6, 0.6), Objective.information_tradeoff(0.7)).status
    'optimal'
    """
    if diverges(system, channel, objective):
        return Classification(
            "diverges",
            f"the stability condition {cite('stability_condition')} fails: reception "
            f"{channel.reception:g} <= 1 - 1/rho(A)^2 = {system.critical_reception():.6g}, so "
            "every policy has infinite E[tr P]",
        )
    yes, t = unbounded_witness(system, channel, objective, constraints)
    if yes:
        if constraints:
            why = (
                f"the threshold policy t={t} meets every constraint and has E[tr P_e] = "
                f"infinity by {cite('lambda_e_condition_infinite_horizon')}"
            )
        else:
            why = "threshold policies keep E[tr P] bounded while E[tr P_e] -> infinity"
        return Classification(
            "unbounded",
            "unbounded below: A is unstable and reception > 1 - 1/rho(A)^2, and "
            f"{why} ({cite('infinite_horizon_unbounded_thm')})",
            t,
        )
    return Classification("optimal")
