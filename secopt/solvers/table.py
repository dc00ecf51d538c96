r"""The method table: every (criterion, method) secopt solves, what it accepts, where it runs.

This is the one place that says where a call goes. :func:`secopt.solve` (and every other
door: ``solve_lp``, ``solve_rvi``, ``solve_pi``, ``solve_dp``, ``solve_discounted``,
:meth:`secopt.Problem.solve`, the command line and sweeps) looks the method up here,
checks its options against the row, runs it, and finishes the result
(:mod:`secopt.solvers.solve`).

==========  ======  ===========  ==========  ==================================================
criterion   method  constraints  multichain  runs
==========  ======  ===========  ==========  ==================================================
average     pi      no           exact       :func:`secopt.solvers.average.routes.run_pi`
average     lp      yes          exact       :func:`secopt.solvers.average.routes.run_lp`
average     rvi     no           refuses     :func:`secopt.solvers.average.routes.run_rvi`
average     all     yes          exact       :func:`secopt.solvers.average.routes.run_all`
discounted  pi      no           --          :func:`secopt.solvers.discounted.methods.run_pi`
discounted  vi      no           --          :func:`secopt.solvers.discounted.methods.run_vi`
discounted  lp      yes          --          :func:`secopt.solvers.discounted.methods.run_lp`
discounted  all     yes          --          :func:`secopt.solvers.discounted.methods.run_all`
total       pi      no           --          :func:`secopt.solvers.total.methods.run_pi`
total       vi      no           --          :func:`secopt.solvers.total.methods.run_vi`
total       lp      yes          --          :func:`secopt.solvers.total.methods.run_lp`
total       all     yes          --          :func:`secopt.solvers.total.methods.run_all`
finite      dp      no           --          :func:`secopt.solvers.finite.dp.run_dp`
finite      all     no           --          the same, with the forward check
==========  ======  ===========  ==========  ==================================================

The criterion is the keyword given: ``horizon=K`` (finite), ``discount=β`` (discounted),
``until=target`` (the expected total until the target), none of them (average). A model of a registered kind (:func:`register_kind`: a finite-horizon
model with its own backward induction, such as the estimation domain's measurement
words) has the criterion ``finite`` and runs its own DP under ``dp`` and ``all``.
"Multichain" says what a method does where the optimal gain depends on the start:
``exact`` answers it, ``refuses`` says so and names the methods that answer.

Defaults (:func:`default_method`, the one rule)
    average: ``lp`` with constraints; otherwise the model's hint ``preferred_method``
    where it offers one (the paper's counter models: their successive LP), else ``pi``;
    past :data:`~secopt.solvers.average.lp.LP_MAX_STATES` states an unconstrained default
    LP becomes ``rvi`` (the LP's factorisation would take hours). discounted: ``lp`` with
    constraints, else ``pi``. total: as discounted. finite: ``dp``.

Options
    Each row lists the keyword options its method takes, with a check per option
    (:func:`secopt.base.validate.options`); any other keyword is an
    :class:`~secopt.base.errors.InputError` naming it and the method's options.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Constraint, Objective

__all__ = [
    "CRITERIA",
    "Method",
    "ModelKind",
    "Task",
    "TABLE",
    "default_method",
    "kinds",
    "lookup",
    "row_of",
    "lp_too_large",
    "methods_of",
    "planned_method",
    "register_kind",
]

#: the criteria, in the order the documentation lists them
CRITERIA = ("average", "discounted", "total", "finite")


@dataclasses.dataclass(frozen=True)
class ModelKind:
    """A finite-horizon model type with its own backward induction (module docstring).

    Attributes
    ----------
    name : str
        The kind's name, e.g. ``"measurement"``.
    model_type : type
        Models of this type are of this kind.
    description : str
        How messages name the problem, e.g. ``"sends = 'measurement' (a finite horizon)"``.
    solve : callable
        ``solve(model, objective) -> Result`` with a ``forward_objective`` (the forward
        evaluation of its own policy, checked against its value).
    """

    name: str
    model_type: type
    description: str
    solve: Callable


#: registered model kinds, by name (:func:`register_kind`)
_KINDS: dict[str, ModelKind] = {}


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
    if kind.name in CRITERIA:
        raise InputError(f"kind.name must not be one of {', '.join(CRITERIA)}, found {kind.name!r}")
    _KINDS[kind.name] = kind


def kinds() -> tuple[str, ...]:
    """The registered model kinds' names."""
    return tuple(_KINDS)


