"""Relative value iteration: stopping rule, bracket, options, never a silent max_iter."""

import math

import pytest

from secopt import InputError, Objective, SolverError, known_model, solve_rvi


def test_exact_value_lies_in_the_gain_bracket(paper_system, channel):
    """Odoni's bounds: min D <= rho* <= max D at every iteration (the bracket is RVI's own,
    the value is the exact evaluation of the greedy policy)."""
    r = solve_rvi(known_model(paper_system, channel, 30), Objective.information_tradeoff(0.05))
    lo, hi = r.solver.stats["gain_bracket"]
    v = r.truncated.objective
    assert lo - 1e-9 <= v <= hi + 1e-9 and hi - lo <= 1e-9 * abs(v)
    assert r.values[r.model.start] == 0.0 and r.converged and r.iterations > 1


def test_rvi_never_returns_silent_max_iter(paper_system, channel):
    with pytest.raises(SolverError, match="did not meet the span rule"):
        solve_rvi(
            known_model(paper_system, channel, 30), Objective.information_tradeoff(0.01), max_iter=5
        )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"tol": -1.0}, "tol"),
        ({"tol": math.nan}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"max_iter": 2.5}, "max_iter"),
        ({"tie_tol": -1.0}, "tie_tol"),
        ({"tau": 1.0}, "tau"),
    ],
)
def test_bad_options_are_input_errors(paper_system, channel, kwargs, message):
    with pytest.raises(InputError, match=message):
        solve_rvi(
            known_model(paper_system, channel, 4), Objective.information_tradeoff(0.5), **kwargs
        )


def test_nontrivial_policy_at_small_beta(paper_system, paper_channel):
    """At beta = 0.01 waiting is optimal somewhere (else the structure tests are vacuous)."""
    r = solve_rvi(
        known_model(paper_system, paper_channel, 30), Objective.information_tradeoff(0.01)
    )
    assert 0 < r.transmit_probability.sum() < r.model.n_states
