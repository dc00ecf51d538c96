"""The discounted criterion on other people's models (QuantEcon, pymdptoolbox, Puterman).

Reference values: closed forms derived in the docstrings, QuantEcon's published analytic
solution of Puterman's Example 6.2.1, and enumeration of all deterministic policies with
dense solves (tests/textbook.py).
"""

import re

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize_scalar

from secopt import MDP, Constraint, InputError, Objective, solve
from tests.textbook import (
    brute_force_discounted,
    machine_replacement,
    mdptoolbox_forest,
    mdptoolbox_rand,
    mdptoolbox_small,
)

REWARD = Objective({"reward": -1.0})
METHODS = ("pi", "vi", "lp")


def _puterman_31_models():
    """Puterman (2005) §3.1 as QuantEcon's DiscreteDP tests pose it: rewards
    R = [[5, 10], [-1, -inf]] (state 1 admits action 0 only), in the product form with an
    admissibility mask, and in the pair form with sparse and dense Q."""
    Q = np.zeros((2, 2, 2))  # Q[a, s, s']
    Q[0, 0] = [0.5, 0.5]
    Q[1, 0] = [0.0, 1.0]
    Q[:, 1] = [0.0, 1.0]
    R = np.array([[5.0, 10.0], [-1.0, 0.0]])
    adm = np.array([[True, True], [True, False]])
    product = MDP.from_arrays(Q, {"reward": R}, admissible=adm)
    Q_sa = sp.lil_matrix((3, 2))
    Q_sa[0, :] = [0.5, 0.5]
    Q_sa[1, :] = [0.0, 1.0]
    Q_sa[2, :] = [0.0, 1.0]
    pairs = ([0, 0, 1], [0, 1, 0], {"reward": [5.0, 10.0, -1.0]})
    sparse_pairs = MDP.from_pairs(pairs[0], pairs[1], Q_sa, pairs[2])
    dense_pairs = MDP.from_pairs(pairs[0], pairs[1], Q_sa.toarray(), pairs[2])
    return product, sparse_pairs, dense_pairs


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("form", [0, 1, 2], ids=["product", "pairs-sparse", "pairs-dense"])
def test_puterman_example_6_2_1_analytic_solution(method, form):
    """QuantEcon's reference: for beta = 0.95 > 10/11 the optimum keeps action 0 and
    v* = [(5 - 5.5 beta) / ((1 - 0.5 beta)(1 - beta)), -1 / (1 - beta)] (maximised
    rewards; secopt minimises -reward)."""
    beta = 0.95
    v_star = np.array([(5 - 5.5 * beta) / ((1 - 0.5 * beta) * (1 - beta)), -1 / (1 - beta)])
    m = _puterman_31_models()[form]
    r = solve(m, REWARD, discount=beta, method=method)
    np.testing.assert_allclose(-r.values, v_star, rtol=1e-12)
    assert r.policy.argmax(axis=1).tolist() == [0, 0]
    assert r.objective == pytest.approx(-v_star[0], rel=1e-12)


def test_myopic_discount_zero():
    """QuantEcon's beta = 0 case: R = [[0, 1], [1, 0], [0, 1]] with uniform transitions;
    the best one-stage action is 1, 0, 1 and every value is 1."""
    Q = np.full((2, 3, 3), 1 / 3)
    m = MDP.from_arrays(Q, {"reward": [[0, 1], [1, 0], [0, 1]]})
    for method in METHODS:
        r = solve(m, REWARD, discount=0.0, method=method)
        assert r.policy.argmax(axis=1).tolist() == [1, 0, 1], method
        np.testing.assert_allclose(r.values, -1.0, atol=1e-15)


def test_pairs_in_any_order_give_the_same_model():
    """QuantEcon's sorting test: shuffled pairs are sorted by state, then action."""
    Q = [(1, 0), (1 / 2, 1 / 2), (0, 1)]
    a = MDP.from_pairs([0, 0, 1], [0, 1, 0], Q, {"r": [0, 1, 2]})
    b = MDP.from_pairs([0, 1, 0], [0, 0, 1], [Q[0], Q[2], Q[1]], {"r": [0, 2, 1]})
    assert b.state_of.tolist() == [0, 0, 1] and b.action_of.tolist() == [0, 1, 0]
    np.testing.assert_array_equal(a.P.toarray(), b.P.toarray())
    np.testing.assert_array_equal(a.metrics["r"], b.metrics["r"])


