"""CLI on Markov links and power levels: solve (report and JSON), evaluate, heat maps."""

import json

import pytest

from secopt import load
from secopt.models.link_theory import evaluate_link_threshold
from tests.apps.test_cli import run
from tests.helpers import FORMULATIONS

GE = FORMULATIONS / "markov-gilbert-elliott.toml"
POWER = FORMULATIONS / "power-two-levels-energy-budget.toml"
BLOCKED = FORMULATIONS / "markov-correlated-blocked.toml"


def test_solve_json_names_channel_states_and_levels():
    code, out, err = run("solve", POWER, "--json", "--set", "model.truncation=30")
    assert code == 0, err
    d = json.loads(out)
    pol = d["policy"]
    assert pol["coordinates"] == ["n", "n_e", "c"] and pol["shape"] == [31, 31, 2]
    assert pol["channel_states"] == ["good", "bad"]
    assert pol["actions"] == ["wait", "level 1", "level 2"]
    assert pol["powers"] == [0.0, 1.0, 3.0]
    assert len(pol["action_probabilities"][0][0][0]) == 3
    assert "energy" in d["metrics"] and "energy" in d["metric_status"]
    for r in d["basic"]["randomized"]:
        assert r["label"].startswith("(n, n_e, c) = (") and r["coordinates"]["c"] in (0, 1)


def test_report_shows_a_grid_and_thresholds_per_channel_state():
    code, out, err = run("solve", GE, "--set", "model.truncation=30")
    assert code == 0, err
    assert "channel state good (long-run share 0.75" in out  # pi = (0.3, 0.1)/0.4
    assert "channel state bad (long-run share 0.25" in out
    assert out.count("thresholds T(n_e), n_e = 0..15") == 2
    assert "per channel state: good: holds; bad: holds" in out
    assert "cross-check: LP" in out


def test_evaluate_channel_thresholds_json():
    code, out, err = run("evaluate", BLOCKED, "--policy", "threshold:2,0,5", "--json")
    assert code == 0, err
    d = json.loads(out)
    p = load(BLOCKED)
    ref = evaluate_link_threshold(p.system, p.channel, (2, 0, 5))
    assert d["thresholds"] == {"clear": 2, "fading": 0, "blocked": 5}
    assert d["metric_status"] == ref.status
    assert d["metrics"]["eavesdropper_error"] == "inf" and d["infinite"]["eavesdropper_error"]
    # the truncated model (N = 60) approaches the exact finite values from below
    for m in ("estimation_error", "information"):
        assert d["truncated"]["metrics"][m] <= d["metrics"][m] * (1 + 1e-12)
        assert d["truncated"]["metrics"][m] == pytest.approx(d["metrics"][m], rel=1e-6)


