"""The solution methods, in one table: what each applies to, its options, how it runs.

=======  ====================================================  ===========  =======================================
method   applies to                                            constraints  options
=======  ====================================================  ===========  =======================================
``lp``   infinite horizon (default)                            yes          :data:`~secopt.solvers.average.lp.LP_OPTIONS`
``rvi``  infinite horizon                                      no           :data:`~secopt.solvers.average.rvi.RVI_OPTIONS`
``pi``   infinite horizon                                      no           ``max_iter``
``dp``   finite horizon (default), registered model kinds      no           none
``all``  every problem: the methods that apply, cross-checked  yes          none
=======  ====================================================  ===========  =======================================

``all`` on an unconstrained infinite-horizon problem runs LP, RVI and PI and requires
them to agree (:func:`~secopt.solvers.crosscheck.crosscheck`); with constraints it runs
the certified LP (the duality certificate, policy iteration on the Lagrangian, is the independent
check); on a finite horizon it runs DP with its forward check. Options are validated per
method: an unknown or ill-typed option is an :class:`~secopt.base.errors.InputError` naming
it.

Size
    The LP's interior-point factorisation grows much faster than the model
    (:mod:`secopt.solvers.average.lp`, "Size"). Above :data:`~secopt.solvers.average.lp.LP_MAX_STATES`
    states the default method of an unconstrained problem is RVI (exact on the truncated
    model; the result says so in its notes). An explicit ``lp`` on an unconstrained model
    that offers a coarsening (:mod:`secopt.solvers.average.successive`) runs up to
    :data:`~secopt.solvers.average.lp.SUCCESSIVE_LP_MAX_STATES` states: the LP is solved on the
    coarse model, and if that does not decide the answer the LP refuses the full model
    with the advice to use RVI. Otherwise an explicit ``lp`` or ``all``, or a constrained
    problem, is refused with that advice before anything is solved.

Model kinds
    A task's model is an :class:`~secopt.mdp.core.MDP` (kind ``"infinite"`` without a
    horizon, ``"finite"`` with one) or an instance of a type a domain registered with
    :func:`register_kind`: a finite-horizon model with its own backward induction, run by
    ``dp`` and ``all`` and checked against its forward evaluation. The registry imports
    no domain: the estimation domain registers its measurement-word model
    (``sends = "measurement"``) from the module that solves it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Constraint, Objective
from secopt.solvers.average.lp import LP_MAX_STATES, LP_OPTIONS, SUCCESSIVE_LP_MAX_STATES, solve_lp
from secopt.solvers.average.pi import solve_pi
from secopt.solvers.average.rvi import RVI_OPTIONS, solve_rvi
from secopt.solvers.crosscheck import check_forward, crosscheck
from secopt.solvers.finish import finishes
from secopt.solvers.finite.dp import solve_dp
from secopt.solvers.result import Result

__all__ = [
    "Task",
    "Method",
    "ModelKind",
    "register_kind",
    "METHODS",
    "select",
    "run",
    "method_name",
    "lp_too_large",
    "LP_MAX_STATES",
]


@dataclasses.dataclass(frozen=True)
class ModelKind:
    """A finite-horizon model type with its own backward induction (module docstring).

    Attributes
    ----------
    name : str
        The kind's name (what :func:`select` takes), e.g. ``"measurement"``.
    model_type : type
        Models of this type are of this kind (:attr:`Task.kind`).
    description : str
        How messages name the problem, e.g. ``"sends = 'measurement' (a finite horizon)"``.
    solve : callable
        ``solve(model, objective) -> Result`` with a ``forward_objective`` (the forward
        evaluation of its own policy, compared with its value by ``dp``).
    """

    name: str
    model_type: type
    description: str
    solve: Callable[..., Result]


#: registered model kinds, by name (:func:`register_kind`)
_KINDS: dict[str, ModelKind] = {}
#: the kinds of every MDP task
_MDP_KINDS = ("infinite", "finite")


def register_kind(kind: ModelKind) -> None:
    """Register a finite-horizon model type solved by its own DP (module docstring).

    Registering the same name again replaces it (a module reloaded).

    Examples
    --------
    >>> register_kind(ModelKind("words", tuple, "a word model", lambda m, o: None))
    >>> "words" in kinds()
    True
    >>> del _KINDS["words"]
    """
    validate.instance(kind, "kind", ModelKind)
    if kind.name in _MDP_KINDS:
        raise InputError(
            f"kind.name must not be one of {', '.join(_MDP_KINDS)}, found {kind.name!r}"
        )
    _KINDS[kind.name] = kind


def kinds() -> tuple[str, ...]:
    """Every task kind: ``"infinite"``, ``"finite"`` and the registered ones."""
    return (*_MDP_KINDS, *_KINDS)


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """What a method solves: a model, an objective, constraints and the horizon.

    ``horizon`` is ``None`` for an infinite horizon; ``model`` is an :class:`MDP` or an
    instance of a registered model kind (:func:`register_kind`).
    """

    model: object
    objective: Objective
    constraints: tuple[Constraint, ...] = ()
    horizon: int | None = None

    @property
    def kind(self) -> str:
        if isinstance(self.model, MDP):
            return "infinite" if self.horizon is None else "finite"
        for kind in _KINDS.values():
            if isinstance(self.model, kind.model_type):
                return kind.name
        raise InputError(
            f"model must be an MDP or a registered model kind ({', '.join(_KINDS) or 'none'}), "
            f"found {type(self.model).__name__}"
        )


@dataclasses.dataclass(frozen=True)
class Method:
    """One solution method: where it applies, its option checks, and how it runs."""

    name: str
    description: str
    kinds: frozenset[str]
    constraints: bool
    options: Mapping[str, Callable]
    run: Callable[..., Result]


def _lp(task: Task, **opts) -> Result:
    return solve_lp(task.model, task.objective, task.constraints, **opts)


def _rvi(task: Task, **opts) -> Result:
    return solve_rvi(task.model, task.objective, **opts)


def _pi(task: Task, **opts) -> Result:
    return solve_pi(task.model, task.objective, **opts)


def _dp(task: Task) -> Result:
    if task.kind in _KINDS:
        return check_forward(_KINDS[task.kind].solve(task.model, task.objective))
    return check_forward(solve_dp(task.model, task.objective, task.horizon))


def _all(task: Task) -> Result:
    if task.kind != "infinite":
        return _dp(task).replace(method="all")
    lp = solve_lp(task.model, task.objective, task.constraints)
    if task.constraints:
        return lp.replace(
            method="all",
            notes=lp.notes
            + ("RVI and PI do not apply to constraints; the duality certificate is the check",),
        )
    others = (solve_rvi(task.model, task.objective), solve_pi(task.model, task.objective))
    return lp.replace(method="all", crosscheck=crosscheck(lp, *others, objective=task.objective))


#: every method, by name (the one list of methods)
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            "lp",
            "occupation-measure LP (cvxpy + Clarabel), on a coarse truncation where the "
            "model offers one, with Howard crossover",
            frozenset({"infinite"}),
            True,
            LP_OPTIONS,
            _lp,
        ),
        Method(
            "rvi",
            "relative value iteration (span stopping rule)",
            frozenset({"infinite"}),
            False,
            RVI_OPTIONS,
            _rvi,
        ),
        Method(
            "pi",
            "Howard policy iteration with exact evaluation",
            frozenset({"infinite"}),
            False,
            {"max_iter": lambda v, n: validate.integer(v, n, minimum=1)},
            _pi,
        ),
        Method(
            "dp",
            "backward induction over the exact finite-horizon state space",
            frozenset({"finite"}),
            False,
            {},
            _dp,
        ),
        Method(
            "all",
            "every method that applies, cross-checked",
            frozenset({"infinite", "finite"}),
            True,
            {},
            _all,
        ),
    )
}


def select(
    kind: str,
    horizon: int | None = None,
    constrained: bool = False,
    name: str | None = None,
    options: Mapping | None = None,
) -> tuple[Method, dict]:
    """The method ``name`` (default: the exact method for ``kind``) with validated ``options``.

    ``kind`` is ``"infinite"``, ``"finite"`` or a registered kind (:attr:`Task.kind`,
    :func:`register_kind`, finite-horizon); this needs no model, so a problem is checked
    before anything large is built.
    """
    validate.choice(kind, "kind", kinds())
    if name is None:
        name = "lp" if kind == "infinite" else "dp"
    validate.choice(name, "solve.method", METHODS)
    method = METHODS[name]
    horizon_kind = "infinite" if kind == "infinite" else "finite"
    if horizon_kind not in method.kinds:
        fits = ", ".join(repr(m.name) for m in METHODS.values() if horizon_kind in m.kinds)
        what = {
            "infinite": "an infinite horizon (model.horizon = 'infinite')",
            "finite": f"a finite horizon (model.horizon = {horizon})",
        }.get(kind) or _KINDS[kind].description
        raise InputError(f"solve.method {name!r} does not apply to {what}; use {fits}")
    if constrained and kind != "infinite":
        raise InputError(
            "[[constraint]] is supported with an infinite horizon only "
            f"(model.horizon = 'infinite'), found a {kind} problem"
        )
    if constrained and not method.constraints:
        raise InputError(f"solve.method {name!r} cannot handle [[constraint]]; use 'lp' or 'all'")
    return method, validate.options(dict(options or {}), method.options, f"solve.method {name!r}")


def _beyond_lp(n_states: int, limit: int) -> str:
    return f"the model has {n_states:,} states, more than the LP's limit of {limit:,}"


def lp_too_large(
    n_states: int,
    method: str | None,
    requested: str | None,
    constrained: bool,
    coarsened: bool = False,
):
    """Whether ``n_states`` is too many for the LP (module docstring, "Size"): ``True`` if
    the default method should become RVI; raises if the LP was asked for or is needed.
    ``coarsened``: the model offers a coarsening (an explicit unconstrained ``lp`` may then
    run on its coarse model)."""
    successive = coarsened and not constrained and requested == "lp"
    limit = SUCCESSIVE_LP_MAX_STATES if successive else LP_MAX_STATES
    if method not in ("lp", "all", None) or n_states <= limit:
        return False
    what = _beyond_lp(n_states, limit)
    if constrained:
        raise InputError(
            f"{what} (its factorisation would take hours and many GB); constrained designs "
            "need the LP: use a smaller model.truncation"
        )
    if requested is not None:
        raise InputError(
            f"solve.method {requested!r}: {what} (its factorisation would take hours and many "
            "GB); use solve.method 'rvi' (exact on the truncated model) or a smaller "
            "model.truncation"
        )
    return True


def method_name(
    kind: str,
    horizon: int | None,
    constrained: bool,
    name: str | None,
    n_states: int,
    coarsened: bool = False,
) -> str:
    """The method :func:`run` executes for ``name`` on a model of ``n_states`` states
    (``coarsened``: one that offers a coarsening): the selected one (:func:`select`), or
    RVI past the LP's limit (module docstring, "Size"); raises as :func:`run` would."""
    method, _ = select(kind, horizon, constrained, name)
    if kind == "infinite" and lp_too_large(n_states, method.name, name, constrained, coarsened):
        return "rvi"
    return method.name


@finishes(lambda a: (a["task"].model, a["task"].objective, a["task"].constraints))
def run(task: Task, name: str | None = None, **options) -> Result:
    """Run method ``name`` on ``task`` (see :func:`select`).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, Objective, known_model
    >>> m = known_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 20)
    >>> sorted(run(Task(m, Objective.information_tradeoff(0.3)), "all").crosscheck.objectives)
    ['lp', 'pi', 'rvi']
    """
    method, opts = select(task.kind, task.horizon, bool(task.constraints), name, options)
    mdp = isinstance(task.model, MDP)
    size = task.model.n_states if mdp else 0
    coarsened = mdp and task.model.hint("coarsen") is not None
    planned = method_name(task.kind, task.horizon, bool(task.constraints), name, size, coarsened)
    if planned != method.name:  # past the LP's limit
        res = solve_rvi(task.model, task.objective)
        why = _beyond_lp(size, LP_MAX_STATES)
        note = f"solved by RVI: {why}; RVI is exact on the truncated model"
        return res.replace(notes=res.notes + (note,))
    return method.run(task, **opts)
