"""The paper's metric names (docs/conventions.md, "Metrics").

Every model of the estimation domain has ``estimation_error`` (:math:`E[\\mathrm{tr}\\,P_k]`),
``eavesdropper_error`` (:math:`E[\\mathrm{tr}\\,P_{e,k}]`), ``information`` (the
information leaked to the eavesdropper, built on the directed information of eq. (19),
directed_mutual_info) and
``transmission_rate``; models with power levels also have ``energy`` (expected power
per step, :mod:`secopt.plant.link`). An :class:`~secopt.mdp.objective.Objective` takes any
metric name; the paper's formulation files and commands take these (:func:`check_metric`).
"""

from __future__ import annotations

from secopt.base import validate

__all__ = ["METRICS", "PAPER_METRICS", "check_metric"]

#: the paper's metrics, which every model has, in report order (public contract)
PAPER_METRICS: tuple[str, ...] = (
    "estimation_error",
    "eavesdropper_error",
    "information",
    "transmission_rate",
)
#: every metric name: the paper's and ``energy`` (expected power per step; models with power
#: levels only)
METRICS: tuple[str, ...] = (*PAPER_METRICS, "energy")


def check_metric(name, where: str) -> str:
    """Return ``name`` if it is one of the paper's metrics (:data:`METRICS`), else raise
    :class:`InputError` naming ``where``. For the paper's formulations and models only: an
    :class:`Objective` or :class:`Constraint` takes any metric name, and the model it is
    solved on checks that it has that metric."""
    return validate.choice(name, where, METRICS)
