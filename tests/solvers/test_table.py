"""The method table and the one door: applicability, defaults, options, every door alike."""

import re

import numpy as np
import pytest

from secopt import (
    MDP,
    Constraint,
    InfeasibleResult,
    InputError,
    Objective,
    known_model,
    solve,
    solve_discounted,
    solve_dp,
    solve_lp,
    solve_pi,
    solve_rvi,
)
from secopt.models import measurement_dp  # noqa: F401 (registers the "measurement" kind)
from secopt.solvers import table
from secopt.solvers.table import TABLE, ModelKind, Task, default_method, methods_of, register_kind
from tests.textbook import machine_replacement, two_traps

COST = Objective({"cost": 1.0})


def test_the_documented_table_is_the_table():
    """The module docstring's table (what a reader sees) lists exactly the rows that run,
    with their constraints and multichain columns."""
    rows = re.findall(
        r"^(average|discounted|total|finite)\s+(\w+)\s+(yes|no)\s+(exact|refuses|--)",
        table.__doc__,
        re.M,
    )
    documented = {(c, m): (k == "yes", mc) for c, m, k, mc in rows}
    assert documented == {key: (row.constraints, row.multichain) for key, row in TABLE.items()}


def test_defaults_are_one_rule():
    """Average: PI for a user's model, the LP for a model whose extension prefers it (the
    paper's), the LP with constraints; discounted: PI, the LP with constraints; finite: DP."""
    m = machine_replacement()
    assert default_method(Task(m, COST)) == "pi"
    assert default_method(Task(m, COST, (Constraint("downtime", at_most=0.2),))) == "lp"
    assert default_method(Task(m, COST, discount=0.9)) == "pi"
    assert default_method(Task(m, COST, horizon=5)) == "dp"
    from secopt import Channel, System

    paper = known_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 5)
    assert default_method(Task(paper, Objective.information_tradeoff(0.3))) == "lp"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"horizon": 5, "method": "lp"}, r"one of 'dp', 'all' for the finite criterion"),
        ({"method": "vi"}, r"one of 'pi', 'lp', 'rvi', 'all' for the average criterion"),
        ({"discount": 0.9, "method": "rvi"}, r"one of 'pi', 'vi', 'lp', 'all' for the disc"),
        ({"method": ""}, r"method must be one of .*found ''"),
        ({"method": 3}, r"method must be one of .*found 3"),
    ],
)
def test_a_method_the_criterion_lacks_is_refused_naming_its_methods(kwargs, message):
    with pytest.raises(InputError, match=message):
        solve(machine_replacement(), COST, **kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "rvi"}, r"'rvi' cannot handle constraints under the average .* 'lp' or 'all'"),
        ({"discount": 0.5, "method": "vi"}, r"'vi' cannot handle .* 'lp' or 'all'"),
        ({"horizon": 3}, r"'dp' cannot handle constraints .* none of its methods can"),
    ],
)
def test_constraints_go_to_the_methods_that_take_them(kwargs, message):
    with pytest.raises(InputError, match=message):
        solve(machine_replacement(), COST, Constraint("downtime", at_most=0.2), **kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"method": "lp", "tolerance": 1},
        {"method": "pi", "epsilon": 1e-9},
        {"method": "all", "tau": 0.5},
        {"discount": 0.9, "max_iters": 1},  # a typo: discounted solves used to ignore it
        {"discount": 0.9, "method": "vi", "epsilon": 1e-3},
        {"discount": 0.9, "method": "lp", "max_iter": 1},
        {"horizon": 4, "max_iter": 1},
    ],
)
def test_an_option_the_method_does_not_take_is_named(kwargs):
    name = next(k for k in kwargs if k not in ("method", "discount", "horizon"))
    with pytest.raises(InputError, match=f"unknown option {name!r}; its options are"):
        solve(machine_replacement(), COST, **kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "rvi", "max_iter": 2.5}, "max_iter"),
        ({"method": "pi", "max_iter": 0}, "max_iter"),
        ({"discount": 0.9, "method": "vi", "tol": -1.0}, "tol"),
    ],
)
def test_option_values_are_checked(kwargs, message):
    with pytest.raises(InputError, match=message):
        solve(machine_replacement(), COST, **kwargs)


def test_iterative_methods_honour_their_caps():
    """A cap of one step or sweep is honoured: each method says it did not finish."""
    from secopt import SolverError

    m = machine_replacement()
    for kwargs in (
        {"method": "pi", "max_iter": 1},
        {"method": "rvi", "max_iter": 1},
        {"discount": 0.9, "method": "pi", "max_iter": 1},
        {"discount": 0.9, "method": "vi", "max_iter": 1},
    ):
        with pytest.raises(SolverError, match="within"):
            solve(m, Objective({"cost": 1.0}), **kwargs)


