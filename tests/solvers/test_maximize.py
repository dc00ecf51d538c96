"""Maximisation (``Objective(..., sense="max")``, issue 38): every criterion and method
reads as a maximum, against brute force over all deterministic policies, HiGHS and the
minimisation of the negated rewards."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

import secopt
from secopt import MDP, Constraint, Objective
from secopt.base.errors import InputError
from secopt.mdp.objective import MinimizedRewardWarning
from tests.textbook import (
    brute_force_average,
    brute_force_discounted,
    mdptoolbox_forest,
    mdptoolbox_rand,
)

MAX = Objective({"reward": 1.0}, sense="max")


@pytest.mark.parametrize("method", [None, "pi", "lp", "rvi", "all"])
def test_the_average_reward_maximum_is_brute_forces(method):
    """pymdptoolbox-style rand(6, 3): the largest average reward over all 3^6
    deterministic policies (brute force on the negated rewards, negated back)."""
    m, P, R = mdptoolbox_rand(6, 3, seed=4)
    ref = -brute_force_average(P, -R)[0]
    res = secopt.solve(m, MAX, method=method)
    assert res.sense == "max" and res.status == "optimal"
    assert res.objective == pytest.approx(ref, rel=1e-12)
    assert res.metrics["reward"] == pytest.approx(ref, rel=1e-12)
    assert res.gain == pytest.approx(np.full(6, ref), rel=1e-12)


@pytest.mark.parametrize("method", [None, "pi", "vi", "lp"])
def test_the_discounted_forest_maximum_is_brute_forces_in_every_state(method):
    """pymdptoolbox's forest (S = 3, r1 = 4, r2 = 2, p = 0.1) at discount 0.9: the values
    of the best deterministic policy in every state (brute force, Puterman Thm 6.2.10)."""
    m, P, R = mdptoolbox_forest()
    values, policy = brute_force_discounted(P, -R, 0.9)
    res = secopt.solve(m, MAX, discount=0.9, method=method)
    np.testing.assert_allclose(res.values, -values, rtol=1e-10)
    assert res.objective == pytest.approx(-values[0], rel=1e-10)
    np.testing.assert_array_equal(res.policy.argmax(axis=1), policy)


def test_a_finite_horizon_maximum_is_backward_induction_by_hand():
    """Two states, rewards ``[[1, 0], [0, 2]]``, action a moves to state a surely: from
    state 0 over K = 3 the best is to move to 1 at once and stay, 1 + 2 + 2 = 5 (staying in
    0 gives 3); ``values`` are the rewards-to-go J_k, J_4 = 0."""
    P = np.array([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [0.0, 1.0]]])
    m = MDP.from_arrays(P, {"reward": [[1.0, 0.0], [0.0, 2.0]]})
    res = secopt.solve(m, MAX, horizon=3)
    # J_3 = (1, 2); J_2 = (max(1 + 1, 0 + 2), 2 + 2) = (2, 4); J_1 = (max(1 + 2, 0 + 4), 6)
    np.testing.assert_allclose(res.values, [[4.0, 6.0], [2.0, 4.0], [1.0, 2.0], [0.0, 0.0]])
    assert res.objective == pytest.approx(4.0)  # J_1(0), the total from the start
    assert res.sense == "max"


def _highs_max(m, reward, rows):
    """max r x over the unichain occupation polytope with ``rows`` (``(a, b)``: a x <= b),
    by HiGHS on the negation."""
    S, L = m.n_states, m.n_pairs
    E = sp.csr_array((np.ones(L), (m.state_of, np.arange(L))), shape=(S, L))
    out = linprog(
        -reward,
        A_ub=np.array([a for a, _ in rows]),
        b_ub=np.array([b for _, b in rows]),
        A_eq=sp.vstack([E - m.P.T, np.ones((1, L))]),
        b_eq=np.r_[np.zeros(S), 1.0],
        bounds=(0, None),
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    assert out.status == 0
    return -out.fun


def test_a_constrained_maximum_is_highs_and_its_multiplier_prices_the_budget():
    """Maximise the reward of rand(5, 2) with the average of a second metric ``use`` at
    most 0.3: HiGHS on the same LP (negated) to 1e-8; the multiplier is the maximum's
    gain per unit of budget, checked by re-solving at 0.3 + 1e-4 (finite difference)."""
    m0, P, R = mdptoolbox_rand(5, 2, seed=1)
    use = np.tile([0.0, 1.0], (5, 1))  # action 1 uses the resource
    m = MDP.from_arrays(P, {"reward": R, "use": use})
    budget = Constraint("use", at_most=0.3)
    res = secopt.solve(m, MAX, budget)
    ref = _highs_max(m, m.metrics["reward"], [(m.metrics["use"], 0.3)])
    assert res.objective == pytest.approx(ref, rel=1e-8)
    assert res.metrics["use"] <= 0.3 + 1e-9
    (bound,) = res.bounds
    up = secopt.solve(m, MAX, Constraint("use", at_most=0.3 + 1e-4)).objective
    assert bound.multiplier == pytest.approx((up - res.objective) / 1e-4, rel=1e-3)
    assert bound.multiplier > 0


def test_maximising_is_minimising_the_negation_in_every_field():
    """The same model solved both ways: objective, values, gain and certificate change
    sign; the policy and metrics do not."""
    m, P, R = mdptoolbox_rand(8, 3, seed=7)
    lo = secopt.solve(m, Objective({"reward": -1.0}), method="pi")
    hi = secopt.solve(m, MAX, method="pi")
    assert hi.objective == -lo.objective
    np.testing.assert_array_equal(hi.values, -lo.values)
    np.testing.assert_array_equal(hi.policy, lo.policy)
    assert hi.metrics == lo.metrics
    assert hi.to_dict()["sense"] == "max" and lo.to_dict()["sense"] == "min"
    assert "maximised" in hi.summary() and "maximised" not in lo.summary()


def test_minimising_a_reward_warns_and_a_bad_sense_is_refused():
    """The user's solve warns, pointing at the user's line; a reward minimised through
    a negative weight, or maximised, does not (nor do the solves inside a solve)."""
    m, _, _ = mdptoolbox_rand(4, 2, seed=0)
    with pytest.warns(MinimizedRewardWarning, match="sense='max'") as record:
        secopt.solve(m, Objective({"reward": 1.0}))
    assert record[0].filename == __file__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        secopt.solve(m, Objective({"reward": -1.0}))
        secopt.solve(m, Objective({"reward": 1.0}, sense="max"))
        secopt.solve(m, MAX, Constraint("reward", at_least=0.1))
    with pytest.raises(InputError, match="sense must be 'min' or 'max', found 'maximum'"):
        Objective({"reward": 1.0}, sense="maximum")


def test_a_formulation_takes_maximize_and_refuses_both(tmp_path):
    """``[objective] maximize = {...}`` in a builder file; both keys, or neither, refused."""
    from secopt.io.formulation import objective_table

    assert objective_table({"maximize": {"reward": 2.0}}) == Objective({"reward": 2.0}, "max")
    for table, found in (({"minimize": {"c": 1}, "maximize": {"c": 1}}, "both"), ({}, "neither")):
        with pytest.raises(
            InputError,
            match=f"exactly one of 'objective.minimize' and 'objective.maximize', found {found}",
        ):
            objective_table(table)