@pytest.mark.parametrize(
    "args, needle",
    [
        (("evaluate", GE, "--policy", "threshold:1,2,3"), "needs 1 or 2 value(s)"),
        (
            ("evaluate", GE, "--policy", "threshold:1", "--levels", "2"),
            "levels[0] must be an integer >= 1 and <= 1",
        ),
        (
            (
                "evaluate",
                FORMULATIONS / "paper-infinite-trace-known.toml",
                "--policy",
                "threshold:1",
                "--levels",
                "1",
            ),
            "--levels applies to a link with power levels",
        ),
        (
            ("simulate", GE, "--policy", "threshold:1,2,3", "--steps", "10", "--seed", "1"),
            "needs 1 or 2 value(s)",
        ),
        (
            ("solve", GE, "--set", "channel.transition=[[0.9, 0.2], [0.3, 0.7]]"),
            "channel.transition must be row-stochastic",
        ),
    ],
)
def test_bad_link_input_exit_2_one_line(args, needle):
    code, out, err = run(*args)
    assert code == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_heatmap_per_channel_state(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "h.png"
    code, _, err = run("heatmap", POWER, "--out", out, "--set", "model.truncation=20")
    assert code == 0, err
    assert out.stat().st_size > 10_000


def test_printed_thresholds_use_the_evaluate_convention():
    """The report's T(n_e) means "transmit iff n >= T", as evaluate --policy threshold:T
    does (it printed the largest waiting n, one less). Checked against the policy grid on
    the visited states of each channel state; 'never' where no visited n transmits."""
    import re

    import numpy as np

    p = load(BLOCKED)
    res = p.solve()
    lay = res.model.layout
    grid, mass = res.grid(), lay.grid(res.distribution)
    lines = [ln for ln in res.summary().splitlines() if "thresholds T(n_e)" in ln]
    assert len(lines) == grid.shape[-1]
    N = grid.shape[0] - 1
    for c, line in enumerate(lines):
        values = re.search(r"threshold:T\): (.*)$", line).group(1).split()
        for ne, t in enumerate(values):
            visited = mass[:, ne, c] > 0
            want = np.arange(N + 1) >= (N + 1 if t == "never" else int(t))
            assert np.array_equal(grid[visited, ne, c] >= 0.5, want[visited]), (c, ne)


def test_solves_printed_thresholds_fed_to_evaluate_give_solves_metrics():
    """Round trip of the convention: with the own error and the rate only (weight 30) the
    optimum ignores n_e, so each channel state has one threshold; copied from solve's
    report into evaluate --policy threshold:T1,T2 they evaluate (exactly, untruncated)
    to the metrics solve reports for its own policy extended beyond N."""
    import re

    objective = "objective.minimize={estimation_error = 1.0, transmission_rate = 30.0}"
    code, out, err = run("solve", GE, "--set", objective)
    assert code == 0, err
    per_state = [
        set(re.search(r"threshold:T\): (.*)$", line).group(1).split())
        for line in out.splitlines()
        if "thresholds T(n_e)" in line
    ]
    assert all(len(t) == 1 for t in per_state) and len(per_state) == 2
    thresholds = ",".join(t.pop() for t in per_state)
    assert thresholds == "2,3"  # two different ones, so the order matters too
    code, solved, err = run("solve", GE, "--set", objective, "--json")
    assert code == 0, err
    code, evaluated, err = run("evaluate", GE, "--policy", f"threshold:{thresholds}", "--json")
    assert code == 0, err
    want, got = json.loads(solved)["metrics"], json.loads(evaluated)["metrics"]
    assert want["eavesdropper_error"] == got["eavesdropper_error"] == "inf"  # so rarely sent
    for name in ("estimation_error", "information", "transmission_rate"):
        assert got[name] == pytest.approx(want[name], rel=1e-9), name


@pytest.mark.parametrize("policy", ["optimal", "threshold:1,2"])
def test_simulate_on_a_markov_link_and_power_levels(policy):
    """Monte Carlo on a link with two channel states and two power levels: the optimum (a
    design that randomizes in one state, followed with its probability) or a per-state
    threshold; every light-tailed mean lies within 5 half-widths of the exact value the
    JSON gives as reference (exact evaluation, untruncated)."""
    code, out, err = run(
        "simulate", POWER, "--policy", policy, "--steps", "20000", "--runs", "40",
        "--seed", "7", "--json", "--set", "model.truncation=30",
    )  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    assert set(d["mean"]) == {*d["reference"]} and "energy" in d["mean"]
    checked = [m for m in d["mean"] if not d["heavy_tail"][m]]
    assert {"information", "transmission_rate", "energy"} <= set(checked)
    for m in checked:
        assert abs(d["mean"][m] - d["reference"][m]) <= 5 * d["half_width_95"][m], m


def test_simulate_the_unknown_eavesdropper_on_a_markov_link():
    """`--policy optimal` on the belief model of a Gilbert-Elliott link: the runs follow the
    schedule over (n, belief, c), and each light-tailed mean lies within 5 half-widths of
    the solve's untruncated value (the JSON's reference)."""
    code, out, err = run(
        "simulate", FORMULATIONS / "markov-unknown-gilbert-elliott.toml", "--policy",
        "optimal", "--steps", "20000", "--runs", "40", "--seed", "3", "--json",
        "--set", "solve.method=rvi",
    )  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    checked = [m for m in d["mean"] if not d["heavy_tail"][m] and d["reference"][m] != "inf"]
    assert {"information", "transmission_rate"} <= set(checked)
    for m in checked:
        assert abs(d["mean"][m] - d["reference"][m]) <= 5 * d["half_width_95"][m], m
