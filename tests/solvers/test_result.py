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
