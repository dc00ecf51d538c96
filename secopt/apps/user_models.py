"""``secopt solve`` and ``secopt frontier`` of a formulation that names a builder of a
user's model.

The file's ``model.builder`` and ``[model.args]`` make the MDP (:mod:`secopt.io.builder`);
:func:`secopt.solve` solves it under the file's criterion, and the generic report or JSON
(:mod:`secopt.io.generic`) is printed. ``frontier`` traces the exact average-cost
trade-off of two of the model's metrics under the file's constraints
(:func:`secopt.analysis.frontier.frontier`).
"""

from __future__ import annotations

from pathlib import Path

from secopt.base.errors import InputError

__all__ = ["solve_user", "frontier_inputs"]


def solve_user(args, data) -> int:
    """``secopt solve`` of a file with ``model.builder`` (secopt.io.builder)."""
    from secopt.io.builder import to_user_formulation

    for flag, value in (("--stage", args.stage), ("--compare-known", args.compare_known)):
        if value:
            raise InputError(f"{flag} applies to the paper's models, not to model.builder")
    form = to_user_formulation(data, Path(args.file).parent)
    res = form.solve(args.method)
    if res.status == "infeasible":  # returned by secopt.solve; exit code 3 as for the paper
        from secopt.apps.outcome import infeasible_exit

        return infeasible_exit(res, args.json)
    if args.json:
        from secopt.io.contract import print_json

        print_json(res.to_dict())
        return 0
    title = form.name + (f" — {form.description}" if form.description else "")
    print(res.summary(title=title))
    return 0


def frontier_inputs(args, data):
    """For ``secopt frontier`` of a file with ``model.builder``: the model, the file's
    budgets and the plot's title; ``--x``/``--y`` may be any two of the model's metrics."""
    from secopt.io.builder import to_user_formulation

    form = to_user_formulation(data, Path(args.file).parent)
    if form.discount is not None or form.horizon is not None or form.until is not None:
        what = next(f"solve.{k}" for k in ("discount", "horizon", "until")
                    if getattr(form, k) is not None)  # fmt: skip
        raise InputError(f"frontier applies to the average-cost criterion; remove {what}")
    form.model.check_metrics([args.x], "--x metric")
    form.model.check_metrics([args.y], "--y metric")
    return form.model, form.constraints, form.name
