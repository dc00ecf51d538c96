"""Bad inputs through the Python API: each raises an InputError (a ValueError) naming the
argument, never AttributeError, IndexError, TypeError or ZeroDivisionError, and never
runs on with a silent answer."""

import numpy as np
import pytest

from secopt import (
    Channel,
    Constraint,
    InputError,
    MarkovChannel,
    Objective,
    Problem,
    System,
    evaluate_link_threshold,
    evaluate_policy,
    evaluate_threshold,
    finite_model,
    frontier,
    known_model,
    load,
    simulate,
    solve_dp,
    solve_lp,
    solve_pi,
    solve_rvi,
    sweep,
    unknown_model,
)
from secopt.io.formulation import apply_overrides, to_problem
from tests.helpers import FORMULATIONS

PAPER = str(FORMULATIONS / "paper-infinite-information-known.toml")
S0 = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
CH = Channel(0.6, 0.6)
M = known_model(S0, CH, 5)
OBJ = Objective.information_tradeoff(0.3)
FM = finite_model(S0, CH, 5)

CASES = {
    "known_model str system": lambda: known_model("sys", CH, 5),
    "known_model tuple channel": lambda: known_model(S0, (0.6, 0.6), 5),
    "known_model N=0": lambda: known_model(S0, CH, 0),
    "known_model N=2.5": lambda: known_model(S0, CH, 2.5),
    "unknown_model N=30": lambda: unknown_model(S0, CH, 30),
    "solve_rvi dict": lambda: solve_rvi(M, {"information": 1}),
    "solve_lp dict": lambda: solve_lp(M, {"information": 1}),
    "solve_pi dict": lambda: solve_pi(M, {"information": 1}),
    "evaluate_policy dict": lambda: evaluate_policy(
        M, np.ones((M.n_states, 2)) / 2, {"information": 1}
    ),
    "Problem str system": lambda: Problem("S0", CH, OBJ),
    "Problem dict objective": lambda: Problem(S0, CH, {"information": 1}).solve(),
    "solve_rvi tol=-1": lambda: solve_rvi(M, OBJ, tol=-1),
    "solve_rvi tol=nan": lambda: solve_rvi(M, OBJ, tol=float("nan")),
    "solve_rvi max_iter=0": lambda: solve_rvi(M, OBJ, max_iter=0),
    "solve_rvi max_iter=2.5": lambda: solve_rvi(M, OBJ, max_iter=2.5),
    "solve_rvi tie_tol=-1": lambda: solve_rvi(M, OBJ, tie_tol=-1),
    "solve_rvi tau=2": lambda: solve_rvi(M, OBJ, tau=2),
    "evaluate_policy strings": lambda: evaluate_policy(M, ["a", "b"]),
    "evaluate_policy zero weight": lambda: evaluate_policy(
        M, M.deterministic(np.ones(M.n_states, int)), weight=np.zeros(M.n_states)
    ),
    "evaluate_policy short weight": lambda: evaluate_policy(
        M, M.deterministic(np.ones(M.n_states, int)), weight=np.ones(3)
    ),
    "evaluate_policy wrong shape": lambda: evaluate_policy(M, np.ones((3, 2))),
    "evaluate_policy probs 2": lambda: evaluate_policy(M, np.full((M.n_states, 2), 2.0)),
    "simulate policy 1.5": lambda: simulate(S0, CH, 1.5, steps=100, seed=1),
    "simulate policy -1": lambda: simulate(S0, CH, -1, steps=100, seed=1),
    "simulate 1-D grid": lambda: simulate(S0, CH, np.ones(6), steps=100, seed=1),
    "simulate wrong grid shape": lambda: simulate(S0, CH, np.ones((3, 4)), steps=100, seed=1),
    "simulate grid prob 2": lambda: simulate(S0, CH, np.full((6, 6), 2.0), steps=100, seed=1),
    "simulate grid prob nan": lambda: simulate(S0, CH, np.full((6, 6), np.nan), steps=100, seed=1),
    "simulate chunk 0": lambda: simulate(S0, CH, 2, steps=100, seed=1, chunk=0),
    "simulate seed -1": lambda: simulate(S0, CH, 2, steps=100, seed=-1),
    "simulate str system": lambda: simulate("S0", CH, 2, steps=100, seed=1),
    "solve_dp K=-1": lambda: solve_dp(FM, OBJ, -1),
    "solve_dp K=7 on 5": lambda: solve_dp(FM, OBJ, 7),
    "finite_model eaves x": lambda: finite_model(S0, CH, 5, "x"),
    "finite_model K=0": lambda: finite_model(S0, CH, 0),
    "load None": lambda: load(None),
    "load missing": lambda: load("/nonexistent.toml"),
    "to_problem list": lambda: to_problem([]),
    "to_problem empty": lambda: to_problem({}),
    "apply_overrides str": lambda: apply_overrides({}, "model.truncation=5"),
    "Channel 1.5": lambda: Channel(1.5, 0.5),
    "Channel str": lambda: Channel("a", 0.5),
    "Constraint metric the model lacks": lambda: solve_lp(M, OBJ, Constraint("bogus", at_most=1)),
    "Constraint empty metric": lambda: Constraint("", at_most=1),
    "Constraint none": lambda: Constraint("information"),
    "Objective metric the model lacks": lambda: solve_lp(M, Objective({"bogus": 1})),
    "Objective metric the paper lacks": lambda: Problem(S0, CH, Objective({"bogus": 1})),
    "Objective int metric": lambda: Objective({3: 1}),
    "Objective.from_weights int": lambda: Objective.from_weights(3),
    "Problem.replace unknown field": lambda: Problem(S0, CH, OBJ, truncation=6).replace(foo=1),
    "simulate policy str": lambda: simulate(S0, CH, "abc", steps=100, seed=1),
    "simulate policy None": lambda: simulate(S0, CH, None, steps=100, seed=1),
    "simulate executor str": lambda: simulate(S0, CH, 2, steps=100, seed=1, executor="x"),
    "simulate model str": lambda: simulate(S0, CH, 2, steps=100, seed=1, model="x"),
    "sweep client str": lambda: sweep(PAPER, {"model.truncation": [5]}, client="x"),
    "frontier constraints int": lambda: frontier(
        M, "estimation_error", "information", constraints=1
    ),
    "solve_lp settings type": lambda: solve_lp(M, OBJ, settings={"max_iter": "x"}),
    "Objective nan": lambda: Objective({"information": float("nan")}),
    "Objective list": lambda: Objective([1, 2]),
    "evaluate_threshold T=-1": lambda: evaluate_threshold(S0, CH, -1),
    "evaluate_threshold T=1.5": lambda: evaluate_threshold(S0, CH, 1.5),
    "evaluate_threshold str channel": lambda: evaluate_threshold(S0, "ch", 2),
    "frontier bad metric": lambda: frontier(M, "bogus", "information"),
    "frontier points 0": lambda: frontier(M, "estimation_error", "information", points=0),
    "MarkovChannel not stochastic": lambda: MarkovChannel(
        [[0.5, 0.4], [0.3, 0.7]], [0.9, 0.4], [0.5, 0.1]
    ),
    "MarkovChannel bad observed": lambda: MarkovChannel(
        [[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], [0.5, 0.1], observed="x"
    ),
    "evaluate_link_threshold wrong len": lambda: evaluate_link_threshold(
        S0, MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], [0.5, 0.1]), (1, 2, 3)
    ),
    "sweep empty grid": lambda: sweep(PAPER, {}, workers=1),
    "sweep bad key": lambda: sweep(PAPER, {"model.bogus": [1]}, workers=1),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_api_input_is_an_input_error(name):
    with pytest.raises(InputError) as info:
        CASES[name]()
    assert isinstance(info.value, ValueError)
    assert str(info.value)


def test_a_single_constraint_is_accepted():
    """Problem(constraints=Constraint(...)) is the one-element tuple."""
    c = Constraint("estimation_error", at_most=6.0)
    p = Problem(S0, CH, Objective({"information": 1.0}), constraints=c, truncation=10)
    assert p.constraints == (c,)
