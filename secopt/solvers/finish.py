r"""The last word on a result: the model's extensions finish what the core solved.

The core solves a finite model exactly; what the model *stands for* may say more. A
domain attaches typed extensions to its models (:attr:`secopt.mdp.core.MDP.extensions`)
and registers, per extension type, a finisher with :func:`finish_with`::

    @finish_with.register(MyExtension)
    def _(extension, model, result, objective, constraints, notes):
        return result.replace(...)          # a status, notes, untruncated values

The estimation domain's extension (:mod:`secopt.models.annotate`) is how a truncated
counter model gets the paper's statuses: ``diverges`` where eq. (13)
(stability_condition) fails for a penalised error, ``unbounded`` by Theorem 3.4
(infinite_horizon_unbounded_thm), with the truncated values kept as an artefact. So
``solve_lp(known_model(...), ...)`` returns the same status as ``Problem.solve``.

Which solve finishes
    Only the outermost public solve (:func:`finishes` on ``solve_lp``, ``solve_rvi``,
    ``solve_pi``, :func:`secopt.solve` and the registry's ``run``): the solves a method
    makes inside another (the Lagrangian RVI of a duality certificate, the cross-checks
    of ``all``, the larger truncations a finisher solves to show an artefact) run in
    :func:`inner` and are not finished, so a finisher never recurses and an answer is
    finished once.

Late binding
    A finisher lives in its domain, above the core; the package facade names its module
    as a provider of ``"finishers"`` (:mod:`secopt.base.providers`) and the first finish
    of such a model imports it.
"""

from __future__ import annotations

import contextvars
import functools
import inspect
from collections.abc import Callable

from secopt.base import providers

__all__ = ["finish", "finish_with", "finishes", "inner", "outermost"]

#: how many public solves are running in this context (0: none)
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("secopt_solve_depth", default=0)


def outermost() -> bool:
    """``True`` outside every public solve (the call is the user's own)."""
    return _DEPTH.get() == 0


class inner:  # noqa: N801 - used as a function: ``with inner():``
    """Run solves inside another: their results are not finished (module docstring). A
    plain context manager, not a generator's: every public solve enters one."""

    def __enter__(self) -> None:
        self._token = _DEPTH.set(_DEPTH.get() + 1)

    def __exit__(self, *exc) -> None:
        _DEPTH.reset(self._token)


@functools.singledispatch
def finish_with(extension, model, result, objective, constraints, notes):
    """Finish ``result`` by ``extension`` (implemented per extension type by its domain)."""
    if providers.load("finishers"):  # the first finish: import the registered finishers
        return finish_with(extension, model, result, objective, constraints, notes)
    raise TypeError(
        f"no finisher for the model extension {type(extension).__name__}; register one "
        "with secopt.solvers.finish.finish_with.register"
    )


def finish(model, result, objective, constraints=(), notes=()):
    """``result`` finished by each extension of ``model`` in turn (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import MDP, Objective, solve_pi
    >>> m = MDP.from_arrays(np.ones((1, 2, 2)) / 2, {"cost": np.array([[1.0], [3.0]])})
    >>> r = solve_pi(m, Objective({"cost": 1}))
    >>> finish(m, r, Objective({"cost": 1})) is r   # no extensions: unchanged
    True
    """
    with inner():
        for extension in getattr(model, "extensions", ()):
            result = finish_with(
                extension, model, result, objective, tuple(constraints), tuple(notes)
            )
    return result


def finishes(parts: Callable[[dict], tuple]) -> Callable:
    """Decorate a public solve: it finishes its result when it is the outermost solve.

    ``parts`` maps the call's bound arguments to ``(model, objective, constraints)``;
    ``fn``'s first parameter is the model, and a model without extensions is its own
    answer (its call is not bound: a small model's solve is a few hundred µs).
    """

    def decorate(fn: Callable) -> Callable:
        signature = inspect.signature(fn)
        first = next(iter(signature.parameters))

        @functools.wraps(fn)
        def solve(*args, **kwargs):
            outermost = _DEPTH.get() == 0
            with inner():
                result = fn(*args, **kwargs)
            model = args[0] if args else kwargs.get(first)
            if not outermost or not getattr(model, "extensions", ()):
                return result
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            model, objective, constraints = parts(bound.arguments)
            return finish(model, result, objective, constraints)

        return solve

    return decorate


def model_objective_constraints(arguments: dict) -> tuple:
    """:func:`finishes`' ``parts`` for ``solve(model, objective, constraints=(), ...)``."""
    constraints = arguments.get("constraints", ())
    if not isinstance(constraints, (tuple, list)):
        constraints = (constraints,)
    return arguments["model"], arguments["objective"], tuple(constraints)