def kind_of(model) -> ModelKind | None:
    """The registered kind of ``model`` (``None`` for an :class:`MDP`); anything else is
    an :class:`InputError` naming what a model may be."""
    if isinstance(model, MDP):
        return None
    for kind in _KINDS.values():
        if isinstance(model, kind.model_type):
            return kind
    raise InputError(
        "model must be a secopt.MDP"
        + (f" or a registered model kind ({', '.join(_KINDS)})" if _KINDS else "")
        + f", found {validate.describe(model)}"
    )


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """What a method solves: the model, the objective, the constraints and the criterion."""

    model: object
    objective: Objective
    constraints: tuple[Constraint, ...] = ()
    discount: float | None = None
    horizon: int | None = None
    #: the target of the total criterion (``until=``), and what a path missing it is
    #: worth in the minimisation solved: ``+inf``, or ``-inf`` for a maximum's negation
    until: object = None
    unreached: float = float("inf")

    @property
    def criterion(self) -> str:
        if self.horizon is not None or kind_of(self.model) is not None:
            return "finite"
        if self.until is not None:
            return "total"
        return "average" if self.discount is None else "discounted"

    @property
    def kind(self) -> ModelKind | None:
        return kind_of(self.model)


@dataclasses.dataclass(frozen=True)
class Method:
    """One row of the table (module docstring)."""

    criterion: str
    name: str
    description: str
    constraints: bool
    multichain: str
    options: Mapping[str, Callable]
    run: Callable


def _positive_int(value, name):
    return validate.integer(value, name, minimum=1)


def _positive_real(value, name):
    return validate.real(value, name, minimum=0.0, strict_min=True)


def _array(value, name):
    return value  # checked against the model by the method (shape, probabilities)


def _rows() -> dict[tuple[str, str], Method]:
    """The table (imports each criterion's runs when the table is first used)."""
    from secopt.solvers.average import routes as average
    from secopt.solvers.average.lp import LP_OPTIONS
    from secopt.solvers.crosscheck import check_forward
    from secopt.solvers.discounted import methods as discounted
    from secopt.solvers.finite.dp import run_dp
    from secopt.solvers.total import methods as total

    def on_average(run):
        return lambda task, **o: run(task.model, task.objective, task.constraints, **o)

    def on_discounted(run):
        return lambda task, **o: run(
            task.model, task.objective, task.constraints, discount=task.discount, **o
        )

    def on_total(run):
        return lambda task, **o: run(
            task.model, task.objective, task.constraints, until=task.until,
            unreached=task.unreached, **o,
        )  # fmt: skip

    def finite(task, **o):
        kind = task.kind
        if kind is not None:
            return check_forward(kind.solve(task.model, task.objective))
        return check_forward(run_dp(task.model, task.objective, task.horizon))

    pi_options = {"max_iter": _positive_int, "initial": _array}
    rvi_options = {
        "tol": _positive_real,
        "tau": lambda v, n: validate.real(v, n, minimum=0.0, maximum=1.0, strict_max=True),
        "max_iter": _positive_int,
        "tie_tol": lambda v, n: validate.real(v, n, minimum=0.0),
        "initial": _array,
    }
    vi_options = {"tol": _positive_real, "max_iter": _positive_int, "initial": _array}
    rows = (
        Method("average", "pi", "multichain Howard policy iteration, exact evaluation",
               False, "exact", pi_options, on_average(average.run_pi)),
        Method("average", "lp", "occupation-measure LP (Clarabel) with Howard crossover; "
               "the multichain LP where the start reaches several closed classes",
               True, "exact", LP_OPTIONS, on_average(average.run_lp)),
        Method("average", "rvi", "relative value iteration, span stopping rule",
               False, "refuses", rvi_options, on_average(average.run_rvi)),
        Method("average", "all", "LP, PI and (constant optimal gain) RVI, cross-checked",
               True, "exact", {}, on_average(average.run_all)),
        Method("discounted", "pi", "policy iteration, exact evaluation",
               False, "--", pi_options, on_discounted(discounted.run_pi)),
        Method("discounted", "vi", "value iteration, span rule, exact final policy",
               False, "--", vi_options, on_discounted(discounted.run_vi)),
        Method("discounted", "lp", "occupation LP by HiGHS's dual simplex (a basic optimum)",
               True, "--", {}, on_discounted(discounted.run_lp)),
        Method("discounted", "all", "LP, PI and VI, cross-checked",
               True, "--", {}, on_discounted(discounted.run_all)),
        Method("total", "pi", "policy iteration from a proper policy, exact evaluation",
               False, "--", pi_options, on_total(total.run_pi)),
        Method("total", "vi", "value iteration, exact final policy",
               False, "--", vi_options, on_total(total.run_vi)),
        Method("total", "lp", "expected-visits LP by HiGHS's dual simplex (a basic optimum)",
               True, "--", {}, on_total(total.run_lp)),
        Method("total", "all", "LP, PI and VI, cross-checked",
               True, "--", {}, on_total(total.run_all)),
        Method("finite", "dp", "backward induction, checked by forward evaluation",
               False, "--", {}, finite),
        Method("finite", "all", "backward induction, checked by forward evaluation",
               False, "--", {}, finite),
    )  # fmt: skip
    return {(m.criterion, m.name): m for m in rows}


_TABLE: dict[tuple[str, str], Method] = {}


class _Table(Mapping):
    """The rows, built on first use (so that the package imports no solver before a
    solve)."""

    def _rows(self):
        if not _TABLE:
            _TABLE.update(_rows())
        return _TABLE

    def __getitem__(self, key):
        return self._rows()[key]

    def __iter__(self):
        return iter(self._rows())

    def __len__(self):
        return len(self._rows())


