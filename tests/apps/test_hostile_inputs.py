"""Hostile inputs III: users' builder files, arrays, output paths, sweep columns and huge
requests. Every case is one ``secopt: error: ...`` line and exit 2 (or, through the API,
an ``InputError`` naming the argument), never a traceback, a hang or a memory error.
The cases are built here, fresh (files written to ``tmp_path``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, Constraint, InputError, Objective, StateLayout, solve
from secopt.apps.cli import main

ROOT = Path(__file__).resolve().parents[2]
P = str(ROOT / "formulations" / "paper-infinite-information-known.toml")

USER_FILE = """
import sys
import numpy as np
from secopt import MDP

def zero(**k):
    return 1 / 0

def deep(**k):
    return deep()

def fails(**k):
    raise ValueError("the user's own message")

def exit3(**k):
    raise SystemExit(3)

def exit7(**k):
    sys.exit(7)

def exit0(**k):
    exit()

def interrupted(**k):
    raise KeyboardInterrupt

def sized(n=2):
    return MDP.from_arrays([np.eye(n)], {"c": np.ones((n, 1))})
"""


def _formulation(tmp_path, builder: str, extra: str = "") -> str:
    path = tmp_path / "f.toml"
    path.write_text(
        f'[model]\nbuilder = "{builder}"\n{extra}\n[objective]\nminimize = {{ c = 1.0 }}\n'
    )
    return str(path)


def _one_line(capsys, argv, code=2) -> str:
    try:
        got = main(argv)
    except SystemExit as exc:  # argparse
        got = exc.code
    err = capsys.readouterr().err.strip()
    assert got == code, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture
def user(tmp_path):
    (tmp_path / "u.py").write_text(USER_FILE)
    (tmp_path / "syntax.py").write_text("def f(:\n")
    (tmp_path / "nul.py").write_bytes(b"x = 1\x00\n")
    (tmp_path / "binary.py").write_bytes(bytes(range(256)))
    (tmp_path / "missing.py").write_text("import no_such_module_secopt_test\n")
    return tmp_path


@pytest.mark.parametrize(
    "builder, named",
    [
        ("syntax.py:f", "raised SyntaxError"),
        ("nul.py:f", "null bytes"),
        ("binary.py:f", "raised SyntaxError"),
        ("missing.py:f", "ModuleNotFoundError: No module named 'no_such_module_secopt_test'"),
        ("u.py:zero", "function 'zero' raised ZeroDivisionError: division by zero (line 7)"),
        ("u.py:deep", "function 'deep' raised RecursionError"),
        ("u.py:fails", "raised ValueError: the user's own message (line 13)"),
        ("u.py:exit3", "function 'exit3' called exit(3)"),
        ("u.py:exit7", "function 'exit7' called exit(7)"),
        ("u.py:exit0", "function 'exit0' called exit(None)"),
        ("u.py:interrupted", "was interrupted (KeyboardInterrupt)"),
        (".bld:f", "'.bld' is not an absolute module name"),
        ("..:f", "'..' is not an absolute module name"),
        ("../../../../etc/passwd:f", "is not an absolute module name"),
        ("u.py:nothing", "has no function 'nothing'"),
    ],
)
def test_a_failing_builder_is_one_line_naming_it(user, capsys, builder, named):
    """The user's exception (even SystemExit) is exit 2, never the user's exit code."""
    err = _one_line(capsys, ["solve", _formulation(user, builder)])
    assert err.startswith("secopt: error: model.builder") or "model.builder" in err, err
    assert named in err, err


def test_traceback_shows_the_users_own_frames(user, capsys):
    code = main(["--traceback", "solve", _formulation(user, "u.py:zero")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" in err and "return 1 / 0" in err


@pytest.mark.parametrize(
    "args, named",
    [
        ("args = 5", "model.args must be a table"),
        ("args = [[1, 2]]", "model.args must be a table"),
        ("[model.args]\nm = 3", "got an unexpected keyword argument 'm'"),
        ('[model.args]\nn = "x"', "function 'sized' raised TypeError"),
        ("[model.args]\nn = 0", "P must have at least one state"),
        ("[model.args]\nn = -3", "function 'sized' raised ValueError"),
    ],
)
def test_model_args_of_the_wrong_type_or_size(user, capsys, args, named):
    err = _one_line(capsys, ["solve", _formulation(user, "u.py:sized", args)])
    assert named in err, err


E = np.eye(2)
C = {"c": np.ones((2, 1))}


@pytest.mark.parametrize(
    "build, named",
    [
        (lambda: MDP.from_arrays([sp.csr_array(E.astype(complex))], C), "P[0] must be real"),
        (lambda: MDP.from_arrays([E], {"c": np.ones((2, 1), complex)}), "must be real"),
        (lambda: MDP.from_arrays(np.zeros((1, 0, 0)), {"c": np.ones((0, 1))}), "at least one"),
        (lambda: MDP.from_arrays([], C), "P must be (A, S, S)"),
        (lambda: MDP.from_arrays([E], {3: np.ones((2, 1))}), "costs key must be a non-empty"),
        (lambda: MDP.from_arrays([E], {None: np.ones((2, 1))}), "costs key must be a non-empty"),
        (lambda: MDP.from_arrays([E], {("a",): np.ones((2, 1))}), "costs key"),
        (lambda: MDP.from_arrays([E], {"": np.ones((2, 1))}), "costs key"),
        (lambda: MDP.from_arrays([E], C, actions=3), "actions must be a sequence of names"),
        (lambda: MDP.from_arrays([E], C, layout="grid"), "layout must be a StateLayout"),
        (
            lambda: MDP.from_arrays([E], C, layout=StateLayout(("a", "b"), (2**40, 2**40))),
            "more than any model can hold",
        ),
        (
            lambda: MDP.from_arrays([E], C, admissible=np.array([[True], [False]])),
            "state 1 has no admissible action",
        ),
        (lambda: MDP(2, "01", "00", E, C, 0, ("a",)), "MDP.state_of must be a non-empty 1-D"),
        (lambda: MDP(2, [0, 1], [0, 0], E, {"c": [1.0, 1.0]}, 0, "a"), "MDP.actions"),
        (
            lambda: MDP.from_pairs(
                [0], [0], sp.csr_array(([1.0], ([0], [0])), shape=(1, 2**31 + 1)), {"c": [1.0]}
            ),
            "state 1 has no admissible action (P has 2147483649 columns",
        ),
        (
            lambda: MDP.from_pairs(
                [0], [0], sp.csr_array(([1.0], ([0], [0])), shape=(1, 2**40)), {"c": [1.0]}
            ),
            "P has 1099511627776 columns",
        ),
        (
            lambda: solve(
                MDP.from_arrays([E], {"c": np.full((2, 1), 1e308)}), Objective({"c": 10.0})
            ),
            "overflow",
        ),
        (
            lambda: solve(
                MDP.from_arrays([E], C), Objective({"c": 1.0}), method="lp", solver="nope"
            ),
            "solver must be an LP solver installed for cvxpy",
        ),
    ],
)
def test_bad_arrays_are_input_errors_naming_the_argument(build, named):
    with pytest.raises(InputError) as info:
        build()
    assert named in str(info.value)


def test_longdouble_and_list_inputs_are_coerced_to_the_same_model():
    """Real inputs of another precision or container give the float64 model (no error)."""
    ref = MDP.from_arrays([E], C)
    ld = MDP.from_arrays(
        [sp.csr_array(E.astype(np.longdouble))], {"c": np.ones((2, 1), np.longdouble)}
    )
    raw = MDP(2, [0, 1], [0, 0], E.tolist(), {"c": [1.0, 1.0]}, 0, ("0",))
    for m in (ld, raw):
        assert m.P.dtype == np.float64 and np.array_equal(m.P.toarray(), ref.P.toarray())
        assert m.metrics["c"].dtype == np.float64


def test_output_paths_are_checked_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "curve.csv").mkdir()
    grid = ["--grid", "channel.reception=0.5:0.6:2"]
    cases = [
        (["heatmap", P, "--out", "afile/x.png"], "is a file, not a folder"),
        (["heatmap", P, "--out", "folder.png"], "is a folder; give a file path"),
        (["heatmap", P, "--out", "/nonexistent/x.png"], "does not exist"),
        (["frontier", P, "--x", "estimation_error", "--y", "information", "--out", "curve.png"],
         "curve.csv' is a folder"),
        (["reproduce", "--out", "afile"], "'afile' is a file; give a folder"),
        (["reproduce", "--out", "/nonexistent/x"], "does not exist"),
        (["sweep", P, *grid, "--out", "afile/x.csv"], "is a file, not a folder"),
        (["sweep", P, *grid, "--out", "folder.png"], "must end in .csv or .parquet"),
    ]  # fmt: skip
    for argv, named in cases:
        assert named in _one_line(capsys, argv), argv


def test_sweep_columns_refuse_a_metric_named_like_one(tmp_path, capsys):
    (tmp_path / "m.py").write_text(
        "import numpy as np\nfrom secopt import MDP\n"
        "def clash(name='status'):\n"
        "    return MDP.from_arrays([np.eye(2)], {'c': np.ones((2, 1)), name: np.ones((2, 1))})\n"
    )
    for name, named in (
        ("status", "a reserved column"),
        ("c_status", "metric 'c' has the columns"),
    ):
        path = _formulation(tmp_path, "m.py:clash", f'[model.args]\nname = "{name}"')
        grid = ["--grid", "objective.minimize.c=[1.0, 2.0]", "--out", str(tmp_path / "s.csv")]
        err = _one_line(capsys, ["sweep", path, *grid])
        assert f"metric {name!r} is also the name of a sweep column" in err and named in err


def test_huge_requests_are_refused_up_front(capsys):
    cases = [
        (["simulate", P, "--policy", "threshold:2", "--steps", str(10**12), "--seed", "1"],
         "would take about"),
        (["reproduce", "--out", "r", "--mc-steps", str(10**13)], "--mc-seeds x --mc-steps"),
        (["reproduce", "--out", "r", "--mc-seeds", str(10**9)], "--mc-seeds must be at most"),
        (["sweep", P, "--grid", "channel.reception=0.5:inf:2"], "two finite numbers"),
        (["solve", P, "--set", "channel.eavesdrop=5e-324"], "smallest normal double"),
    ]  # fmt: skip
    for argv, named in cases:
        assert named in _one_line(capsys, argv), argv


def test_an_infinite_mean_is_the_string_inf_in_json(capsys):
    """threshold:1255 waits 1255 steps before it first transmits, so within 1000 steps the
    error grows as rho(A)^(2k) and its batch variance overflows: the half-width is infinite,
    which strict JSON cannot hold as a number; docs/output.md's convention is the string."""
    argv = ["simulate", P, "--policy", "threshold:1255", "--steps", "1000", "--seed", "1"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)  # strict JSON: parses
    assert out["half_width_95"]["estimation_error"] == "inf"


