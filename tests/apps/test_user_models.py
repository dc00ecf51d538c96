"""``secopt frontier`` and ``secopt sweep`` of a formulation naming a builder
(secopt.apps.user_models, secopt.apps.sweep): any metric of the user's model."""

import csv
import io
from pathlib import Path

import pytest

from secopt import Objective
from secopt.apps.cli import main
from secopt.io.builder import to_user_formulation
from secopt.io.formulation import apply_overrides, read
from tests.helpers import highs_occupation_lp

ROOT = Path(__file__).resolve().parents[2]
FILE = ROOT / "examples" / "machine_replacement.toml"

pytest.importorskip("pandas")


def _model(repair):
    data = apply_overrides(read(FILE), [f"model.args.repair={repair}"])
    return to_user_formulation(data, FILE.parent).model


def test_frontier_of_a_builder_file_under_its_budget(capsys):
    """Under the file's budget downtime <= 0.1 the frontier of (downtime, cost) ends at
    the budget, where its cost is the CMDP optimum (HiGHS on the occupation LP built in
    the test); at downtime 0 it is "always keep" (cost of wear 3, i.e. 9)."""
    assert main(["frontier", str(FILE), "--x", "downtime", "--y", "cost", "--points", "3"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    ref = highs_occupation_lp(_model(6.0), Objective({"cost": 1.0}), [("downtime", "<=", 0.1)])
    assert float(rows[0]["x"]) == 0 and float(rows[0]["y"]) == pytest.approx(9.0, rel=1e-12)
    assert float(rows[-1]["x"]) == pytest.approx(0.1) and float(rows[-1]["y"]) == pytest.approx(
        ref, rel=1e-9
    )
    assert {r["status"] for r in rows} <= {"exact", "mixture"}


def test_frontier_of_a_builder_file_names_a_metric_it_lacks(capsys):
    assert main(["frontier", str(FILE), "--x", "downtime", "--y", "power"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no --y metric 'power' (it has cost, downtime)" in err


def test_sweep_of_a_builder_file_over_its_arguments_and_budget(capsys):
    """Each row equals HiGHS on the occupation LP of that point's model, built in the
    test; the columns are the model's own metrics."""
    code = main(
        [
            "sweep",
            str(FILE),
            "--grid",
            "model.args.repair=4:8:3",
            "--grid",
            "constraint.0.at_most=[0.1, 0.3]",
            "--workers",
            "1",
        ]
    )
    assert code == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 6 and {"cost", "downtime_status"} <= set(rows[0])
    assert "estimation_error" not in rows[0]
    for r in rows:
        repair, budget = float(r["model.args.repair"]), float(r["constraint.0.at_most"])
        ref = highs_occupation_lp(
            _model(repair), Objective({"cost": 1.0}), [("downtime", "<=", budget)]
        )
        assert r["status"] == "optimal"
        assert float(r["objective"]) == pytest.approx(ref, rel=1e-9)
        assert float(r["downtime"]) <= budget * (1 + 1e-9)


def test_sweep_of_a_builder_file_refuses_an_argument_it_lacks(capsys):
    assert main(["sweep", str(FILE), "--grid", "model.args.speed=1:2:2", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'model.args.speed': [model.args] has repair, wear" in err


def test_a_builder_model_is_built_once_per_model_table():
    """Points that differ only in the budget reuse the built model (the builder is not
    called again); a new ``model.args`` value builds a new one."""
    from secopt.apps import sweep as sweep_module

    data, folder, metrics = sweep_module._base(str(FILE), [])
    assert metrics == ("cost", "downtime")
    sweep_module._MODELS.clear()
    for budget in (0.1, 0.2, 0.3):
        row = sweep_module.solve_point({"constraint.0.at_most": budget}, base=data, folder=folder)
        assert row["status"] == "optimal"
    assert len(sweep_module._MODELS) == 1
    sweep_module.solve_point({"model.args.wear": 3}, base=data, folder=folder)
    assert len(sweep_module._MODELS) == 2
