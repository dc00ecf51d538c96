"""Bias of a policy against a dense Poisson solve; multichain policies are refused."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt import MDP, Objective, SolverError, StateLayout, evaluate_policy, known_model
from secopt.mdp.bias import bias, unichain_step


def test_bias_solves_the_poisson_equation(paper_system, channel):
    """A random policy that transmits at the truncation corner (so every state reaches the
    start, which is then recurrent and the smallest state of its class). Dense reference:
    h solves (I - P_pi) h = c_pi - g with the start row replaced by h(start) = 0."""
    m = known_model(paper_system, channel, 6)
    rng = np.random.default_rng(3)
    act = (rng.random(m.n_states) < 0.7).astype(int)
    act[m.start] = act[m.layout.index(n=6, n_e=6)] = 1
    pol = m.deterministic(act)
    obj = Objective.information_tradeoff(0.4)
    c = m.cost(obj)
    g = evaluate_policy(m, pol).value(obj)
    h = bias(m, pol, c, g, np.ones(m.n_states))
    M = np.eye(m.n_states) - m.policy_matrix(pol).toarray()
    rhs = m.policy_average(pol, c) - g
    M[m.start] = 0.0
    M[m.start, m.start] = 1.0
    rhs[m.start] = 0.0
    assert np.all(np.isfinite(h)) and h[m.start] == 0.0
    np.testing.assert_allclose(h, np.linalg.solve(M, rhs), rtol=1e-10, atol=1e-10)


def test_multichain_policy_is_refused():
    """From state 0 action b moves to 1 or 2 with equal probability; 1 and 2 are absorbing:
    two closed classes are reachable, so the gain is not one number."""
    split = MDP(
        n_states=3,
        state_of=np.array([0, 0, 1, 2]),
        action_of=np.array([0, 1, 0, 0]),
        P=sp.csr_array(np.array([[1.0, 0, 0], [0, 0.5, 0.5], [0, 1.0, 0], [0, 0, 1.0]])),
        metrics={"c": np.zeros(4)},
        start=0,
        layout=StateLayout(("s",), (3,)),
        actions=("a", "b"),
    )
    p = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(SolverError, match="multichain"):
        bias(split, p, np.zeros(4), 0.0, np.ones(3))


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), transient=st.booleans())
def test_one_factorisation_gives_the_law_gain_and_bias(seed, transient):
    """unichain_step against dense references built here: the stationary law from
    p (I - P) = 0, sum p = 1 (least squares on the stacked system), the gain p c and the
    bias from (I - P) h = c - g with h(s0) = 0 at the class's smallest state s0. With
    ``transient`` the last two states lead into the class and are never re-entered."""
    rng = np.random.default_rng(seed)
    S, A = int(rng.integers(3, 12)), 2
    P = rng.random((A, S, S)) * (rng.random((A, S, S)) < 0.6)
    P[:, :, 0] += 0.05  # every state reaches state 0: one closed class
    if transient:
        P[:, :, S - 2 :] = 0.0
    P /= P.sum(axis=2, keepdims=True)
    costs = {"c": rng.normal(size=(S, A)) * 10 ** rng.uniform(0, 3, size=(S, 1))}
    m = MDP.from_arrays(P, costs)
    pol = m.deterministic(rng.integers(0, A, S))
    c = m.metrics["c"]
    w = 10 ** rng.uniform(0, 2, S)  # any positive scaling gives the same answer
    law, g, h, cls = unichain_step(m, pol, c, w)
    Ppi = m.policy_matrix(pol).toarray()
    cpi = m.policy_average(pol, c)
    stacked = np.vstack([(np.eye(S) - Ppi).T, np.ones((1, S))])
    p_ref = np.linalg.lstsq(stacked, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    np.testing.assert_allclose(law, p_ref, atol=1e-12)
    if transient:
        assert np.all(law[S - 2 :] == 0.0)
    assert g == pytest.approx(float(p_ref @ cpi), rel=1e-11, abs=1e-12)
    s0 = int(np.flatnonzero(p_ref > 1e-14).min())
    M = np.eye(S) - Ppi
    rhs = cpi - g
    M[s0], rhs[s0] = 0.0, 0.0
    M[s0, s0] = 1.0
    h_ref = np.linalg.solve(M, rhs)
    np.testing.assert_allclose(h, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())


def test_one_factorisation_declines_a_multichain_policy():
    """Two absorbing states: two closed classes, so the two-solve path must run."""
    m = MDP.from_arrays([np.eye(2)], {"c": [[3.0], [1.0]]})
    assert unichain_step(m, np.ones((2, 1)), m.metrics["c"], np.ones(2)) is None
