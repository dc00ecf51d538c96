"""Formulation files for a user's model: ``[model] builder = "package.module:function"``.

A file whose ``[model]`` table names a ``builder`` poses a user's MDP instead of the
paper's plant (docs/formulations.md, "Your own model")::

    name = "machine-replacement"
    [model]
    builder = "mypackage.models:machine_replacement"   # returns a secopt.MDP
    [model.args]                                       # keyword arguments of the builder
    wear = 4
    [objective]
    minimize = { cost = 1.0 }
    [[constraint]]
    metric = "downtime"
    at_most = 0.1
    [solve]
    method = "lp"          # optional: the criterion's exact default otherwise
    discount = 0.9         # optional: the discounted criterion
    horizon = 5            # optional: a finite horizon
    until = "goal"         # optional: the expected total until the model's label "goal"

The builder is imported with :func:`importlib.import_module`, or, when its module part is
a ``.py`` path (``"models.py:machine_replacement"``), loaded from that file relative to the
formulation file; either way the file runs that code, as a Python script would. It is
called with ``[model.args]`` and it must return an
:class:`~secopt.mdp.core.MDP`. :func:`secopt.solve` then solves it, and the report is the
generic one of :mod:`secopt.io.generic`. ``--set model.args.wear=6`` overrides an argument.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import traceback
from pathlib import Path

from secopt.base import validate
from secopt.base.errors import InputError, UnknownKeyError, UserCodeError
from secopt.io.formulation import check_keys, objective_table
from secopt.mdp.core import MDP
from secopt.mdp.objective import Constraint, Objective
from secopt.solvers.solve import solve

__all__ = ["is_builder", "UserFormulation", "to_user_formulation", "check_sweep_key"]

_TOP = {"name", "description", "model", "objective", "constraint", "solve"}
_MODEL = {"builder", "args"}
_SOLVE = {"method", "discount", "horizon", "until"}


def is_builder(data: dict) -> bool:
    """Whether a parsed formulation poses a user's model (``model.builder``)."""
    return isinstance(data.get("model"), dict) and "builder" in data["model"]


@dataclasses.dataclass(frozen=True, eq=False)
class UserFormulation:
    """A user's model with its objective, constraints and criterion, ready to solve."""

    name: str
    description: str
    model: MDP
    objective: Objective
    constraints: tuple[Constraint, ...]
    discount: float | None
    horizon: int | None
    method: str | None
    until: str | None = None

    def solve(self, method: str | None = None):
        """:func:`secopt.solve` with the file's criterion (``method`` overrides the file's)."""
        return solve(
            self.model,
            self.objective,
            self.constraints,
            discount=self.discount,
            horizon=self.horizon,
            until=self.until,
            method=method or self.method,
        )


def _user_failure(spec: str, what: str, exc: BaseException, path: str | None) -> UserCodeError:
    """One line naming the builder and the user's exception, with the line of the user's
    file where it was raised; the traceback kept for ``--traceback``."""
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if path is not None and f.filename == path]
    if isinstance(exc, SyntaxError):
        where = ""  # its message names the line
    else:
        where = f" (line {mine[-1].lineno})" if mine else ""
    if isinstance(exc, SystemExit):
        text = f"called exit({exc.code!r})"
    elif isinstance(exc, KeyboardInterrupt):
        text = "was interrupted (KeyboardInterrupt)"
    else:
        detail = " ".join(str(exc).split())[:300]
        text = f"raised {type(exc).__name__}" + (f": {detail}" if detail else "")
    full = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return UserCodeError(f"model.builder {spec!r}: {what} {text}{where}", full)


def _module(spec: str, module_name: str, base: Path):
    if not module_name.endswith(".py"):
        if module_name.startswith(".") or not all(
            part.isidentifier() for part in module_name.split(".")
        ):
            raise InputError(
                f"model.builder {spec!r}: {module_name!r} is not an absolute module name; "
                "use 'package.module:function' (importable) or 'path/file.py:function' "
                "(relative to the formulation file)"
            )
        try:
            return importlib.import_module(module_name)
        except ImportError as exc:
            raise InputError(
                f"model.builder {spec!r}: cannot import {module_name!r} ({exc})"
            ) from None
        except BaseException as exc:  # the user's module failed while it ran
            raise _user_failure(spec, f"importing {module_name!r}", exc, None) from None
    path = (base / module_name).resolve()
    if not path.is_file():
        raise InputError(f"model.builder {spec!r}: no file {str(path)!r}")
    loader = importlib.util.spec_from_file_location(f"secopt_builder_{path.stem}", path)
    module = importlib.util.module_from_spec(loader)
    try:
        loader.loader.exec_module(module)
    except BaseException as exc:  # syntax errors, NUL bytes, failed imports, exit() ...
        raise _user_failure(spec, f"loading {str(path)!r}", exc, str(path)) from None
    return module


