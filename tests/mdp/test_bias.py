"""Bias of a policy against a dense Poisson solve; multichain policies are refused."""

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, Objective, SolverError, StateLayout, evaluate_policy, known_model
from secopt.mdp.bias import bias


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
        boundary=np.zeros(3),
        layout=StateLayout(("s",), (3,)),
        actions=("a", "b"),
        transmitting=(False, True),
        reset_action=np.zeros(3, dtype=int),
        family="test",
        truncation=None,
    )
    p = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(SolverError, match="multichain"):
        bias(split, p, np.zeros(4), 0.0, np.ones(3))