@pytest.mark.parametrize(
    "build, beta",
    [(mdptoolbox_small, 0.9), (mdptoolbox_forest, 0.9), (mdptoolbox_forest, 0.96)],
    ids=["small", "forest", "forest-0.96"],
)
def test_pymdptoolbox_examples_against_brute_force(build, beta):
    """pymdptoolbox's small() and forest(), checked against the enumeration of every
    deterministic policy, and against pymdptoolbox's documented PolicyIteration answers:
    small at 0.9, V = (42.4418604651163, 36.0465116279070) with policy (1, 0) (its
    ValueIteration's 40.05, 33.65 is an epsilon-optimal estimate, not the value); forest
    at 0.9, V = (26.244, 29.484, 33.484) with policy (0, 0, 0)."""
    m, P, R = build()
    v, pol = brute_force_discounted(P, -R, beta)
    for method in METHODS:
        r = solve(m, REWARD, discount=beta, method=method)
        np.testing.assert_allclose(r.values, v, rtol=1e-12)
        assert tuple(r.policy.argmax(axis=1)) == pol, method
    if build is mdptoolbox_small:
        np.testing.assert_allclose(-v, [42.4418604651163, 36.0465116279070], rtol=1e-12)
    if build is mdptoolbox_forest and beta == 0.9:
        np.testing.assert_allclose(-v, [26.244, 29.484, 33.484], rtol=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_mdptoolbox_rand_against_brute_force(seed):
    m, P, R = mdptoolbox_rand(8, 3, seed)
    v, pol = brute_force_discounted(P, -R, 0.95)
    for method in METHODS:
        r = solve(m, REWARD, discount=0.95, method=method)
        np.testing.assert_allclose(r.values, v, rtol=1e-11)
        assert tuple(r.policy.argmax(axis=1)) == pol, method


def test_initial_distribution_weighs_the_values():
    """With a start distribution the objective is its average of the state values."""
    m0, P, R = mdptoolbox_small()
    m = MDP.from_arrays(P, {"reward": R}, start=[0.25, 0.75])
    r = solve(m, REWARD, discount=0.9)
    assert r.objective == pytest.approx(0.25 * r.values[0] + 0.75 * r.values[1], rel=1e-15)
    assert r.values == pytest.approx(solve(m0, REWARD, discount=0.9).values, rel=1e-15)


def test_constrained_discounted_cmdp_is_basic_and_meets_the_dual():
    """Machine replacement, discounted (beta = 0.9, from wear 0): minimise the cost with a
    budget on the discounted downtime. The Lagrangian dual max_mu min_pi [cost + mu
    (downtime - b)] is found independently here (bounded scalar search with each inner
    minimum by enumeration of the 16 deterministic policies); strong duality for CMDPs
    (Altman 1999, Theorem 3.6) makes it equal to the constrained optimum. A basic optimum
    randomizes in at most one state (one active bound, Altman Theorem 3.8)."""
    m = machine_replacement()
    beta = 0.9
    P = np.stack([m.P.toarray()[m.action_of == a] for a in range(2)])
    cost = m.metrics["cost"].reshape(-1, 2)
    down = m.metrics["downtime"].reshape(-1, 2)
    free = solve(m, Objective({"cost": 1.0}), discount=beta)
    b = 0.5 * free.metrics["downtime"]
    r = solve(m, Objective({"cost": 1.0}), Constraint("downtime", at_most=b), discount=beta)
    assert r.status == "optimal" and r.method == "lp"
    assert r.metrics["downtime"] == pytest.approx(b, rel=1e-10)
    assert r.randomized_states <= 1

    def minus_dual(mu):
        v, _ = brute_force_discounted(P, cost + mu * down, beta)
        return -(v[0] - mu * b)

    res = minimize_scalar(
        minus_dual, bounds=(0.0, 100.0), method="bounded", options={"xatol": 1e-10}
    )
    assert -res.fun == pytest.approx(r.objective, rel=1e-8)
    assert r.bounds[0].multiplier == pytest.approx(res.x, rel=1e-5)
    assert r.certificate.gap < 1e-9


def test_infeasible_discounted_budget_names_the_range():
    """secopt.solve and solve_discounted return the infeasible status (every door does)."""
    from secopt.solvers.solve import solve_discounted

    m = machine_replacement()
    r = solve(m, Objective({"cost": 1.0}), Constraint("downtime", at_most=-1.0), discount=0.9)
    assert r.status == "infeasible"
    assert re.search(r"downtime <= -1.*achievable range", r.message)
    d = solve_discounted(
        m, Objective({"cost": 1.0}), Constraint("downtime", at_most=-1.0), discount=0.9
    )
    assert d.status == "infeasible" and d.message == r.message


def test_discount_must_be_in_the_unit_interval():
    m = machine_replacement()
    with pytest.raises(InputError, match="discount"):
        solve(m, Objective({"cost": 1.0}), discount=1.0)
    with pytest.raises(InputError, match="cannot handle constraints"):
        solve(
            m,
            Objective({"cost": 1.0}),
            Constraint("downtime", at_most=1),
            discount=0.9,
            method="pi",
        )


def test_discounted_report_and_json_speak_the_models_language():
    m = machine_replacement()
    r = solve(m, Objective({"cost": 1.0}), discount=0.9, method="lp")
    text = r.summary()
    assert "discount 0.9" in text and "keep" in text and "transmit" not in text
    d = r.to_dict()
    assert d["criterion"] == "discounted" and d["policy"]["actions"] == ["keep", "repair"]
    assert d["values"] == pytest.approx(list(r.values), rel=1e-15)
    assert r.to_json()


def _exact_discounted_optimum(P, C, beta):
    """The least value from state 0 over all deterministic policies, each solved in exact
    rational arithmetic (the discount as the float it is): no conditioning at all."""
    import itertools
    from fractions import Fraction

    A, S, _ = P.shape
    best = None
    for pol in itertools.product(range(A), repeat=S):
        M = [
            [Fraction(int(i == j)) - Fraction(beta) * Fraction(P[pol[i], i, j]) for j in range(S)]
            + [Fraction(C[i, pol[i]])]
            for i in range(S)
        ]
        for k in range(S):
            M[k] = [v / M[k][k] for v in M[k]]
            for i in range(S):
                if i != k:
                    f = M[i][k]
                    M[i] = [a - f * b for a, b in zip(M[i], M[k], strict=True)]
        if best is None or M[0][S] < best:
            best = M[0][S]
    return float(best)


@pytest.mark.parametrize("gap", [1e-6, 1e-9, 1e-12])
@pytest.mark.parametrize("method", ["pi", "vi"])
def test_a_discount_next_to_one_gives_the_optimum(gap, method):
    """Issue 37: at discount 1 - 1e-12 a 4-state replacement model returned a policy worth
    2.29e12 against 1.60e12 (an LU of I - beta P_pi loses u/(1 - beta), and a Q-value
    tolerance relative to values of c/(1 - beta) hid every improvement). Reference: every
    deterministic policy in exact rationals."""
    m = machine_replacement(wear=4, repair=2.5)
    P = np.array([m.P[m.pair_index()[:, a]].toarray() for a in range(2)])
    C = np.column_stack([m.metrics["cost"][m.pair_index()[:, a]] for a in range(2)])
    beta = 1.0 - gap
    res = solve(m, Objective({"cost": 1.0}), discount=beta, method=method)
    assert res.objective == pytest.approx(_exact_discounted_optimum(P, C, beta), rel=1e-12)


def test_the_discounted_lp_refuses_a_horizon_past_its_conditioning():
    """Past LP_MAX_HORIZON HiGHS called an unconstrained problem infeasible; it is refused
    with the horizon named, and an unconstrained LP is never reported infeasible."""
    from secopt import SolverError

    m = machine_replacement(wear=4, repair=2.5)
    with pytest.raises(SolverError, match=r"horizon 1/\(1 - discount\) = 1e\+12.*'pi' or 'vi'"):
        solve(m, Objective({"cost": 1.0}), discount=1.0 - 1e-12, method="lp")
