"""The method registry: applicability, defaults, per-method option checks."""

import numpy as np
import pytest

from secopt import Constraint, InputError, Objective, known_model
from secopt.models import measurement_dp  # noqa: F401 (registers the "measurement" kind)
from secopt.solvers.registry import METHODS, ModelKind, Task, register_kind, run, select


def test_one_list_of_methods():
    assert list(METHODS) == ["lp", "rvi", "pi", "dp", "all"]


def test_defaults_are_the_exact_method_that_applies():
    assert select("infinite")[0].name == "lp"
    assert select("finite", 10)[0].name == "dp"
    assert select("measurement", 10)[0].name == "dp"


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ("finite", 10, False, "lp"),
            "does not apply to a finite horizon \\(model.horizon = 10\\); use 'dp', 'all'",
        ),
        (("infinite", None, False, "dp"), "does not apply to an infinite horizon"),
        (("infinite", None, True, "rvi"), "cannot handle \\[\\[constraint\\]\\]"),
        (("finite", 5, True, "dp"), "infinite horizon only"),
        (("infinite", None, False, "simplex"), "solve.method must be one of"),
    ],
)
def test_inapplicable_methods_are_named(args, message):
    with pytest.raises(InputError, match=message):
        select(*args)


@pytest.mark.parametrize(
    "name, options, message",
    [
        ("lp", {"tolerance": 1}, "unknown option 'tolerance'"),
        ("rvi", {"max_iter": 2.5}, "max_iter"),
        ("dp", {"tol": 1e-9}, "unknown option 'tol'; its options are: none"),
        ("all", {"tau": 0.5}, "unknown option 'tau'"),
        ("pi", {"max_iter": 0}, "max_iter"),
    ],
)
def test_options_are_validated_per_method(name, options, message):
    kind = "finite" if name == "dp" else "infinite"
    with pytest.raises(InputError, match=message):
        select(kind, 5 if kind == "finite" else None, False, name, options)


def test_all_runs_three_methods_and_cross_checks(paper_system, channel):
    m = known_model(paper_system, channel, 20)
    r = run(Task(m, Objective.information_tradeoff(0.05)), "all")
    assert r.method == "all" and set(r.crosscheck.objectives) == {"lp", "rvi", "pi"}
    c = run(
        Task(m, Objective({"information": 1.0}), (Constraint("estimation_error", at_most=6.0),)),
        "all",
    )
    assert c.crosscheck is None and c.certificate.gap < 1e-8


@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")  # N = 12 on purpose
def test_models_beyond_the_lp_limit_default_to_rvi_or_are_refused(monkeypatch, paper_system):
    """With the limit lowered to 100 states, a 169-state model (N = 12): the default method
    becomes RVI and says so, with the LP's optimum (computed before lowering the limit);
    an explicit LP is refused by the LP (no coarse model is smaller at N = 12, so only the
    full LP could answer) and a constrained design before the model is built, naming the
    truncation."""
    from secopt import Channel, Problem
    from secopt.solvers import registry
    from secopt.solvers.average import lp as lp_module

    problem = Problem(
        paper_system, Channel(0.6, 0.5), Objective.information_tradeoff(0.3), truncation=12
    )
    lp = problem.solve("lp")
    monkeypatch.setattr(registry, "LP_MAX_STATES", 100)
    monkeypatch.setattr(lp_module, "LP_MAX_STATES", 100)
    auto = problem.solve()
    assert auto.method == "rvi" and any("solved by RVI" in n for n in auto.notes)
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
    with pytest.raises(InputError, match="smaller model.truncation"):
        budget.solve()


@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")
def test_an_explicit_lp_past_the_limit_runs_on_the_coarse_model_or_refuses_the_full_one(
    monkeypatch, paper_system
):
    """With the LP's limit lowered to 2,000 states, N = 60 (3,721 states, whose coarse
    model has 1,312: the LP by successive truncations decides it, tested in
    test_successive.py) and N = 40 (1,681 states, offering no smaller coarse model, at N =
    44 neither): an explicit ``lp`` at N = 60 runs on its coarse model and returns the
    optimum computed before the limit was lowered; the default still switches to RVI; past
    the successive limit (lowered to 3,000) the explicit ``lp`` is refused before the
    model is built; and a model whose coarse model cannot decide (N = 44: 2,025 states,
    none smaller) is refused by the LP itself instead of starting the full LP."""
    from secopt import Channel, Problem
    from secopt.solvers import registry
    from secopt.solvers.average import lp as lp_module

    def problem(N):
        obj = Objective.information_tradeoff(0.3)
        return Problem(paper_system, Channel(0.6, 0.5), obj, truncation=N)

    before = problem(60).solve("lp")
    for module in (registry, lp_module):
        monkeypatch.setattr(module, "LP_MAX_STATES", 2_000)
    coarse = problem(60).solve("lp")
    assert coarse.method == "lp" and coarse.solver.stats["coarse_states"] == 1_312
    assert coarse.objective == pytest.approx(before.objective, rel=1e-12)
    assert np.array_equal(coarse.policy, before.policy)
    assert problem(60).solve().method == "rvi"
    with pytest.raises(
        InputError, match="the full LP on 2,025 states is past the LP's limit of 2,000.*'rvi'"
    ):
        problem(44).solve("lp")
    monkeypatch.setattr(registry, "SUCCESSIVE_LP_MAX_STATES", 3_000)
    with pytest.raises(InputError, match="solve.method 'lp': the model has 3,721 states"):
        problem(60).solve("lp")


def test_solve_lp_refuses_the_full_lp_past_its_limit(monkeypatch):
    """A user's model offers no coarsening: past the (lowered) limit the LP is refused with
    the advice to use RVI, and nothing is solved."""
    from secopt.mdp.core import MDP
    from secopt.solvers.average import lp as lp_module

    m = MDP.from_arrays(np.full((2, 3, 3), 1 / 3), {"c": np.arange(6.0).reshape(3, 2)})
    monkeypatch.setattr(lp_module, "LP_MAX_STATES", 2)
    with pytest.raises(InputError, match="full LP on 3 states.*offers no coarsening.*'rvi'"):
        lp_module.solve_lp(m, Objective({"c": 1.0}))


def test_a_registered_kind_runs_its_own_dp_and_is_forward_checked():
    """A kind registered by a domain is solved by ``dp`` with the forward check: a model
    whose forward evaluation disagrees with its value is an error, not an answer."""
    from secopt.base.errors import CrosscheckError
    from secopt.solvers.result import Result, SolverInfo

    class Words:
        pass

    def solve(model, objective):
        res = Result(
            status="optimal",
            method="dp",
            objective=1.0,
            metrics={},
            solver=SolverInfo("dp", "optimal", 0.0, 0.0),
        )
        object.__setattr__(res, "forward_objective", model.forward)
        return res

    register_kind(ModelKind("words", Words, "a word model", solve))
    try:
        assert select("words", 3)[0].name == "dp"
        with pytest.raises(InputError, match="a word model"):
            select("words", 3, name="lp")
        good, bad = Words(), Words()
        good.forward, bad.forward = 1.0, 1.5
        assert Task(good, Objective({"x": 1})).kind == "words"
        assert run(Task(good, Objective({"x": 1}))).objective == 1.0
        with pytest.raises(CrosscheckError, match="forward evaluation"):
            run(Task(bad, Objective({"x": 1})))
    finally:
        from secopt.solvers import registry

        del registry._KINDS["words"]


def test_a_model_of_no_registered_kind_is_named():
    with pytest.raises(InputError, match="model must be an MDP or a registered model kind"):
        _ = Task(object(), Objective({"x": 1})).kind