#: every (criterion, method name) -> :class:`Method` (module docstring)
TABLE: Mapping[tuple[str, str], Method] = _Table()


def methods_of(criterion: str) -> tuple[str, ...]:
    """The method names of ``criterion``, default first where it is one.

    Examples
    --------
    >>> methods_of("discounted")
    ('pi', 'vi', 'lp', 'all')
    """
    validate.choice(criterion, "criterion", CRITERIA)
    return tuple(name for (crit, name) in TABLE if crit == criterion)


def all_method_names() -> tuple[str, ...]:
    """Every method name of any criterion (the command line's ``--method`` choices)."""
    return tuple(dict.fromkeys(name for (_, name) in TABLE))


def lookup(task: Task, name: str | None) -> Method:
    """The row that runs ``task`` by method ``name`` (default: :func:`default_method`);
    an :class:`InputError` names the criterion's methods, or those taking constraints."""
    kind = task.kind
    what = f"the {task.criterion} criterion" + (f" ({kind.description})" if kind else "")
    return row_of(task.criterion, default_method(task) if name is None else name,
                  bool(task.constraints), what)  # fmt: skip


def row_of(criterion: str, name, constrained: bool, what: str = "", key: str = "method") -> Method:
    """The row of method ``name`` under ``criterion``, known without a model (a problem
    checks its method before it builds); ``key`` names the argument in messages
    (``solve.method`` for a formulation file), ``what`` the problem."""
    names = methods_of(criterion)
    what = what or f"the {criterion} criterion"
    if not isinstance(name, str) or name not in names:
        raise InputError(
            f"{key} must be one of {', '.join(map(repr, names))} for {what}, found "
            f"{validate.describe(name)}"
        )
    row = TABLE[(criterion, name)]
    if constrained and not row.constraints:
        takers = [n for n in names if TABLE[(criterion, n)].constraints]
        raise InputError(
            f"{key} {name!r} cannot handle constraints under {what}; "
            + (f"use {' or '.join(map(repr, takers))}" if takers else "none of its methods can")
        )
    return row


def default_method(task: Task) -> str:
    """The default method of ``task`` (module docstring, "Defaults")."""
    criterion = task.criterion
    if criterion == "finite":
        return "dp"
    if task.constraints:
        return "lp"
    if criterion in ("discounted", "total"):
        return "pi"
    preferred = task.model.hint("preferred_method", "pi")
    return planned_method(criterion, False, None, task.model.n_states, preferred)


def planned_method(
    criterion: str,
    constrained: bool,
    name: str | None,
    n_states: int,
    preferred: str = "pi",
    coarsened: bool = False,
    smaller: str = "a smaller model",
) -> str:
    """The method a solve of a model of ``n_states`` states will run, known without the
    model: ``name``, else the default of :func:`default_method` for a model whose hint
    ``preferred_method`` is ``preferred``, or RVI past the LP's limit; raises as the solve
    would where the LP cannot run (:func:`lp_too_large`). For progress messages, and to
    refuse before anything large is built.

    Examples
    --------
    >>> planned_method("average", False, None, 10**6, preferred="lp")
    'rvi'
    """
    if criterion == "finite":
        return name or "dp"
    chosen = name or (
        "lp" if constrained else "pi" if criterion in ("discounted", "total") else preferred
    )
    if criterion == "average" and lp_too_large(
        n_states, chosen, name, constrained, coarsened, smaller
    ):
        return "rvi"
    return chosen


def lp_too_large(
    n_states: int,
    method: str | None,
    requested: str | None,
    constrained: bool,
    coarsened: bool = False,
    smaller: str = "a smaller model",
) -> bool:
    """Whether ``n_states`` is too many for the average-cost LP: ``True`` if a default LP
    should become RVI; raises if the LP was asked for or is needed (constraints), with
    the advice ``smaller`` (``"a smaller model.truncation"`` for a formulation).
    ``coarsened``: the model offers a coarsening, on which an explicit unconstrained
    ``lp`` may run up to :data:`~secopt.solvers.average.lp.SUCCESSIVE_LP_MAX_STATES`."""
    from secopt.solvers.average.lp import LP_MAX_STATES, SUCCESSIVE_LP_MAX_STATES

    successive = coarsened and not constrained and requested == "lp"
    limit = SUCCESSIVE_LP_MAX_STATES if successive else LP_MAX_STATES
    if method not in ("lp", "all", None) or n_states <= limit:
        return False
    what = f"the model has {n_states:,} states, more than the LP's limit of {limit:,}"
    if constrained:
        raise InputError(
            f"{what} (its factorisation would take hours and many GB); constrained designs "
            f"need the LP: use {smaller}"
        )
    if requested is not None:
        raise InputError(
            f"method {requested!r}: {what} (its factorisation would take hours and many "
            f"GB); use method 'rvi' (exact on the model) or {smaller}"
        )
    return True
