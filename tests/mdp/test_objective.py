"""Objectives, constraints, bound rows and Lagrangians."""

import math

import numpy as np
import pytest

from secopt import Constraint, InputError, Objective
from secopt.mdp.objective import BoundRow, bound_rows, lagrangian


def test_tradeoffs_follow_the_paper():
    """Eq. (7): beta tr P - (1 - beta) tr P_e; eq. (21): beta tr P + (1 - beta) I_e."""
    assert Objective.trace_tradeoff(0.25).weights == {
        "estimation_error": 0.25,
        "eavesdropper_error": -0.75,
    }
    assert Objective.information_tradeoff(0.25).weights == {
        "estimation_error": 0.25,
        "information": 0.75,
    }


@pytest.mark.parametrize("beta", [0.0, 1.0, -0.5, math.nan, "0.5"])
def test_beta_out_of_range(beta):
    with pytest.raises(InputError, match="beta"):
        Objective.trace_tradeoff(beta)


@pytest.mark.parametrize(
    "weights, message",
    [
        ({}, "non-empty"),
        ({"": 1.0}, "non-empty string"),
        ({3: 1.0}, "non-empty string"),
        ({"information": math.inf}, "finite"),
        (3, "table"),
    ],
)
def test_bad_objectives(weights, message):
    with pytest.raises(InputError, match=message):
        Objective(weights)


def test_numpy_weights_and_helpers():
    o = Objective({"estimation_error": np.float32(2.0), "eavesdropper_error": np.int64(-1)})
    assert o.weights == {"estimation_error": 2.0, "eavesdropper_error": -1.0}
    assert o.penalises("estimation_error") and o.rewards("eavesdropper_error")
    assert o.value({"estimation_error": 3.0, "eavesdropper_error": 4.0}) == 2.0
    zero = Objective.from_weights({"information": 0.0})
    assert zero.weights == {} and zero.value({}) == 0.0


@pytest.mark.parametrize("kwargs", [{}, {"at_most": math.nan}, {"at_least": 2.0, "at_most": 1.0}])
def test_bad_constraints(kwargs):
    with pytest.raises(InputError):
        Constraint("estimation_error", **kwargs)


def test_any_metric_name_is_accepted_and_the_model_names_its_own():
    """An objective or constraint takes any metric name ("downtime" is a user's metric);
    the model it meets checks that it has it, and the message lists the ones it has."""
    from secopt import MDP
    from secopt.solvers.solve import solve_lp

    assert Constraint("downtime", at_most=0.2).metric == "downtime"
    m = MDP.from_arrays([np.eye(1)], {"cost": [[1.0]]})
    with pytest.raises(InputError, match=r"no metric 'nope' \(it has cost\)"):
        solve_lp(m, Objective({"nope": 1.0}))
    with pytest.raises(InputError, match=r"no metric 'nope' \(it has cost\)"):
        solve_lp(m, Objective({"cost": 1.0}), Constraint("nope", at_most=1.0))


def test_bound_rows_and_holds():
    c = Constraint("information", at_most=0.6, at_least=0.5)
    assert bound_rows(c) == [BoundRow("information", 1.0, 0.6), BoundRow("information", -1.0, 0.5)]
    assert [r.sense for r in bound_rows([c])] == ["<=", ">="]
    assert c.holds(0.55) and not c.holds(0.61) and not c.holds(0.49)
    assert c.holds(0.6 + 1e-12, rtol=1e-9)
    with pytest.raises(InputError, match=r"constraints\[0\] must be a Constraint"):
        bound_rows([{"metric": "information"}])
    with pytest.raises(InputError, match="constraints must be"):
        bound_rows("information")


def test_lagrangian_adds_signed_multipliers():
    """L = f + mu_1 (m_1) - mu_2 (m_2) for an at_most on m_1 and an at_least on m_2."""
    rows = bound_rows(
        [
            Constraint("estimation_error", at_most=6.0),
            Constraint("eavesdropper_error", at_least=9.0),
        ]
    )
    lag = lagrangian(Objective({"information": 1.0}), rows, [0.5, 2.0])
    assert lag.weights == {"information": 1.0, "estimation_error": 0.5, "eavesdropper_error": -2.0}


def test_a_zero_weight_ignores_an_infinite_metric():
    """{estimation_error: 0, information: 1} on a schedule whose E[tr P] is infinite has
    the value of its information (0 * inf was NaN)."""
    o = Objective({"estimation_error": 0.0, "information": 1.0})
    assert o.value({"estimation_error": math.inf, "information": 2.0}) == 2.0


def test_merged_constraints_keep_the_tightest_bound_per_metric_and_sense():
    """Repeated and nested bounds become one per metric and sense; a metric whose
    tightest bounds contradict keeps both (the solve then calls it infeasible)."""
    from secopt.mdp.objective import merged_constraints

    cons = [Constraint("d", at_most=3), Constraint("d", at_most=2), Constraint("d", at_least=1)]
    cons += [Constraint("e", at_least=4), Constraint("e", at_least=5)]
    merged, note = merged_constraints(cons)
    assert merged == (Constraint("d", at_most=2, at_least=1), Constraint("e", at_least=5))
    assert "5 constraints" in note
    crossed, _ = merged_constraints(
        [Constraint("d", at_most=1), Constraint("d", at_least=2), Constraint("d", at_least=3)]
    )
    assert crossed == (Constraint("d", at_most=1), Constraint("d", at_least=3))
    single = [Constraint("d", at_most=1)]
    assert merged_constraints(single) == (tuple(single), None)
