"""Formulation files that name a builder of a user's model (secopt.io.builder)."""

import json
import sys
from pathlib import Path

import pytest

from secopt import Constraint, InputError, Objective
from secopt.apps.cli import main
from secopt.io.builder import to_user_formulation
from secopt.io.formulation import read
from tests.helpers import highs_occupation_lp

ROOT = Path(__file__).resolve().parents[2]
FILE = ROOT / "examples" / "machine_replacement.toml"


def test_the_example_file_solves_its_cmdp(capsys):
    """secopt solve on examples/machine_replacement.toml: the certified constrained
    optimum equals HiGHS on the occupation LP of the same model, built in the test."""
    form = to_user_formulation(read(FILE), FILE.parent)
    assert form.constraints == (Constraint("downtime", at_most=0.1),)
    ref = highs_occupation_lp(form.model, Objective({"cost": 1.0}), [("downtime", "<=", 0.1)])
    assert main(["solve", str(FILE), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "optimal" and out["objective"] == pytest.approx(ref, rel=1e-9)
    assert out["policy"]["actions"] == ["keep", "repair"]
    assert main(["solve", str(FILE)]) == 0
    assert "machine-replacement" in capsys.readouterr().out


def test_overrides_reach_the_builder_and_the_criterion(capsys):
    """--set model.args.* are the builder's arguments; solve.discount picks the criterion."""
    code = main(
        ["solve", str(FILE), "--set", "model.args.wear=3", "--set", "solve.discount=0.9", "--json"]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["criterion"] == "discounted" and len(out["values"]) == 3


def test_a_module_builder_on_the_path(tmp_path, monkeypatch):
    (tmp_path / "mymodels.py").write_text(
        "from secopt import MDP\n"
        "def two_states(c=1.0):\n"
        "    return MDP.from_arrays([[[0, 1], [1, 0]]], {'cost': [[c], [0.0]]})\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    data = {
        "model": {"builder": "mymodels:two_states", "args": {"c": 3.0}},
        "objective": {"minimize": {"cost": 1.0}},
    }
    r = to_user_formulation(data).solve()
    assert r.objective == pytest.approx(1.5, rel=1e-15)  # alternating: (3 + 0) / 2
    sys.modules.pop("mymodels", None)


@pytest.mark.parametrize(
    "model, message",
    [
        ({"builder": "nocolon"}, "package.module:function"),
        ({"builder": "no_such_module_xyz:f"}, "cannot import 'no_such_module_xyz'"),
        ({"builder": "json:no_such_function"}, "has no function 'no_such_function'"),
        ({"builder": "json:dumps", "args": {"obj": 1}}, "must return a secopt.MDP"),
        ({"builder": "missing.py:f"}, "no file"),
        ({"builder": "json:dumps", "bogus": 1}, "unknown key 'model.bogus'"),
    ],
)
def test_bad_builders_name_the_key(model, message):
    with pytest.raises(InputError, match=message):
        to_user_formulation({"model": model, "objective": {"minimize": {"cost": 1.0}}}, ROOT)


def test_an_objective_the_model_lacks_is_named(capsys):
    code = main(["solve", str(FILE), "--set", "objective.minimize={ bogus = 1 }"])
    err = capsys.readouterr().err
    assert code == 2 and "no metric 'bogus'" in err and "cost, downtime" in err


def test_an_infeasible_budget_exits_3_with_the_range(capsys):
    """downtime <= -1: no policy has negative downtime; downtime ranges over [0, 1] on
    average (never repair, always repair)."""
    code = main(["solve", str(FILE), "--set", "constraint.0.at_most=-1", "--json"])
    assert code == 3
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["status"] == "infeasible" and out["ranges"] == {"downtime": [0.0, 1.0]}
    assert captured.err.startswith("secopt: infeasible: downtime <= -1")


def test_solve_until_a_label_of_the_users_model(tmp_path, capsys):
    """``[solve] until = "goal"``: a fair walk on 0..4 absorbed at 0 and 4, from 2, lasts
    2 * (4 - 2) = 4 steps (the gambler's ruin duration i(N - i)); maximised it is the same
    (one action)."""
    (tmp_path / "walk.py").write_text(
        "import numpy as np\n"
        "from secopt import MDP\n"
        "def walk(n=4):\n"
        "    P = np.zeros((n + 1, n + 1)); P[0, 0] = P[n, n] = 1.0\n"
        "    for i in range(1, n):\n"
        "        P[i, i - 1] = P[i, i + 1] = 0.5\n"
        "    return MDP.from_arrays([P], {'steps': np.ones((n + 1, 1))}, start=n // 2,\n"
        "                           labels={'goal': [0, n]})\n"
    )
    path = tmp_path / "walk.toml"
    path.write_text(
        '[model]\nbuilder = "walk.py:walk"\n[objective]\nminimize = { steps = 1.0 }\n'
        '[solve]\nuntil = "goal"\n'
    )
    assert main(["solve", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["criterion"] == "total" and out["objective"] == pytest.approx(4.0, rel=1e-12)
    assert out["target"] == [0, 4] and out["values"] == pytest.approx([0, 3, 4, 3, 0])
    assert main(["solve", str(path), "--set", 'solve.until="nowhere"']) == 2
    assert "solve.until must be a label of the model ('goal'), found 'nowhere'" in (
        capsys.readouterr().err
    )