def test_ctrl_c_is_one_line_and_simulate_keeps_what_its_runs_completed(capsys, monkeypatch):
    """Ctrl-C (a KeyboardInterrupt raised in the 1,201st simulated step of batches of 500):
    simulate prints the estimates of the two batches every run completed, flagged, exit
    130; its transmission rate is 1 exactly (threshold:0 always transmits). Ctrl-C in a
    solve is the one line ``secopt: interrupted``, exit 130."""
    import secopt.analysis.simulate as simulate_module
    import secopt.problem as problem_module

    real, count = simulate_module.advance, {"n": 0}

    def advance(*args):
        count["n"] += 1
        if count["n"] > 1200:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(simulate_module, "advance", advance)
    argv = ["simulate", P, "--policy", "threshold:0", "--steps", "10000", "--runs", "80"]
    assert main([*argv, "--seed", "1", "--json"]) == 130
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["interrupted"] is True and (out["steps"], out["runs"]) == (1000, 80)
    assert out["mean"]["transmission_rate"] == 1.0
    assert "interrupted: the estimates cover the 80 run(s) x 1,000 steps" in captured.err

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(problem_module.Problem, "solve", interrupted)
    assert main(["solve", P]) == 130
    assert capsys.readouterr().err.strip() == "secopt: interrupted"


def test_a_budget_on_a_start_that_may_miss_the_target_is_not_a_traceback():
    m = MDP.from_arrays([E], C, labels={"goal": [1]})
    with pytest.raises(InputError, match="the target may be missed"):
        solve(m, Objective({"c": 1.0}), [Constraint("c", at_most=1.0)], until="goal")
