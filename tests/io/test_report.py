"""Reports and JSON on every model kind, all through the model's StateLayout."""

import json
import warnings

import numpy as np

from secopt import (
    Constraint,
    Objective,
    Problem,
    TruncationWarning,
    finite_model,
    known_model,
    load,
    solve_dp,
    solve_lp,
    solve_rvi,
    unknown_model,
)
from secopt.models.extension import estimation
from secopt.models.measurement import measurement_model
from secopt.models.measurement_dp import solve_measurement
from tests.helpers import FORMULATIONS


def test_known_stationary_report_and_json(paper_system, channel):
    r = solve_rvi(known_model(paper_system, channel, 12), Objective.information_tradeoff(0.05))
    text = r.summary(title="T")
    lines = text.splitlines()
    assert lines[0] == "T" and "policy (rows n = 0..12, columns n_e = 0..12" in text
    row5 = next(line for line in lines if line.startswith("    5 "))
    assert row5.split()[1] == "".join("1" if p >= 0.5 else "0" for p in r.grid()[5])
    d = json.loads(r.to_json())
    assert np.array_equal(np.array(d["policy"]["transmit_probability"]), r.grid())
    assert d["policy"]["coordinates"] == ["n", "n_e"] and d["truncation"]["N"] == 12


def test_unknown_constrained_report_names_the_right_state():
    """Regression: the report printed "randomizes only at (n, n_e) = (293, 1)" for this
    file, dividing a state index of the (n, belief) layout by N + 1. The randomized state is
    found here from the policy itself; its coordinates (n <= N = 10, index n * 2047 +
    belief) and label come from the model's layout."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = load(FORMULATIONS / "design-unknown-min-information-error-budget.toml").solve()
    (s,) = r.randomized()
    lay = r.model.layout
    c = lay.coordinates(s)
    assert 0 <= c["n"] <= 10 and c["n"] * 2047 + c["belief"] == s
    hist = estimation(r.model).params.beliefs.history(c["belief"])
    assert (
        f"randomizes only at (n, belief) = ({c['n']}, {c['belief']} [history {hist}])"
        in r.summary()
    )
    assert "(n, n_e)" not in r.summary()
    d = r.to_dict()
    (entry,) = d["basic"]["randomized"]
    assert entry["coordinates"] == c and entry["state"] == s
    assert 0 < entry["action_probabilities"]["transmit"] < 1


def test_known_constrained_report(paper_system, channel):
    m = known_model(paper_system, channel, 20)
    r = solve_lp(m, Objective({"information": 1.0}), Constraint("estimation_error", at_most=6.0))
    (s,) = r.randomized()
    c = m.layout.coordinates(s)
    text = r.summary()
    assert f"randomizes only at (n, n_e) = ({c['n']}, {c['n_e']})" in text
    assert "duality certificate" in text and "constraint estimation_error <= 6" in text
    d = r.to_dict()
    assert d["constraints"][0]["active"] and d["duality"]["gap"] < 1e-8


def test_unknown_stationary_report(paper_system, channel):
    r = solve_rvi(unknown_model(paper_system, channel, 6), Objective.information_tradeoff(0.05))
    text = r.summary()
    assert "beliefs visited" in text and "[history" in text
    d = r.to_dict()
    B = 2**7 - 1
    assert np.array(d["policy"]["transmit_probability"]).shape == (7, B)
    assert len(d["policy"]["histories"]) == B


def test_finite_reports_cover_every_stage(paper_system, channel):
    """K = 12: the threshold table lists all 12 stages (it stopped at k = 10)."""
    r = solve_dp(finite_model(paper_system, channel, 12), Objective.trace_tradeoff(0.7), 12)
    text = r.summary(stage=5)
    assert "policy at stage k=5" in text and "k=12:" in text
    tp = np.array(r.to_dict()["policy"]["transmit_probability"])
    assert tp.shape == (12, 13, 13) and np.array_equal(tp[4], r.stage_grid(5))


def test_unknown_finite_report_prints_the_policy(paper_system, channel):
    r = solve_dp(
        finite_model(paper_system, channel, 6, "unknown"), Objective.trace_tradeoff(0.7), 6
    )
    text = r.summary(stage=3)
    assert "policy at stage k=3" in text and "n* =" in text and "[history" in text


def test_measurement_report_and_json(paper_system, channel):
    r = solve_measurement(
        measurement_model(paper_system, channel, 5, "unknown"), Objective.trace_tradeoff(0.7)
    )
    assert "Theorem 6.3" in r.summary()
    d = r.to_dict()
    assert [len(p) for p in d["policy"]["transmit_probability"]] == [1, 2, 4, 8, 16]


def test_unbounded_json_is_strict(paper_system, channel):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = Problem(paper_system, channel, Objective.trace_tradeoff(0.7)).solve()
    d = json.loads(r.to_json())
    assert d["objective"] == "-inf" and d["status"] == "unbounded" and not d["success"]
    assert d["truncated_objective_larger_N"]["20"] < d["truncated_objective"]
