"""Which route :func:`secopt.solve` takes and why: ``result.solver.route``.

A method asked for runs as asked. Otherwise the criterion's default rule
(:func:`secopt.solvers.table.default_method`) picks it, except for an unconstrained
average-cost or discounted solve of a model that prefers no method, whose route is
chosen by the model's structure and size (:mod:`secopt.solvers.default_route`).
"""

from __future__ import annotations

from collections.abc import Mapping

from secopt.solvers.table import Task, default_method

__all__ = ["chooses_route", "route_reason"]


def chooses_route(task: Task, name: str | None, options: Mapping) -> bool:
    """Whether the default picks its route by the model's structure and size
    (:mod:`secopt.solvers.default_route`): an unconstrained average-cost or discounted
    solve of an MDP that prefers no method, with no method or option given."""
    return (
        name is None
        and not options
        and task.criterion in ("average", "discounted")
        and not task.constraints
        and task.kind is None
        and task.model.hint("preferred_method") is None
    )


def route_reason(task: Task, name: str | None) -> str:
    """Why the method of ``task`` runs (``result.solver.route``) where no choice by
    structure is made: it was asked for, or the criterion's default rule chose it."""
    if name is not None:
        return f"method {name!r} as asked"
    chosen = default_method(task)
    if task.criterion == "finite":
        return "the finite-horizon default: backward induction"
    if task.constraints:
        return f"the default with constraints: {chosen!r} (the occupation-measure LP)"
    preferred = task.model.hint("preferred_method") if task.criterion == "average" else None
    if preferred is not None and preferred == chosen:
        return f"the model's preferred method {chosen!r}"
    if preferred is not None:
        return (
            f"{chosen!r}: the model prefers {preferred!r}, past its limit at "
            f"{task.model.n_states:,} states"
        )
    return f"the {task.criterion} default {chosen!r}"
