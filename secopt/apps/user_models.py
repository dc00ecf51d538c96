"""``secopt solve`` of a formulation that names a builder of a user's model.

The file's ``model.builder`` and ``[model.args]`` make the MDP (:mod:`secopt.io.builder`);
:func:`secopt.solve` solves it under the file's criterion, and the generic report or JSON
(:mod:`secopt.io.generic`) is printed.
"""

from __future__ import annotations

from pathlib import Path

from secopt.base.errors import InputError

__all__ = ["solve_user"]


def solve_user(args, data) -> int:
    """``secopt solve`` of a file with ``model.builder`` (secopt.io.builder)."""
    from secopt.io.builder import to_user_formulation

    for flag, value in (("--stage", args.stage), ("--compare-known", args.compare_known)):
        if value:
            raise InputError(f"{flag} applies to the paper's models, not to model.builder")
    form = to_user_formulation(data, Path(args.file).parent)
    res = form.solve(args.method)
    if args.json:
        from secopt.io.contract import print_json

        print_json(res.to_dict())
        return 0
    title = form.name + (f" — {form.description}" if form.description else "")
    print(res.summary(title=title))
    return 0
