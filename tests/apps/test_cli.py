"""CLI: exit codes, one-line errors, JSON contract keys, overrides."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from secopt.apps.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "formulations" / "paper-infinite-information-known.toml"


def run(*args):
    """Run the CLI in a subprocess (checks the console entry and that no traceback leaks)."""
    p = subprocess.run(
        [sys.executable, "-m", "secopt.apps.cli", *map(str, args)], capture_output=True, text=True
    )
    return p.returncode, p.stdout, p.stderr


def test_solve_json_contract():
    code, out, err = run("solve", PAPER, "--json", "--set", "model.truncation=20")
    assert code == 0, err
    d = json.loads(out)
    for key in (
        "status",
        "objective",
        "metrics",
        "policy",
        "randomized_states",
        "truncation",
        "crosscheck",
        "solver",
    ):
        assert key in d
    assert set(d["metrics"]) == {
        "estimation_error",
        "eavesdropper_error",
        "information",
        "transmission_rate",
    }
    grid = d["policy"]["transmit_probability"]
    assert len(grid) == 21 and all(len(r) == 21 for r in grid)
    assert d["truncation"]["N"] == 20 and 0 <= d["truncation"]["boundary_mass"] <= 1
    assert set(d["crosscheck"]) >= {"lp", "rvi", "pi", "dp", "policy_mismatches"}
    assert d["crosscheck"]["lp"] == pytest.approx(d["crosscheck"]["rvi"], rel=1e-8)
    assert set(d["solver"]) == {"name", "status", "setup_time_s", "solve_time_s", "route"}
    assert d["status"] == "optimal" and d["success"] is True


def test_set_override_changes_the_answer(capsys):
    assert main(["solve", str(PAPER), "--json", "--set", "model.truncation=30"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert (
        main(
            [
                "solve",
                str(PAPER),
                "--json",
                "--set",
                "model.truncation=30",
                "--set",
                "objective.minimize.estimation_error=0.05",
                "--set",
                "objective.minimize.information=0.95",
                "--method",
                "rvi",
            ]
        )
        == 0
    )
    b = json.loads(capsys.readouterr().out)
    assert b["objective"] < a["objective"]
    # beta = 0.05 is a non-trivial schedule: it waits somewhere
    assert b["metrics"]["transmission_rate"] < 1


def test_human_report_has_grid_and_crosscheck(capsys):
    assert main(["solve", str(PAPER), "--set", "model.truncation=12"]) == 0
    out = capsys.readouterr().out
    assert "objective" in out and "cross-check" in out and "threshold structure" in out
    assert "   12 " in out  # last grid row


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["system.A=[[1,2,3]]"], "system.A must be square"),
        (["system.C=[[1,1,1]]"], "system.C"),
        (["system.Q=[[1,0.5],[0,1]]"], "system.Q must be symmetric"),
        (["system.Q=[[1,2],[2,1]]"], "system.Q must be positive semidefinite"),
        (["system.R=[[0]]"], "system.R must be positive definite"),
        (["system.A=[[0.8,0],[0,1.2]]", "system.C=[[1,0]]"], "detectable"),
        (["channel.reception=1.5"], "channel.reception"),
        (["channel.eavesdrop=0"], "channel.eavesdrop"),
        (['channel.reception="high"'], "channel.reception"),
        (["model.truncation=0"], "model.truncation"),
        (["model.truncation=2.5"], "model.truncation"),
        (["model.colour=1"], "model.colour"),
        (["objective.minimize.bogus=1"], "bogus"),
        (['solve.method="simplex"'], "solve.method"),
        (['constraint.0.metric="estimation_error"'], "at_most or at_least"),
        (['constraint.0.metric="nope"', "constraint.0.at_most=1"], "nope"),
        (['constraint.0.metric="information"', "constraint.0.at_most=nan"], "finite"),
        (['model.horizon="forever"'], "model.horizon"),
        (['model.sends="measurement"'], "model.horizon"),
        (["noequals"], "KEY=VALUE"),
    ],
)
def test_bad_input_exit_2_one_line(overrides, needle):
    args = ["solve", PAPER]
    for o in overrides:
        args += ["--set", o]
    code, out, err = run(*args)
    assert code == 2, (code, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert needle in err


def test_malformed_toml(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[system\nA = 1")
    code, _, err = run("solve", f)
    assert code == 2 and "malformed TOML" in err and err.count("\n") == 1


def test_missing_file_and_bad_method():
    assert run("solve", "does-not-exist.toml")[0] == 2
    code, _, err = run("solve", PAPER, "--method", "xx")
    assert code == 2 and err.count("\n") == 1


def test_infeasible_exit_3_with_range():
    """Always-transmit minimises E[tr P]; its closed form is 4.4389964... at N = 10, so a
    budget of 2.0 is infeasible and the range starts at that value."""
    code, out, err = run(
        "solve",
        PAPER,
        "--json",
        "--set",
        'constraint.0.metric="estimation_error"',
        "--set",
        "constraint.0.at_most=2.0",
    )
    assert code == 3
    d = json.loads(out)
    lo, hi = d["ranges"]["estimation_error"]
    assert lo == pytest.approx(4.438996498660, rel=1e-8) and hi > lo
    assert "achievable" in err


def test_unbounded_trace_objective_is_reported():
    code, out, err = run(
        "solve", ROOT / "formulations" / "paper-infinite-trace-known.toml", "--json"
    )
    assert code == 0
    d = json.loads(out)
    assert d["status"] == "unbounded" and d["objective"] == "-inf"
    # the truncated optimum falls with N: it is an artefact, reported as such
    assert d["truncated_objective_larger_N"]["20"] < d["truncated_objective"]


def test_diverging_problem_is_reported():
    # critical reception for the paper's A is 1 - 1/rho^2 = 0.4228
    code, out, _ = run("solve", PAPER, "--json", "--set", "channel.reception=0.3")
    assert code == 0
    d = json.loads(out)
    assert d["status"] == "diverges" and d["objective"] == "inf"


def test_frontier_csv_and_png(tmp_path):
    code, out, err = run(
        "frontier",
        PAPER,
        "--x",
        "estimation_error",
        "--y",
        "information",
        "--points",
        "7",
        "--set",
        "model.truncation=15",
    )
    assert code == 0, err
    rows = out.strip().splitlines()
    assert rows[0].startswith("x,y,multiplier,policy_id")
    # the 7 points (mixtures, or vertices) and every vertex in range, each vertex once
    ids = [r.split(",")[3] for r in rows[1:]]
    vertices = [i for i in ids if not i.startswith("mix:")]
    assert vertices == [f"v{j}" for j in range(len(vertices))]
    assert 1 <= len(ids) - len(vertices) <= 7 and len(ids) >= 8
    xs = [float(r.split(",")[0]) for r in rows[1:]]
    ys = [float(r.split(",")[1]) for r in rows[1:]]
    assert xs == sorted(xs) and ys == sorted(ys, reverse=True)
    png = tmp_path / "f.png"
    code, _, err = run(
        "frontier",
        PAPER,
        "--x",
        "estimation_error",
        "--y",
        "information",
        "--out",
        png,
        "--set",
        "model.truncation=15",
    )
    if "matplotlib" in err:
        pytest.skip("matplotlib not installed")
    assert code == 0 and png.stat().st_size > 1000 and (tmp_path / "f.csv").exists()


def test_frontier_bad_metric_exit_2():
    code, _, err = run("frontier", PAPER, "--x", "estimation_error", "--y", "bogus")
    assert code == 2 and "bogus" in err and err.count("\n") == 1


def test_constrained_solve_reports_basic_and_duality():
    code, out, err = run(
        "solve", ROOT / "formulations" / "design-min-information-error-budget.toml", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["randomized_states"] == 1 and d["basic"]["basic"] is True
    # the pinned answer (tests/regression) randomizes at state 65 = 1 * 61 + 4, i.e. (1, 4)
    assert d["basic"]["randomized"][0]["coordinates"] == {"n": 1, "n_e": 4}
    assert d["duality"]["gap"] < 1e-8
    (c,) = d["constraints"]
    assert c["active"] and c["multiplier"] > 0


def test_unknown_compare_known_json():
    f = ROOT / "formulations" / "paper-infinite-information-unknown.toml"
    code, out, err = run("solve", f, "--json", "--compare-known", "--set", "model.truncation=6")
    assert code == 0, err
    d = json.loads(out)
    B = 2**7 - 1
    assert (
        len(d["policy"]["transmit_probability"]) == 7
        and len(d["policy"]["transmit_probability"][0]) == B
    )
    assert len(d["policy"]["beliefs"]) == B and len(d["policy"]["histories"]) == B
    assert d["value_of_information"] >= 0
    assert d["known"]["truncated"]["objective"] <= d["truncated"]["objective"]


def test_compare_known_needs_unknown():
    code, _, err = run("solve", PAPER, "--compare-known")
    assert code == 2 and "compare_known" in err


def test_finite_json_layout():
    f = ROOT / "formulations" / "paper-finite-trace-known.toml"
    code, out, err = run("solve", f, "--json", "--set", "model.horizon=6")
    assert code == 0, err
    d = json.loads(out)
    tp = d["policy"]["transmit_probability"]
    assert len(tp) == 6 and len(tp[0]) == 7 and len(tp[0][0]) == 7  # [k-1][n][n_e], n, n_e in 0..K
    assert d["horizon"] == 6 and len(d["stage_metrics"]["estimation_error"]) == 6


@pytest.mark.parametrize(
    "file, overrides, needle",
    [
        ("paper-finite-trace-known.toml", ["model.horizon=0"], "model.horizon"),
        ("paper-finite-trace-unknown.toml", ["model.horizon=17"], "Phi^N"),
        (
            "paper-finite-measurement-known.toml",
            ['model.horizon="infinite"'],
            "finite horizon only",
        ),
        ("paper-finite-measurement-known.toml", ["model.horizon=13"], "limit is K = 12"),
        ("paper-finite-trace-known.toml", ['solve.method="lp"'], "'dp'"),
        (
            "paper-finite-trace-known.toml",
            ['constraint.0.metric="information"', "constraint.0.at_most=1"],
            "infinite horizon only",
        ),
    ],
)
def test_finite_bad_inputs_exit_2(file, overrides, needle):
    args = ["solve", ROOT / "formulations" / file]
    for o in overrides:
        args += ["--set", o]
    code, _, err = run(*args)
    assert code == 2 and needle in err and err.count("\n") == 1


def test_heatmap_png(tmp_path):
    out = tmp_path / "k4.png"
    code, _, err = run(
        "heatmap",
        ROOT / "formulations" / "paper-finite-trace-known.toml",
        "--stage",
        "4",
        "--out",
        out,
    )
    if "matplotlib" in err:
        pytest.skip("matplotlib not installed")
    assert code == 0 and out.stat().st_size > 1000


def test_an_infinite_horizon_heatmap_crops_unless_the_whole_grid_is_asked(tmp_path, monkeypatch):
    """``--whole-grid`` reaches the plot (the crop itself is derived by hand in
    tests/io/test_plots.py); an infinite horizon draws the stationary policy (no stage)."""
    import secopt.io.plots as plots
    from secopt.apps.cli import main

    seen = []
    monkeypatch.setattr(plots, "plot_stage", lambda res, k, path, **kw: seen.append((k, kw)))
    f = ROOT / "formulations" / "paper-infinite-information-known.toml"
    for flag in ([], ["--whole-grid"]):
        out = str(tmp_path / "h.png")
        assert main(["heatmap", str(f), "--set", "model.truncation=10", "--out", out, *flag]) == 0
    assert seen == [(None, {"whole_grid": False}), (None, {"whole_grid": True})]


def test_measurement_json():
    f = ROOT / "formulations" / "paper-finite-measurement-unknown.toml"
    code, out, err = run("solve", f, "--json", "--set", "model.horizon=5")
    assert code == 0, err
    d = json.loads(out)
    assert [len(p) for p in d["policy"]["transmit_probability"]] == [1, 2, 4, 8, 16]
    assert sum(d["structure_violations"]["i"]) == 0


def test_evaluate_json_and_inf():
    code, out, err = run("evaluate", PAPER, "--policy", "threshold:2", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["metrics"]["eavesdropper_error"] == "inf" and d["paper_condition"]["holds"]
    assert d["metrics"]["transmission_rate"] == pytest.approx(1 / (1 + 0.6 * 2), rel=1e-14)


@pytest.mark.parametrize(
    "cmd, policy",
    [
        ("evaluate", "threshold:-1"),
        ("evaluate", "greedy"),
        ("evaluate", "threshold:x"),
        ("simulate", "threshold:-2"),
        ("simulate", "random"),
    ],
)
def test_bad_policies_exit_2(cmd, policy):
    extra = ["--steps", "100", "--seed", "1"] if cmd == "simulate" else []
    code, _, err = run(cmd, PAPER, "--policy", policy, *extra)
    assert code == 2 and err.count("\n") == 1 and "--policy" in err


def test_simulate_json_reproducible():
    args = (
        "simulate",
        PAPER,
        "--policy",
        "threshold:0",
        "--steps",
        "2000",
        "--runs",
        "10",
        "--seed",
        "5",
        "--json",
    )
    a, b = run(*args), run(*args)
    assert a[0] == 0 and a[1] == b[1]
    d = json.loads(a[1])
    assert d["mean"]["transmission_rate"] == 1.0 and d["reference_kind"] == "exact"


def test_short_runs_are_compared_with_their_exact_transient():
    """20-step runs from n = n_e = 0 estimate the expected 20-step average, not the
    long-run value: the JSON gives both, and the light-tailed metrics' means lie within
    four half-widths of the transient reference while the transmission rate's long-run
    value is far outside its interval. That value, by a renewal argument: with threshold
    2 a cycle is two waits and a geometric number of transmissions (mean 1/lambda), so
    the rate is (1/lambda) / (2 + 1/lambda) = 1/(2 lambda + 1) = 5/11 at lambda = 0.6."""
    code, out, err = run(
        "simulate",
        PAPER,
        "--policy",
        "threshold:2",
        "--steps",
        "20",
        "--runs",
        "20000",
        "--seed",
        "3",
        "--json",
    )
    assert code == 0
    d = json.loads(out)
    for k in ("information", "transmission_rate"):
        gap = abs(d["mean"][k] - d["transient_reference"][k])
        assert gap <= 4 * d["half_width_95"][k]
    rate = d["mean"]["transmission_rate"]
    assert d["reference"]["transmission_rate"] == pytest.approx(5 / 11, rel=1e-12)
    assert abs(rate - 5 / 11) > 10 * d["half_width_95"]["transmission_rate"]


def test_long_runs_far_from_the_long_run_value_are_flagged():
    """500 steps are too many for the exact transient (> MAX_TRANSIENT_STEPS). The 20-step
    runs above fall short of 5/11 by about 0.027 per step, a deficit of about half a
    transmission per run, which 500 steps dilute to ~1e-3: still about seven of the
    ~1.9e-4 half-widths that 20,000 runs give, so the command warns."""
    code, _, err = run(
        "simulate",
        PAPER,
        "--policy",
        "threshold:2",
        "--steps",
        "500",
        "--runs",
        "20000",
        "--seed",
        "3",
    )
    assert code == 0
    assert "transmission_rate differ from the long-run values" in err


def test_simulate_requires_seed():
    code, _, err = run("simulate", PAPER, "--policy", "threshold:1", "--steps", "10")
    assert code == 2 and "--seed" in err


def test_report_header_is_not_the_stale_description(capsys):
    """The file's description says N = 10; after --set model.truncation=40 the header names
    the overrides instead of repeating it."""
    assert main(["solve", str(PAPER), "--set", "model.truncation=40"]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "N = 10" not in head and "with --set model.truncation=40" in head


def test_help_names_the_metrics_and_exit_codes():
    code, out, _ = run("--help")
    assert code == 0
    for word in ("estimation_error", "information", "energy", "exit codes", "130"):
        assert word in out


def test_heatmap_defaults_to_the_last_stage_and_writes_pdf(tmp_path, capsys):
    out = tmp_path / "h.pdf"
    fin = ROOT / "formulations" / "paper-finite-trace-known.toml"
    assert main(["heatmap", str(fin), "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"%PDF"
