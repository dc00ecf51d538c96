"""Formulation files: keys checked by name, overrides, defaults."""

import pytest

from secopt import InputError, Problem, load
from secopt.io.formulation import apply_overrides, parse, to_problem
from tests.helpers import FORMULATIONS

PAPER = FORMULATIONS / "paper-infinite-information-known.toml"


def test_load_and_override():
    p = load(PAPER, ["model.truncation=40", "objective.minimize.information=0.9"])
    assert isinstance(p, Problem) and p.truncation == 40
    assert p.objective.weights == {"estimation_error": 0.7, "information": 0.9}


def test_constraint_overrides_append_tables():
    p = load(PAPER, ['constraint.0.metric="estimation_error"', "constraint.0.at_most=6"])
    assert p.constraints[0].at_most == 6.0


def test_solve_section_is_optional():
    data = parse(PAPER.read_text())
    del data["solve"]
    assert to_problem(data).method is None


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["model.colour=1"], "unknown key 'model.colour'"),
        (["noequals"], "KEY=VALUE"),
        (["model..x=1"], "malformed"),
        (["constraint.5.at_most=1"], "index 5 out of range"),
        (['solve.method="simplex"'], "solve.method must be one of"),
        (['model.horizon="forever"'], "model.horizon"),
    ],
)
def test_bad_overrides_name_the_key(overrides, message):
    with pytest.raises(InputError, match=message):
        load(PAPER, overrides)


def test_missing_file_and_malformed_toml(tmp_path):
    with pytest.raises(InputError, match="cannot read formulation file"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[system\nA = 1")
    with pytest.raises(InputError, match="malformed TOML"):
        load(bad)


def test_every_shipped_formulation_loads():
    for path in FORMULATIONS.glob("*.toml"):
        assert load(path).name == path.stem


def test_override_into_a_list_of_tables():
    data = apply_overrides(
        {"constraint": [{"metric": "information", "at_most": 1.0}]}, ["constraint.0.at_most=2.5"]
    )
    assert data["constraint"][0]["at_most"] == 2.5
