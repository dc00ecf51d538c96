r"""One door to every solve: :func:`solve`, and the named doors that are exactly it.

:func:`solve` (``secopt.solve``) does five things, once each:

1. checks its arguments: the model (an :class:`~secopt.mdp.core.MDP`, or a registered
   finite-horizon kind), the objective and constraints and the metrics they name, and the
   criterion's keyword (``discount=`` or ``horizon=``, not both); constraints repeated or
   nested on one metric become one bound per metric and sense, the tightest (a note says
   so);
2. looks the method up in the method table (:mod:`secopt.solvers.table`): the
   criterion's default where none is named; a method the criterion lacks, or one that
   takes no constraints, is refused naming the methods that apply;
3. checks the options against that row: an option the method does not take is an
   :class:`~secopt.base.errors.InputError` naming it and the method's options;
4. runs it; bounds no policy meets give an :class:`~secopt.solvers.result.InfeasibleResult`
   (status ``infeasible``, each constrained metric's achievable range), *returned* by
   every door, never raised;
5. lets the model's extensions finish the answer (:mod:`secopt.solvers.finish`), once,
   at the outermost solve.

A maximisation (``Objective(..., sense="max")``) is the minimisation of the negated
weights, read back as a maximum (:func:`~secopt.solvers.maximum.read_as_maximum`): every
method, criterion and constraint applies unchanged.

The named doors are :func:`solve` with the method fixed, so a status, an error or an
option is checked in exactly one place:

* ``solve_lp(model, objective, constraints, **options)`` is
  ``solve(model, objective, constraints, method="lp", **options)``;
* ``solve_pi(model, objective, **options)`` is ``solve(model, objective, method="pi", **options)``;
* ``solve_rvi(model, objective, **options)`` is
  ``solve(model, objective, method="rvi", **options)``;
* ``solve_dp(model, objective, horizon)`` is
  ``solve(model, objective, horizon=horizon, method="dp")``;
* ``solve_discounted(model, objective, constraints, discount=β, method=m, **options)`` is
  ``solve(model, objective, constraints, discount=β, method=m, **options)``.

:meth:`secopt.Problem.solve`, ``secopt solve`` and sweeps call :func:`solve` too.
"""

from __future__ import annotations

from collections.abc import Sequence

from secopt.base import validate
from secopt.base.errors import InfeasibleError, InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Constraint, Objective, bound_rows, merged_constraints
from secopt.solvers.finish import finishes, model_objective_constraints, outermost
from secopt.solvers.maximum import read_as_maximum
from secopt.solvers.result import InfeasibleResult, Result
from secopt.solvers.route import chooses_route, route_reason
from secopt.solvers.table import Task, lookup

__all__ = ["solve", "solve_lp", "solve_pi", "solve_rvi", "solve_dp", "solve_discounted"]


def solve(
    model,
    objective: Objective,
    constraints: Sequence[Constraint] | Constraint = (),
    *,
    discount: float | None = None,
    horizon: int | None = None,
    until=None,
    method: str | None = None,
    **options,
) -> Result:
    """Solve ``model`` for ``objective`` under ``constraints`` (module docstring).

    Parameters
    ----------
    model : MDP
        Any finite model (:meth:`MDP.from_arrays`, :meth:`MDP.from_pairs`, or the
        paper's), or a model of a registered finite-horizon kind.
    objective : Objective
        Weights of the model's metrics (any names the model has), minimised or, with
        ``sense="max"``, maximised: then solved as the minimisation of the negated
        weights and read back (:func:`~secopt.solvers.maximum.read_as_maximum`), so the
        result's ``objective`` is the maximum and ``sense`` is ``"max"``.
    constraints : Constraint or sequence of them
        Bounds on the model's metrics (average or discounted criterion).
    discount : float in [0, 1), optional
        The discounted criterion.
    horizon : int, optional
        The finite-horizon criterion with ``horizon`` decisions.
    until : str, (S,) bool array or state indices, optional
        The expected total until the target is first reached (a label of
        ``model.labels``, a mask or indices): Storm's ``R min/max [F target]``
        (:mod:`secopt.solvers.total.methods`).
    method : str, optional
        A method of the criterion (:data:`secopt.solvers.table.TABLE`); ``None`` picks
        the criterion's default.
    **options
        The method's options (its row of the table: ``max_iter``, ``tol``, ``initial``,
        the LP's ``solver`` and ``settings`` ...).

    Returns
    -------
    Result
        A :class:`StationaryResult` (average cost), :class:`DiscountedResult`,
        :class:`TotalResult` or :class:`FiniteResult`; bounds no policy meets give an
        :class:`InfeasibleResult`.

    Examples
    --------
    Machine replacement: wear 0..2, "keep" wears the machine (cost 0, 1, 4 per step),
    "repair" costs 2.5 and restores wear 0. Repairing at wear 1 visits wear 0 and 1 with
    probabilities 2/3 and 1/3, so the gain is 2.5/3 (repairing only at wear 2 gives 0.9):

    >>> from secopt import MDP, Objective
    >>> keep = [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]
    >>> repair = [[1.0, 0.0, 0.0]] * 3
    >>> m = MDP.from_arrays([keep, repair], {"cost": [[0, 2.5], [1, 2.5], [4, 2.5]]},
    ...                     actions=("keep", "repair"))
    >>> r = solve(m, Objective({"cost": 1.0}))
    >>> r.status, round(r.objective, 12), [m.actions[a] for a in r.policy.argmax(axis=1)]
    ('optimal', 0.833333333333, ['keep', 'repair', 'repair'])
    """
    validate.instance(objective, "objective", Objective)
    if outermost():
        objective.warn_if_minimizing_reward(stacklevel=2)
    kwargs = dict(discount=discount, horizon=horizon, until=until, method=method, **options)
    if objective.maximizes:
        # a path that misses the target counts +inf of the maximised metrics: -inf of the
        # minimised negation (secopt.solvers.total.methods)
        kwargs["_unreached"] = -float("inf")
        return read_as_maximum(_solve(model, objective.minimized(), constraints, **kwargs))
    return _solve(model, objective, constraints, **kwargs)


