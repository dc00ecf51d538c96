"""Bad and extreme inputs through the command line: each exits 2 with one line on stderr
that names the key or argument, and no traceback (issue: no input crashes, hangs or
exhausts memory). The cases run in this process (``main``); tests/apps/test_cli.py runs
the console entry in a subprocess."""

from pathlib import Path

import pytest

from secopt.apps.cli import main

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
BINARY = DATA / "bin.toml"
BROKEN = DATA / "broken.toml"
F = str(ROOT / "formulations") + "/"
P = F + "paper-infinite-information-known.toml"
FIN = F + "paper-finite-trace-known.toml"
MEAS = F + "paper-finite-measurement-known.toml"
B = F + "design-min-information-error-budget.toml"


def S(*kv):
    return [x for k in kv for x in ("--set", k)]


def SIM(*extra):
    """``simulate`` of the paper's file with ``threshold:2`` and ``extra`` arguments."""
    return ["simulate", P, "--policy", "threshold:2", *extra]


CASES = [
    (["solve", "/nonexistent.toml"], "nonexistent"),
    (["solve", str(BINARY)], "bin.toml"),
    (["solve", str(BROKEN)], "broken.toml"),
    (["solve", str(ROOT / "formulations")], "formulations"),
    (["solve", "/dev/zero"], "not a regular file"),
    (["solve", FIN, *S("model.horizon=600")], "GiB for the DP tables"),
    (["solve", str(DATA / "deep.toml")], "nested too deeply"),
    (["solve", str(DATA / "duplicate.toml")], "'name = \"b\"'"),
    (["solve", P, *S("model.truncation=" + "[" * 3000 + "]" * 3000)], "nested too deeply"),
    (["solve", P, *S("model.truncation=0")], "model.truncation"),
    (["solve", P, *S("model.truncation=-1")], "model.truncation"),
    (["solve", P, *S("model.truncation=2.5")], "model.truncation"),
    (["solve", P, *S('model.truncation="ten"')], "model.truncation"),
    (["solve", P, *S("model.truncation=true")], "model.truncation"),
    (["solve", P, *S("model.truncation=1300")], "truncation"),
    (["solve", P, *S("channel.reception=0")], "channel.reception"),
    (["solve", P, *S("channel.reception=1.5")], "channel.reception"),
    (["solve", P, *S("channel.reception=nan")], "channel.reception"),
    (["solve", P, *S("channel.reception=inf")], "channel.reception"),
    (["solve", P, *S('channel.reception="0.5"')], "channel.reception"),
    (["solve", P, *S("channel.eavesdrop=-0.1")], "channel.eavesdrop"),
    (["solve", P, *S("channel.eavesdrop=[0.1, 0.2]")], "channel"),
    (["solve", P, *S("channel.bogus=1")], "channel.bogus"),
    (["solve", P, *S("system.A=[[1, 2]]")], "A"),
    (["solve", P, *S("system.A=[]")], "A"),
    (["solve", P, *S("system.A=[[nan]]")], "A"),
    (["solve", P, *S('system.A="x"')], "A"),
    (["solve", P, *S("system.C=[[1, 1, 1]]")], "C"),
    (["solve", P, *S("system.Q=[[1, 2], [2, 1]]")], "Q"),
    (["solve", P, *S("system.Q=[[1, 0], [1, 1]]")], "Q"),
    (["solve", P, *S("system.Q=[[1e308, 0], [0, 1e308]]")], "Q"),
    (["solve", P, *S("system.R=[[-1]]")], "R"),
    (["solve", P, *S("system.R=[[0]]")], "R"),
    (["solve", P, *S("system.R=[[1, 0], [0, 1]]")], "R"),
    (["solve", P, *S("system.C=[[0, 0]]")], "detectable"),
    (["solve", P, *S("system.foo=1")], "system.foo"),
    (["solve", P, *S('model.sends="x"')], "model.sends"),
    (["solve", P, *S('model.eavesdropper="x"')], "model.eavesdropper"),
    (["solve", P, *S("model.horizon=0")], "model.horizon"),
    (["solve", P, *S('model.horizon="finite"')], "model.horizon"),
    (["solve", P, *S("model.horizon=-3")], "model.horizon"),
    (["solve", P, *S("model.bogus=1")], "model.bogus"),
    (["solve", P, *S("objective.minimize={}")], "objective"),
    (["solve", P, *S("objective.minimize.bogus=1")], "bogus"),
    (["solve", P, *S("objective.minimize.information=nan")], "information"),
    (["solve", P, *S('objective.minimize.information="a"')], "information"),
    (["solve", P, *S("objective.maximize.information=1")], "objective.maximize"),
    (["solve", P, *S("objective.minimize.energy=1")], "energy"),
    (["solve", P, *S('solve.method="simplex"')], "solve.method"),
    (["solve", P, *S("solve.bogus=1")], "solve.bogus"),
    (["solve", P, *S("bogus=1")], "bogus"),
    (["solve", P, *S("name=3")], "name"),
    (["solve", P, *S("model.truncation")], "override"),
    (["solve", P, *S("=5")], "override"),
    (["solve", P, *S("model.truncation=[1,")], "model.truncation"),
    (["solve", P, "--stage", "3"], "--stage"),
    (["solve", FIN, "--stage", "0"], "--stage"),
    (["solve", FIN, "--stage", "99"], "--stage"),
    (["solve", P, "--method", "simplex"], "--method"),
    (["solve", FIN, "--method", "lp"], "lp"),
    (["solve", B, *S('constraint.0.metric="bogus"')], "constraint.0.metric"),
    (["solve", B, *S("constraint.0.at_most=nan")], "constraint.0.at_most"),
    (["solve", B, *S('constraint.0.at_most="x"')], "constraint.0.at_most"),
    (["solve", B, *S("constraint.0.at_least=7.0")], "constraint"),
    (["solve", B, *S("constraint.0.bogus=1")], "constraint.0.bogus"),
    (["solve", B, *S("constraint.5.at_most=1")], "constraint.5"),
    (["solve", B, *S("constraint=3")], "constraint"),
    (["solve", FIN, *S('constraint=[{metric="estimation_error", at_most=5.0}]')], "constraint"),
    (["solve", P, *S('model.eavesdropper="unknown"', "model.truncation=16")], "truncation"),
    (["evaluate", P], "--policy"),
    (["evaluate", P, "--policy", "threshold:-1"], "--policy"),
    (["evaluate", P, "--policy", "threshold:x"], "--policy"),
    (["evaluate", P, "--policy", "bogus"], "--policy"),
    (["evaluate", P, "--policy", "threshold:99999999999"], "threshold T"),
    (["evaluate", P, "--policy", "threshold:2", "--levels", "1"], "--levels"),
    (["evaluate", FIN, "--policy", "threshold:2"], "horizon"),
    (SIM("--steps", "100", "--seed", "-1"), "seed"),
    (SIM("--steps", "100", "--seed", "1", "--batches", "1"), "batches"),
    (SIM("--steps", "39", "--seed", "1"), "steps"),
    (SIM("--steps", "0", "--seed", "1"), "steps"),
    (SIM("--steps", "100", "--seed", "1", "--runs", "0"), "runs"),
    (SIM("--steps", "100", "--seed", "1", "--runs", "1000000000"), "runs"),
    (SIM("--steps", "10000000000000", "--seed", "1"), "steps"),
    (SIM("--steps", "100", "--seed", "1", "--mode", "x"), "--mode"),
    (["simulate", P, "--policy", "bogus", "--steps", "100", "--seed", "1"], "--policy"),
    (SIM("--steps", "100"), "--seed"),
    (SIM("--steps", "100", "--seed", "1", "--workers", "0"), "workers"),
    (SIM("--steps", "100", "--seed", "1", "--workers", "1000"), "workers"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", "garbage"), "--scheduler 'garbage'"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", ""), "--scheduler ''"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", "tcp://localhost:notaport"), "port"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", "tls://localhost:8786"), "TLS"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", "ucx://localhost:8786"), "scheme"),
    (SIM("--steps", "100", "--seed", "1", "--scheduler", "inproc://x:1"), "scheme"),
    (
        ["frontier", P, "--x", "estimation_error", "--y", "information", "--points", "10**12"],
        "--points",
    ),
    (
        [
            "frontier",
            P,
            "--x",
            "estimation_error",
            "--y",
            "information",
            "--points",
            "1000000000000",
        ],
        "points",
    ),
    (
        ["frontier", P, "--x", "estimation_error", "--y", "information", "--scheduler", "x"],
        "--scheduler",
    ),
    (["sweep", P, "--grid", "channel.eavesdrop=0:1:10000000000"], "at most 1,000,000"),
    (
        [
            "sweep",
            P,
            "--grid",
            "channel.eavesdrop=0.1:0.9:1000",
            "--grid",
            "channel.reception=0.1:0.9:2000",
        ],
        "more than 1,000,000",
    ),
    (["simulate", FIN, "--policy", "threshold:2", "--steps", "100", "--seed", "1"], "simulate"),
    (["frontier", P, "--x", "bogus", "--y", "information"], "bogus"),
    (["frontier", P, "--x", "information", "--y", "information"], "must differ"),
    (["frontier", P, "--x", "estimation_error", "--y", "information", "--points", "0"], "points"),
    (["frontier", P, "--x", "estimation_error", "--y", "information", "--x-max", "-1"], "--x-max"),
    (["frontier", P, "--x", "estimation_error", "--y", "information", "--x-max", "nan"], "--x-max"),
    (["frontier", P, "--x", "information", "--y", "information"], "--x and --y must differ"),
    (["frontier", P, "--x", "estimation_error", "--y", "information", "--out", "f.txt"], "--out"),
    (
        [
            "frontier",
            P,
            "--x",
            "estimation_error",
            "--y",
            "information",
            "--out",
            "/nonexistent/f.csv",
        ],
        "--out",
    ),
    (["frontier", FIN, "--x", "estimation_error", "--y", "information"], "horizon"),
    (["heatmap", P, "--out", "h.txt"], "--out"),
    (["heatmap", P, "--out", "/nonexistent/h.png"], "--out"),
    (["heatmap", P, "--stage", "3", "--out", "h.png"], "--stage"),
    (["heatmap", FIN, "--stage", "0", "--out", "h.png"], "--stage"),
    (["heatmap", MEAS, "--stage", "5", "--out", "h.png"], "measurement"),
    (["heatmap", F + "paper-infinite-information-unknown.toml", "--out", "h.png"], "eavesdropper"),
    (["reproduce", "--mc-steps", "0"], "--mc-steps"),
    (["reproduce", "--mc-seeds", "-1"], "--mc-seeds"),
    (["reproduce", "--out", "/nonexistent/dir/x"], "--out"),
    (["sweep", P, "--grid", "x"], "--grid"),
    (["sweep", B, "--grid", "constraint.1.at_most=[1.0]", "--workers", "1"], "constraint.1.metric"),
    (
        ["sweep", B, "--grid", "constraint.5.at_most=[1.0]", "--workers", "1"],
        "index 5 out of range",
    ),
    (["solve"], "file"),
    (["bogus"], "bogus"),
    ([], "command"),
]


def test_there_are_at_least_80_cases():
    assert len(CASES) >= 80


@pytest.mark.parametrize("argv, named", CASES, ids=[" ".join(a[:1] + a[2:])[:60] for a, _ in CASES])
def test_bad_input_is_one_line_exit_2(argv, named, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # outputs such as h.png land here
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert named in err, err
    assert "Traceback" not in err


def test_warnings_on_success_are_one_line_in_one_format(capsys):
    """A run that warns (heavy tails) prints each warning as 'secopt: warning: KIND: ...',
    with no source path, and succeeds."""
    code = main(SIM("--steps", "20000", "--seed", "1"))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0 and err
    assert all(line.startswith("secopt: warning: ") and ".py:" not in line for line in err)