def _build(spec, args, base: Path) -> MDP:
    if (
        not isinstance(spec, str)
        or "\x00" in spec
        or spec.count(":") != 1
        or not all(spec.split(":"))
    ):
        raise InputError(
            "model.builder must be 'package.module:function' or 'path/file.py:function', "
            f"found {validate.describe(spec)}"
        )
    module_name, func_name = spec.split(":")
    module = _module(spec, module_name, base)
    func = getattr(module, func_name, None)
    if not callable(func):
        raise InputError(f"model.builder {spec!r}: {module_name} has no function {func_name!r}")
    try:
        inspect.signature(func).bind(**args)
    except TypeError as exc:
        raise InputError(f"model.args do not fit {spec}: {exc}") from None
    except ValueError:  # no signature to check (a builtin): the call decides
        pass
    try:
        model = func(**args)
    except BaseException as exc:  # the user's function failed
        path = getattr(module, "__file__", None)
        raise _user_failure(spec, f"function {func_name!r}", exc, path) from None
    if not isinstance(model, MDP):
        raise InputError(
            f"model.builder {spec!r} must return a secopt.MDP, found {type(model).__name__}"
        )
    return model


def to_user_formulation(
    data: dict, base: str | Path = ".", model: MDP | None = None
) -> UserFormulation:
    """Validate a parsed builder formulation and build its model (module docstring);
    ``base`` is the folder a ``.py`` builder path is relative to (the file's). A ``model``
    already built from the same ``[model]`` table is used instead of calling the builder
    again (a sweep's points that differ only in the objective or the budgets)."""
    check_keys(data, _TOP, "")
    md = check_keys(data["model"], _MODEL, "model")
    args = validate.mapping(md.get("args", {}), "model.args")
    args = check_keys(args, set(args), "model.args")
    objective = objective_table(data.get("objective", {}))
    raw = data.get("constraint", [])
    if not isinstance(raw, list):
        raise InputError(f"constraint must be an array of tables, found {validate.describe(raw)}")
    constraints = []
    for i, c in enumerate(raw):
        c = check_keys(c, {"metric", "at_most", "at_least"}, f"constraint.{i}")
        constraints.append(
            Constraint(c.get("metric"), at_most=c.get("at_most"), at_least=c.get("at_least"))
        )
    sv = check_keys(data.get("solve", {}), _SOLVE, "solve")
    method = sv.get("method")
    if method is not None:
        validate.instance(method, "solve.method", str)
    discount = sv.get("discount")
    if discount is not None:
        discount = validate.real(
            discount, "solve.discount", minimum=0.0, maximum=1.0, strict_max=True
        )
    horizon = sv.get("horizon")
    if horizon is not None:
        horizon = validate.integer(horizon, "solve.horizon", minimum=1)
    until = sv.get("until")
    if until is not None:
        validate.instance(until, "solve.until", str)
    if model is None:
        model = _build(md["builder"], args, Path(base))
    if until is not None and until not in model.labels:
        have = ", ".join(map(repr, model.labels)) or "none"
        raise InputError(f"solve.until must be a label of the model ({have}), found {until!r}")
    model.check_metrics(list(objective.weights) + [c.metric for c in constraints], "metric")
    return UserFormulation(
        name=str(data.get("name", "")),
        description=str(data.get("description", "")),
        model=model,
        objective=objective,
        constraints=tuple(constraints),
        discount=discount,
        horizon=horizon,
        method=method,
        until=until,
    )


def check_sweep_key(data: dict, key: str) -> None:
    """A swept key of a builder formulation must exist: a ``model.args`` key among the
    file's arguments (a new keyword would reach the builder only as a failed point), any
    other key among the keys of :func:`to_user_formulation`."""
    parts = key.split(".")
    if parts[:2] == ["model", "args"]:
        args = data["model"].get("args", {})
        if len(parts) != 3 or parts[2] not in args:
            raise UnknownKeyError(
                f"unknown key {key!r}: [model.args] has {', '.join(sorted(args)) or 'no keys'}"
            )
