"""The HiGHS adapter (secopt/solvers/backends/highs.py) against other algorithms on the
same problems: policy iteration (exact evaluations) without bounds, the hull of the
deterministic policies with one, and the Clarabel adapter on the paper's model."""

import itertools

import numpy as np
import pytest

from secopt import (
    MDP,
    Channel,
    Constraint,
    InputError,
    Objective,
    evaluate_policy,
    known_model,
    solve,
)
from secopt.solvers.backends.highs import HIGHS_STATUS
from secopt.solvers.backends.scaled_lp import LP_STATUS
from tests.textbook import machine_replacement, mdptoolbox_rand


def test_every_highs_status_has_a_meaning():
    assert set(HIGHS_STATUS.values()) <= set(LP_STATUS)


def test_highs_answers_a_random_model_as_policy_iteration_does():
    m = mdptoolbox_rand(40, 3, 4)[0]
    o = Objective({"reward": -1.0})
    r = solve(m, o, method="lp", solver="HIGHS")
    ref = solve(m, o, method="pi")
    assert r.solver.name == "HIGHS" and r.objective == pytest.approx(ref.objective, rel=1e-12)
    np.testing.assert_array_equal(r.policy, ref.policy)


def test_highs_meets_a_budget_at_the_hull_optimum():
    """Machine replacement with downtime <= 0.1: the optimum over mixtures of the
    deterministic policies (each evaluated exactly; the model is unichain), a one-budget
    LP over 16 points solved here by enumerating pairs."""
    m = machine_replacement()
    o = Objective({"cost": 1.0})
    budget = 0.1
    pts = []
    for acts in itertools.product(range(m.n_actions), repeat=m.n_states):
        ev = evaluate_policy(m, m.deterministic(np.array(acts)))
        pts.append((ev.metrics["cost"], ev.metrics["downtime"]))
    best = min(
        ci if dj <= budget else ((dj - budget) * ci + (budget - di) * cj) / (dj - di)
        for (ci, di), (cj, dj) in itertools.product(pts, pts)
        if di <= budget
    )
    r = solve(m, o, Constraint("downtime", at_most=budget), method="lp", solver="HIGHS")
    assert r.status == "optimal" and r.objective == pytest.approx(best, rel=1e-10)
    assert r.metrics["downtime"] <= budget * (1 + 1e-12)


def test_highs_and_clarabel_agree_on_the_papers_model(paper_system):
    m = known_model(paper_system, Channel(0.6, 0.5), 12)
    o = Objective.information_tradeoff(0.7)
    a = solve(m, o, method="lp", solver="HIGHS")
    b = solve(m, o, method="lp")
    assert a.objective == pytest.approx(b.objective, rel=1e-12)


def test_a_bad_highs_setting_is_named():
    m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    with pytest.raises(InputError, match="settings for HIGHS"):
        solve(m, Objective({"c": 1.0}), method="lp", solver="highs", settings={"method": "simplex"})
