"""Information bounds of Lemmas 5.3, 5.4 and Theorem 5.5 (infinite_horizon_info_thm)."""

import math

import pytest

from secopt import InputError, Objective, System, known_model, solve_lp
from secopt.plant.bounds import information_bounds


def test_information_bounds_and_lp_respects_epsilon(paper_system, channel):
    """Delta_L <= inf a_N <= sup a_N <= Delta_U; a_N -> log(1 + sqrt 0.1) (the unstable
    eigenvalue); every optimal policy leaks at least epsilon = lambda_e Delta_L (Theorem 5.5)."""
    b = information_bounds(paper_system, channel)
    assert (
        0 < b["paper"]["Delta_L"] <= b["tight"]["inf"] <= b["tight"]["sup"] <= b["paper"]["Delta_U"]
    )
    assert b["tight"]["limit"] == pytest.approx(math.log(1 + math.sqrt(0.1)), rel=1e-12)
    assert b["paper"]["epsilon"] == pytest.approx(channel.eavesdrop * b["paper"]["Delta_L"])
    m = known_model(paper_system, channel, 40)
    for beta in (0.01, 0.05, 0.3):
        r = solve_lp(m, Objective.information_tradeoff(beta))
        assert r.metrics["information"] >= b["paper"]["epsilon"]


def test_bounds_need_an_unstable_system(channel):
    with pytest.raises(InputError, match="unstable"):
        information_bounds(System([[0.5]], [[1.0]], [[1.0]], [[1.0]]), channel)
