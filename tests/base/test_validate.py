"""The one validation module: numpy scalars accepted, bools rejected, messages name the key."""

import math

import numpy as np
import pytest

from secopt.base import validate
from secopt.base.errors import InputError


@pytest.mark.parametrize("value", [3, np.int64(3), np.int8(3), np.uint16(3)])
def test_integer_accepts_python_and_numpy_integers(value):
    assert validate.integer(value, "k", minimum=1) == 3


@pytest.mark.parametrize("value", [True, 2.0, 2.5, "3", None, np.float64(3.0)])
def test_integer_rejects_non_integers(value):
    with pytest.raises(InputError, match=r"^k must be an integer"):
        validate.integer(value, "k")


def test_integer_range_message_names_expected_and_found():
    with pytest.raises(InputError) as exc:
        validate.integer(0, "model.truncation", minimum=1, maximum=5)
    assert str(exc.value) == "model.truncation must be an integer >= 1 and <= 5, found 0"


@pytest.mark.parametrize("value", [0.5, np.float32(0.5), np.float64(0.5), 1 / 2])
def test_probability_accepts_numpy_floats(value):
    assert validate.probability(value, "channel.reception") == pytest.approx(0.5)


@pytest.mark.parametrize("value", [0.0, 1.0, -0.1, 2.0, math.nan, math.inf, True, "0.5", None])
def test_probability_open_interval(value):
    with pytest.raises(InputError, match=r"^channel.reception must be a probability in \(0, 1\)"):
        validate.probability(value, "channel.reception")


def test_probability_closed_interval():
    assert validate.probability(0.0, "p", open_interval=False) == 0.0
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        validate.probability(1.5, "p", open_interval=False)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_real_rejects_non_finite(value):
    with pytest.raises(InputError, match="finite"):
        validate.real(value, "x")


def test_real_strict_bounds():
    assert validate.real(1.0, "tau", minimum=0.0, maximum=1.0, strict_max=False) == 1.0
    with pytest.raises(InputError, match="< 1"):
        validate.real(1.0, "tau", minimum=0.0, maximum=1.0, strict_max=True)
    assert validate.real(math.inf, "value_rtol", finite=False) == math.inf


def test_choice_lists_the_options():
    with pytest.raises(InputError) as exc:
        validate.choice("simplex", "solve.method", ("lp", "rvi"))
    assert str(exc.value) == "solve.method must be one of 'lp', 'rvi', found 'simplex'"


@pytest.mark.parametrize(
    "value, message",
    [
        ("abc", "must be a real matrix"),
        ([[1, 2], [3]], "must be a real matrix"),
        ([], "non-empty 2-D"),
        ([[[1.0]]], "non-empty 2-D"),
        ([[np.nan]], "finite entries"),
        ({"a": 1}, "must be a real matrix"),
    ],
)
def test_matrix_errors(value, message):
    with pytest.raises(InputError, match=message):
        validate.matrix(value, "system.A")


def test_matrix_shape_message():
    with pytest.raises(InputError) as exc:
        validate.matrix([[1.0, 2.0, 3.0]], "channel.transition", shape=(2, 2))
    assert str(exc.value) == "channel.transition must be 2x2, found 1x3"
    assert validate.matrix(2.0, "x").shape == (1, 1)


def test_options_unknown_and_ill_typed():
    spec = {"tol": lambda v, n: validate.real(v, n, minimum=0.0, strict_min=True)}
    with pytest.raises(InputError, match="rvi: unknown option 'tolerance'; its options are: tol"):
        validate.options({"tolerance": 1e-9}, spec, "rvi")
    with pytest.raises(InputError, match="rvi option tol must be"):
        validate.options({"tol": -1.0}, spec, "rvi")


def test_instance_names_the_expected_type():
    with pytest.raises(InputError, match="objective must be a Objective, found dict"):
        validate.instance({"information": 1}, "objective", type("Objective", (), {}))


def test_errors_are_value_errors():
    with pytest.raises(ValueError):
        validate.integer("x", "k")
