"""The model's extensions finish the outermost solve (secopt.solvers.finish): a paper
model gets the paper's statuses from every solver, a user's extension runs once."""

import dataclasses
import math

import numpy as np
import pytest

from secopt import MDP, Channel, Objective, Problem, System, known_model, solve
from secopt.solvers.finish import finish, finish_with, inner
from secopt.solvers.solve import solve_lp, solve_pi, solve_rvi

SOLVERS = [solve_lp, solve_rvi, solve_pi]


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda f: f.__name__)
def test_every_solver_says_diverges_where_eq_13_fails(solver):
    """A = 2, lambda = 0.6 <= 1 - 1/rho(A)^2 = 0.75: eq. (13) (stability_condition) fails,
    so E[tr P] is infinite under every policy (even "always transmit") and an objective
    that penalises the estimation error has no finite value."""
    m = known_model(System([[2.0]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.3), 8)
    o = Objective({"estimation_error": 1.0, "information": 1.0})
    r = solver(m, o)
    assert r.status == "diverges" and r.objective == math.inf and not r.success
    assert math.isfinite(r.artefact.truncated_objective)


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda f: f.__name__)
def test_every_solver_says_unbounded_as_problem_solve_does(paper_system, channel, solver):
    """The trace trade-off rewards E[tr P_e], which Theorem 3.4 makes unbounded: the
    truncated optimum is no answer, and it keeps falling as N doubles (the artefact's
    larger truncation, solved in the finisher), which shows it independently."""
    o = Objective.trace_tradeoff(0.7)
    r = solver(known_model(paper_system, channel, 10), o)
    p = Problem(paper_system, channel, o, truncation=10).solve()
    assert (r.status, r.objective) == (p.status, p.objective) == ("unbounded", -math.inf)
    ((n2, larger),) = r.artefact.larger.items()
    assert n2 == 20 and larger < r.artefact.truncated_objective
    assert r.artefact.truncated_objective == pytest.approx(p.artefact.truncated_objective, rel=1e-9)


def test_a_solve_inside_another_is_not_finished(paper_system, channel):
    """Within inner() the core's own answer comes back: the truncated optimum, 'optimal'."""
    m = known_model(paper_system, channel, 10)
    with inner():
        r = solve_rvi(m, Objective.trace_tradeoff(0.7))
    assert r.status == "optimal" and r.artefact is None
    assert r.objective == -math.inf  # the untruncated value of its policy, not yet judged
    assert finish(m, r, Objective.trace_tradeoff(0.7)).status == "unbounded"


@dataclasses.dataclass(frozen=True, eq=False)
class Audit:
    """A user's extension: counts its calls and adds a note."""

    calls: list


@finish_with.register(Audit)
def _audit(ext, model, result, objective, constraints, notes):
    ext.calls.append((result.method, tuple(c.metric for c in constraints)))
    return result.replace(notes=result.notes + ("audited",))


def _two_state(extensions=()):
    """Two states, two actions: stay (cost 1 or 2) or move; optimum: stay in state 0 from
    state 0 (gain 1), by inspection."""
    P = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])
    m = MDP.from_arrays(P, {"cost": np.array([[1.0, 3.0], [2.0, 3.0]])})
    return dataclasses.replace(m, extensions=extensions)


@pytest.mark.parametrize("method", ["pi", "lp", "rvi", "all"])
def test_a_users_extension_finishes_the_outermost_solve_once(method):
    calls = []
    r = solve(_two_state((Audit(calls),)), Objective({"cost": 1.0}), method=method)
    assert r.objective == pytest.approx(1.0, rel=1e-12)
    assert calls == [(r.method, ())] and r.notes[-1] == "audited"


def test_an_extension_without_a_finisher_is_named():
    class Bare:
        pass

    with pytest.raises(TypeError, match="no finisher for the model extension Bare"):
        solve(_two_state((Bare(),)), Objective({"cost": 1.0}))


def test_extensions_must_be_a_tuple():
    from secopt import InputError

    with pytest.raises(InputError, match="MDP.extensions"):
        _two_state([Audit([])])