def test_initial_policies_and_values_start_the_iterations():
    """Started from the optimum (a previous solve's policy or values), PI stops after one
    evaluation and VI after its first check: the same answer, fewer steps."""
    m = machine_replacement()
    avg = solve(m, COST, method="pi")
    again = solve(m, COST, method="pi", initial=avg.policy)
    assert again.iterations == 1 and again.objective == avg.objective
    disc = solve(m, COST, discount=0.9, method="vi")
    warm = solve(m, COST, discount=0.9, method="vi", initial=disc.values)
    assert warm.iterations < disc.iterations and warm.objective == pytest.approx(disc.objective)
    rvi = solve(m, COST, method="rvi")
    warm_rvi = solve(m, COST, method="rvi", initial=rvi.values)
    assert warm_rvi.iterations < rvi.iterations
    assert warm_rvi.objective == pytest.approx(rvi.objective, rel=1e-12)


def test_every_named_door_is_the_one_door():
    """solve_lp/pi/rvi/dp/discounted give what solve gives with the method fixed."""
    m = machine_replacement()
    budget = Constraint("downtime", at_most=0.2)
    pairs = [
        (solve_lp(m, COST, budget), solve(m, COST, budget, method="lp")),
        (solve_pi(m, COST), solve(m, COST, method="pi")),
        (solve_rvi(m, COST, tol=1e-12), solve(m, COST, method="rvi", tol=1e-12)),
        (solve_dp(m, COST, 6), solve(m, COST, horizon=6, method="dp")),
        (
            solve_discounted(m, COST, discount=0.8, method="vi"),
            solve(m, COST, discount=0.8, method="vi"),
        ),
    ]
    for a, b in pairs:
        assert (type(a), a.status, a.method) == (type(b), b.status, b.method)
        assert a.objective == b.objective and np.array_equal(a.policy, b.policy)


def test_infeasible_is_returned_by_every_door():
    """Downtime at most -1 is met by no policy (downtime is 0 or 1 per step: an average in
    [0, 1], a total discounted by 0.9 in [0, 10])."""
    m = machine_replacement()
    impossible = Constraint("downtime", at_most=-1.0)
    for res, top in (
        (solve(m, COST, impossible), 1.0),
        (solve_lp(m, COST, impossible), 1.0),
        (solve(m, COST, impossible, method="all"), 1.0),
        (solve_discounted(m, COST, impossible, discount=0.9), 10.0),
    ):
        assert isinstance(res, InfeasibleResult) and res.status == "infeasible"
        lo, hi = res.ranges["downtime"]
        assert lo >= 0.0 and hi <= top * (1 + 1e-12)


def test_rvi_refuses_a_multichain_model_naming_the_methods_that_answer():
    """Two absorbing traps of cost 3 and 1 reached from state 0: the optimal gain is 1 from
    state 0 and 2, 3 from state 1 (a hand derivation); PI, LP and all answer 1."""
    from secopt import SolverError

    m = two_traps()
    with pytest.raises(SolverError, match="constant optimal gain.*'pi'.*'lp'"):
        solve(m, COST, method="rvi")
    for method in ("pi", "lp", "all"):
        res = solve(m, COST, method=method)
        assert res.objective == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(res.gain, [1.0, 3.0, 1.0], rtol=1e-12)


@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")  # N = 12 on purpose
def test_models_beyond_the_lp_limit_default_to_rvi_or_are_refused(monkeypatch, paper_system):
    """With the limit lowered to 100 states, a 169-state model (N = 12): the default method
    becomes RVI, with the LP's optimum (computed before lowering the limit); an explicit
    LP is refused by the LP (no coarse model is smaller at N = 12, so only the full LP
    could answer) and a constrained design before the model is built."""
    from secopt import Channel, Problem
    from secopt.solvers.average import lp as lp_module

    problem = Problem(
        paper_system, Channel(0.6, 0.5), Objective.information_tradeoff(0.3), truncation=12
    )
    lp = problem.solve("lp")
    monkeypatch.setattr(lp_module, "LP_MAX_STATES", 100)
    auto = problem.solve()
    assert auto.method == "rvi"
    assert auto.truncated.objective == pytest.approx(lp.truncated.objective, rel=1e-9)
    with pytest.raises(InputError, match="full LP on 169 states.*limit of 100.*'rvi'"):
        problem.solve("lp")
    budget = Problem(
        paper_system,
        Channel(0.6, 0.5),
        Objective({"information": 1.0}),
        constraints=Constraint("estimation_error", at_most=6.0),
        truncation=12,
    )

    def never(*a, **k):
        raise AssertionError("the model was built before the refusal")

    monkeypatch.setattr(Problem, "model", never)
    with pytest.raises(InputError, match="constrained designs need the LP"):
        budget.solve()