@finishes(model_objective_constraints)
def _solve(
    model,
    objective: Objective,
    constraints: Sequence[Constraint] | Constraint = (),
    *,
    discount: float | None = None,
    horizon: int | None = None,
    until=None,
    method: str | None = None,
    _unreached: float = float("inf"),
    **options,
) -> Result:
    """:func:`solve` of a minimisation, finished by the model's extensions."""
    task, merged = _task(model, objective, constraints, discount, horizon, until, _unreached)
    if chooses_route(task, method, options):  # by structure and size (default_route.py)
        from secopt.solvers.default_route import run_chosen

        res = run_chosen(task.model, task.objective, task.discount)
    else:
        row = lookup(task, method)
        opts = validate.options(options, row.options, f"method {row.name!r}")
        try:
            res = row.run(task, **opts)
        except InfeasibleError as exc:
            res = InfeasibleResult.of(exc, row.name)
        res = res.replace(solver=res.solver.with_route(route_reason(task, method)))
    return res if merged is None else res.replace(notes=res.notes + (merged,))


def _task(
    model, objective, constraints, discount, horizon, until=None, unreached=float("inf")
) -> tuple[Task, str | None]:
    """The checked arguments of :func:`solve` (module docstring, step 1), with the
    constraints merged to one bound per metric and sense
    (:func:`~secopt.mdp.objective.merged_constraints`) and the note saying so."""
    validate.instance(objective, "objective", Objective)
    cons, merged = merged_constraints(constraints)  # checks that each entry is a Constraint
    rows = bound_rows(cons)
    given = [k for k, v in (("discount", discount), ("horizon", horizon), ("until", until))
             if v is not None]  # fmt: skip
    if len(given) > 1:
        raise InputError(f"give one of discount, horizon and until, found {' and '.join(given)}")
    if discount is not None:
        discount = validate.real(discount, "discount", minimum=0.0, maximum=1.0, strict_max=True)
    if horizon is not None:
        horizon = validate.integer(horizon, "horizon", minimum=1)
    task = Task(model, objective, cons, discount, horizon, until, unreached)
    kind = task.kind  # an MDP or a registered kind, else an InputError naming them
    if kind is None:
        model.check_metrics(list(objective.weights) + [r.metric for r in rows])
        if until is not None:
            from secopt.solvers.total.methods import target_mask

            target_mask(model, until)  # checked here, before a method runs
    elif until is not None:
        raise InputError(f"until does not apply to {kind.description}")
    elif discount is not None:
        raise InputError(f"discount does not apply to {kind.description}")
    elif horizon is not None and horizon != getattr(model, "horizon", horizon):
        raise InputError(
            f"horizon must be the model's own ({model.horizon}) for {kind.description}, "
            f"found {horizon}"
        )
    return task, merged


def solve_lp(
    model: MDP, objective: Objective, constraints: Sequence[Constraint] | Constraint = (), **options
) -> Result:
    """:func:`solve` with ``method="lp"``: the occupation-measure LP (average cost).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.5), N=10)
    >>> o = Objective.information_tradeoff(0.7)
    >>> abs(solve_lp(m, o).objective - solve_rvi(m, o).objective) < 1e-12
    True
    """
    return solve(model, objective, constraints, method="lp", **options)


def solve_pi(model: MDP, objective: Objective, **options) -> Result:
    """:func:`solve` with ``method="pi"``: multichain policy iteration (average cost).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> r = solve_pi(known_model(s, Channel(0.6, 0.5), N=10), Objective.information_tradeoff(0.7))
    >>> r.status, r.method
    ('optimal', 'pi')
    """
    return solve(model, objective, method="pi", **options)


def solve_rvi(model: MDP, objective: Objective, **options) -> Result:
    """:func:`solve` with ``method="rvi"``: relative value iteration (average cost).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> solve_rvi(known_model(s, Channel(0.6, 0.6), N=10), Objective.information_tradeoff(0.7)).converged
    True
    """
    return solve(model, objective, method="rvi", **options)


def solve_dp(model: MDP, objective: Objective, horizon: int) -> Result:
    """:func:`solve` with ``horizon=horizon, method="dp"``: backward induction.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, Objective
    >>> from secopt.models.finite import finite_model
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> solve_dp(finite_model(s, Channel(0.6, 0.5), 10), Objective.trace_tradeoff(0.7), 10).decisions.shape
    (10, 121)
    """
    return solve(model, objective, horizon=horizon, method="dp")


def solve_discounted(
    model: MDP,
    objective: Objective,
    constraints: Sequence[Constraint] | Constraint = (),
    *,
    discount: float,
    method: str | None = None,
    **options,
) -> Result:
    """:func:`solve` with ``discount=discount``: the discounted criterion.

    Examples
    --------
    Action 0 moves to state 1, action 1 to state 0; state 0 with action 1 costs nothing,
    so v(0) = 0 and v(1) = 2 + 0.5 v(0) = 2 (action 1 in both states):

    >>> m = MDP.from_arrays([[[0, 1], [0, 1]], [[1, 0], [1, 0]]], {"c": [[1, 0], [2, 2]]})
    >>> r = solve_discounted(m, Objective({"c": 1.0}), discount=0.5)
    >>> r.values.tolist(), r.policy.argmax(axis=1).tolist()
    ([0.0, 2.0], [1, 1])
    """
    return solve(model, objective, constraints, discount=discount, method=method, **options)
