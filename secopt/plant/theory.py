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

Unboundedness by rewarding the estimation error (the mirror of Theorem 3.4)
    If :math:`A` is unstable and the objective rewards ``estimation_error`` without
    constraints: never transmitting makes :math:`E[\mathrm{tr}\,P] = \infty` while
    ``information`` and ``transmission_rate`` are 0, so unless ``eavesdropper_error`` is
    penalised the problem is unbounded below. If it is penalised and
    :math:`\lambda_e > 1 - 1/\rho(A)^2`, the mirror witness "transmit iff
    :math:`n_e \ge t`" keeps :math:`E[\mathrm{tr}\,P_e]` finite (the eavesdropper's counter
    is reset at rate :math:`\lambda_e` once it reaches :math:`t`) while
    :math:`E[\mathrm{tr}\,P] = \infty` as soon as
    :math:`\lambda < 1 - 1/(\lambda_e \rho(A)^{2(t+1)})`, eq. (14) with the roles of the
    receiver and the eavesdropper exchanged.

Unboundedness under budgets
    Where the witness threshold policy :math:`t` misses a budget (a floor on the
    transmission rate, say), the family "transmit always while :math:`n_e < M`, and iff
    :math:`n \ge t` once :math:`n_e \ge M`" still has :math:`E[\mathrm{tr}\,P_e] = \infty`
    for every :math:`M` (in the region :math:`n_e \ge M`, left only by an overheard
    transmission, it behaves as the threshold policy, whose cycles accumulate an infinite
    expected error by eq. (14)), while its other metrics tend to those of "always
    transmit" as :math:`M \to \infty` (the region's long-run share vanishes). So if
    "always transmit" meets every bound but those on ``eavesdropper_error`` with a margin
    (:data:`WITNESS_MARGIN`), the problem is unbounded too.

Otherwise the status is ``"optimal"``: whether a truncated model approximates the optimum
is for the untruncated evaluation of the returned policy to say (:mod:`secopt.models.tails`);
:class:`secopt.problem.Problem` also reports ``unbounded`` when the returned policy itself,
extended beyond N, has objective ``-inf`` and meets every constraint.
"""

from __future__ import annotations

import dataclasses

from secopt.mdp.objective import Constraint, Objective
from secopt.plant.channel import Channel
from secopt.plant.paper import cite
from secopt.plant.system import System
from secopt.plant.threshold import evaluate_threshold, min_threshold_unbounded

__all__ = [
    "Classification",
    "classify",
    "diverges",
    "unbounded_witness",
    "estimation_reward_witness",
]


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


def diverges(system: System, channel: Channel, objective: Objective) -> str:
    """The metric that is infinite under every policy and penalised by ``objective`` (``""``
    if none): ``estimation_error`` when eq. (13) fails, ``eavesdropper_error`` when its
    mirror (``eavesdrop <= 1 - 1/rho(A)^2``) does."""
    crit = system.critical_reception()
    if system.is_unstable and channel.reception <= crit and objective.penalises("estimation_error"):
        return "estimation_error"
    if (
        system.is_unstable
        and channel.eavesdrop <= crit
        and objective.penalises("eavesdropper_error")
    ):
        return "eavesdropper_error"
    return ""


def estimation_reward_witness(system: System, channel: Channel, objective: Objective) -> str:
    """Why rewarding ``estimation_error`` is unbounded below (``""`` if it is not shown)."""
    if not (system.is_unstable and objective.rewards("estimation_error")):
        return ""
    if not objective.penalises("eavesdropper_error"):
        return (
            "the objective rewards estimation_error and A is unstable: never transmitting "
            "makes E[tr P] infinite while information and transmission_rate are 0"
        )
    if channel.eavesdrop <= system.critical_reception():
        return ""
    t = min_threshold_unbounded(system, Channel(channel.eavesdrop, channel.reception))
    if t is None:
        return ""
    return (
        f"the objective rewards estimation_error and A is unstable: the policy 'transmit iff "
        f"n_e >= {t}' keeps E[tr P_e] finite (eavesdrop > 1 - 1/rho(A)^2) while E[tr P] is "
        f"infinite ({cite('lambda_e_condition_infinite_horizon')} with receiver and "
        "eavesdropper exchanged)"
    )


def unbounded_witness(
    system: System, channel: Channel, objective: Objective, constraints: tuple[Constraint, ...]
) -> tuple[bool, int | None, str]:
    """Whether Theorem 3.4 makes the problem unbounded below, and the witness threshold
    (module docstring, "Unboundedness under budgets") and which witness: ``"threshold"``
    or ``"family"``."""
    if not (system.is_unstable and channel.reception > system.critical_reception()):
        return False, None, ""
    if not objective.rewards("eavesdropper_error"):
        return False, None, ""
    t = min_threshold_unbounded(system, channel)
    if not constraints:
        return True, t, "threshold"
    if t is None:
        return False, None, ""
    if any(c.metric == "eavesdropper_error" and c.at_most is not None for c in constraints):
        return False, None, ""
    ev = evaluate_threshold(system, channel, t)  # exact, no truncation
    if all(
        c.holds(ev.metrics[c.metric], rtol=1e-9)
        for c in constraints
        if c.metric != "eavesdropper_error"
    ):
        return True, t, "threshold"
    if strictly_met_by_always_transmit(system, channel, constraints):
        return True, t, "family"
    return False, None, ""


def strictly_met_by_always_transmit(system, channel, constraints) -> bool:
    """Whether "always transmit" meets every bound but those on ``eavesdropper_error``
    with a margin: then so does "transmit always while n_e < M, and iff n >= t beyond"
    for M large enough (module docstring, "Unboundedness under budgets")."""
    ev = evaluate_threshold(system, channel, 0)
    return all(
        c.holds(ev.metrics[c.metric], rtol=-WITNESS_MARGIN)
        for c in constraints
        if c.metric != "eavesdropper_error"
    )


#: the relative margin by which "always transmit" must meet a bound to witness
#: unboundedness through the family of "Unboundedness under budgets"
WITNESS_MARGIN = 1e-9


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
    metric = diverges(system, channel, objective)
    if metric == "estimation_error":
        return Classification(
            "diverges",
            f"the stability condition {cite('stability_condition')} fails: reception "
            f"{channel.reception:g} <= 1 - 1/rho(A)^2 = {system.critical_reception():.6g}, so "
            "every policy has infinite E[tr P]",
        )
    if metric:
        return Classification(
            "diverges",
            f"eavesdrop {channel.eavesdrop:g} <= 1 - 1/rho(A)^2 = {system.critical_reception():.6g}: "
            "every policy has infinite E[tr P_e], which the objective penalises",
        )
    why = "" if constraints else estimation_reward_witness(system, channel, objective)
    if why:
        return Classification("unbounded", f"unbounded below: {why}")
    yes, t, kind = unbounded_witness(system, channel, objective, constraints)
    if yes:
        if kind == "family":
            why = (
                f"'transmit always while n_e < M, and iff n >= {t} once n_e >= M' has "
                f"E[tr P_e] = infinity for every M by {cite('lambda_e_condition_infinite_horizon')} "
                "and, for M large, meets every constraint, as 'always transmit' does with a "
                "margin"
            )
        elif constraints:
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