@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")
def test_an_explicit_lp_past_the_limit_runs_on_the_coarse_model_or_refuses_the_full_one(
    monkeypatch, paper_system
):
    """With the LP's limit lowered to 2,000 states, N = 60 (3,721 states, whose coarse
    model has 1,312: the LP by successive truncations decides it, tested in
    test_successive.py) and N = 44 (2,025 states, none smaller): an explicit ``lp`` at
    N = 60 runs on its coarse model and returns the optimum computed before the limit was
    lowered; the default switches to RVI; past the successive limit (lowered to 3,000) the
    explicit ``lp`` is refused before the model is built; and a model whose coarse model
    cannot decide is refused by the LP itself instead of starting the full LP."""
    from secopt import Channel, Problem
    from secopt.solvers.average import lp as lp_module

    def problem(N):
        obj = Objective.information_tradeoff(0.3)
        return Problem(paper_system, Channel(0.6, 0.5), obj, truncation=N)

    before = problem(60).solve("lp")
    monkeypatch.setattr(lp_module, "LP_MAX_STATES", 2_000)
    coarse = problem(60).solve("lp")
    assert coarse.method == "lp" and coarse.solver.stats["coarse_states"] == 1_312
    assert coarse.objective == pytest.approx(before.objective, rel=1e-12)
    assert np.array_equal(coarse.policy, before.policy)
    assert problem(60).solve().method == "rvi"
    with pytest.raises(
        InputError, match="the full LP on 2,025 states is past the LP's limit of 2,000.*'rvi'"
    ):
        problem(44).solve("lp")
    monkeypatch.setattr(lp_module, "SUCCESSIVE_LP_MAX_STATES", 3_000)
    with pytest.raises(InputError, match="method 'lp': the model has 3,721 states"):
        problem(60).solve("lp")


def test_the_lp_refuses_the_full_lp_past_its_limit(monkeypatch):
    """A user's model offers no coarsening: past the (lowered) limit the LP is refused with
    the advice to use RVI, and nothing is solved."""
    from secopt.solvers.average import lp as lp_module

    m = MDP.from_arrays(np.full((2, 3, 3), 1 / 3), {"c": np.arange(6.0).reshape(3, 2)})
    monkeypatch.setattr(lp_module, "LP_MAX_STATES", 2)
    with pytest.raises(InputError, match="full LP on 3 states.*offers no coarsening.*'rvi'"):
        solve_lp(m, Objective({"c": 1.0}))


def test_a_registered_kind_runs_its_own_dp_and_is_forward_checked():
    """A kind registered by a domain is solved by ``dp`` with the forward check: a model
    whose forward evaluation disagrees with its value is an error, not an answer."""
    from secopt.base.errors import CrosscheckError
    from secopt.solvers.result import Result, SolverInfo

    class Words:
        pass

    def own_dp(model, objective):
        res = Result(
            status="optimal",
            method="dp",
            objective=1.0,
            metrics={},
            solver=SolverInfo("dp", "optimal", 0.0, 0.0),
        )
        object.__setattr__(res, "forward_objective", model.forward)
        return res

    register_kind(ModelKind("words", Words, "a word model", own_dp))
    try:
        good, bad = Words(), Words()
        good.forward, bad.forward = 1.0, 1.5
        assert Task(good, Objective({"x": 1})).criterion == "finite"
        assert solve(good, Objective({"x": 1})).objective == 1.0
        with pytest.raises(InputError, match="a word model"):
            solve(good, Objective({"x": 1}), method="lp")
        with pytest.raises(CrosscheckError, match="forward evaluation"):
            solve(bad, Objective({"x": 1}))
    finally:
        del table._KINDS["words"]


def test_a_model_of_no_registered_kind_is_named():
    with pytest.raises(InputError, match="model must be a secopt.MDP or a registered model kind"):
        solve(object(), Objective({"x": 1}))


def test_methods_of_lists_each_criterion_default_first():
    assert methods_of("average")[0] == "pi" and methods_of("finite") == ("dp", "all")
