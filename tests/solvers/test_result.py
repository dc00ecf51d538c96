"""The result family: frozen, typed, success/message, short repr, JSON round trip."""

import dataclasses
import json

import pytest

from secopt import (
    FiniteResult,
    Objective,
    StationaryResult,
    finite_model,
    known_model,
    solve_dp,
    solve_rvi,
)
from secopt.models.results import EstimationResult


def test_stationary_result_api(paper_system, channel):
    r = solve_rvi(known_model(paper_system, channel, 8), Objective.information_tradeoff(0.3))
    assert isinstance(r, StationaryResult) and r.success and r.status == "optimal"
    assert isinstance(r, EstimationResult)  # the counter model's finisher reads it
    assert r.grid().shape == (9, 9) and r.truncation.N == 8
    assert repr(r).startswith("EstimationResult(status='optimal', method='rvi', objective=")
    assert len(repr(r)) < 150
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = "infeasible"
    d = json.loads(r.to_json())
    assert d["objective"] == pytest.approx(r.objective) and d["metrics"] == pytest.approx(
        dict(r.metrics)
    )
    assert "status     optimal" in r.summary()


def test_finite_result_api(paper_system, channel):
    r = solve_dp(finite_model(paper_system, channel, 4), Objective.trace_tradeoff(0.7), 4)
    assert isinstance(r, FiniteResult) and r.success
    assert r.stage_grid(4).shape == (5, 5) and r.policy.sum(axis=-1).min() == 1.0
    assert json.loads(r.to_json())["horizon"] == 4


def test_sigma_is_the_action_per_state_and_none_where_the_policy_randomizes():
    """Machine replacement by hand (tests/solvers/test_solve.py's doctest model): keep at
    wear 0, repair at 1 and 2, gain 2.5/3. With the repair rate capped at 1/4 the optimum
    must randomize (repairing at 1 has rate 1/3 > 1/4; repairing only at 2, the policy
    (keep, keep, repair), has rate 1/5 < 1/4 and the larger gain 0.9, so the binding cap
    mixes them)."""
    import secopt
    from secopt import MDP, Constraint, Objective

    keep = [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]
    repair = [[1.0, 0.0, 0.0]] * 3
    m = MDP.from_arrays(
        [keep, repair],
        {"cost": [[0, 2.5], [1, 2.5], [4, 2.5]], "repairs": [[0, 1], [0, 1], [0, 1]]},
        actions=("keep", "repair"),
    )
    res = secopt.solve(m, Objective({"cost": 1.0}))
    assert res.sigma.tolist() == [0, 1, 1]
    assert res.sigma_names == ("keep", "repair", "repair")
    assert secopt.solve(m, Objective({"cost": 1.0}), discount=0.9).sigma_names is not None
    capped = secopt.solve(m, Objective({"cost": 1.0}), Constraint("repairs", at_most=0.25))
    assert capped.randomized_states == 1
    assert capped.sigma is None and capped.sigma_names is None


def test_replace_is_dataclasses_replace_without_a_second_init():
    """``Result.replace`` and ``SolverInfo.with_route`` copy the fields
    (``secopt.solvers.parts.frozen_copy``): every field equal to what
    ``dataclasses.replace`` gives, the original unchanged, an unknown field a TypeError."""
    import numpy as np

    from secopt import MDP, solve

    m = MDP.from_arrays(np.full((2, 2, 2), 0.5), {"cost": [[1.0, 2.0], [3.0, 0.5]]})
    r = solve(m, Objective({"cost": 1.0}))
    fast, slow = r.replace(status="user_limit"), dataclasses.replace(r, status="user_limit")
    assert type(fast) is type(slow) and r.status == "optimal"
    for f in dataclasses.fields(r):
        assert getattr(fast, f.name) is getattr(slow, f.name), f.name
    assert r.solver.with_route("why").route == "why" and r.solver.route != "why"
    with pytest.raises(TypeError, match="no field colour"):
        r.replace(colour="red")
