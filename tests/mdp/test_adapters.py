"""The ecosystem's models as they come (issue 38): pymdptoolbox, QuantEcon and gymnasium,
each built from the package's own generators and compared with the package's own solver
and with an independent numpy solver written here, to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import secopt
from secopt import MDP, Objective
from secopt.base.errors import InputError

MAX = Objective({"reward": 1.0}, sense="max")


def _numpy_vi(P, R, beta, tol=1e-13):
    """Discounted value iteration on dense ``P[a, s, s']``, ``R[s, a]`` (maximising) until
    the sup-norm step is below ``tol (1 - beta) / (2 beta)``: values within ``tol``."""
    v = np.zeros(P.shape[1])
    while True:
        q = R + beta * np.einsum("ast,t->sa", P, v)
        new = q.max(axis=1)
        if np.max(np.abs(new - v)) < tol * (1 - beta) / (2 * beta):
            return new, q.argmax(axis=1)
        v = new


def _dense(P):
    return np.stack([M.toarray() if sp.issparse(M) else np.asarray(M) for M in P])


# --- pymdptoolbox -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def toolbox():
    pytest.importorskip("mdptoolbox", reason="pymdptoolbox not installed")
    import mdptoolbox.example

    return mdptoolbox.example


def _seeded_rand(example, S, A, seed, **kwargs):
    """pymdptoolbox's ``example.rand``, which draws from numpy's legacy global state."""
    np.random.seed(seed)  # noqa: NPY002 (the package's own generator reads it)
    return example.rand(S, A, **kwargs)


@pytest.mark.parametrize(
    "make",
    [
        lambda ex: ex.small(),
        lambda ex: ex.forest(S=10, r1=4, r2=2, p=0.1),
        lambda ex: ex.forest(S=20, r1=8, r2=3, p=0.05, is_sparse=True),
        lambda ex: _seeded_rand(ex, 12, 3, seed=3),
        lambda ex: _seeded_rand(ex, 15, 4, seed=5, is_sparse=True),
    ],
    ids=["small", "forest-10", "forest-20-sparse", "rand-12x3", "rand-15x4-sparse"],
)
def test_mdptoolbox_models_match_its_policy_iteration_and_numpy_vi(toolbox, make):
    """Every form pymdptoolbox's generators produce (dense (A, S, S), object arrays of
    sparse matrices; rewards (S, A) and (A, S, S)), discounted at 0.9: the values of
    pymdptoolbox's own ``PolicyIteration`` (exact linear solves) and of numpy value
    iteration here."""
    from mdptoolbox.mdp import PolicyIteration

    P, R = make(toolbox)
    m = MDP.from_mdptoolbox(P, R)
    res = secopt.solve(m, MAX, discount=0.9)
    pi = PolicyIteration(P, R, 0.9)
    pi.run()
    np.testing.assert_allclose(res.values, pi.V, rtol=1e-9)
    Pd = _dense(P)
    if isinstance(R, np.ndarray) and R.dtype != object and R.ndim == 2:
        Rd = R
    else:  # (A, S, S) transition rewards: their expectation
        Rd = np.stack([(Pd[a] * _dense(R)[a]).sum(axis=1) for a in range(Pd.shape[0])], 1)
    v, _ = _numpy_vi(Pd, Rd, 0.9)
    np.testing.assert_allclose(res.values, v, rtol=1e-9)
    # the returned policy's own values, by a dense solve here
    Ppi = Pd[res.sigma, np.arange(Pd.shape[1])]
    own = np.linalg.solve(np.eye(Pd.shape[1]) - 0.9 * Ppi, Rd[np.arange(Pd.shape[1]), res.sigma])
    np.testing.assert_allclose(own, pi.V, rtol=1e-9)


def test_mdptoolbox_state_rewards_and_transition_rewards(toolbox):
    """R of shape (S,) is the same reward for every action; (A, S, S) is its expectation
    over successors: by hand on small()'s P."""
    P, _ = toolbox.small()
    m = MDP.from_mdptoolbox(P, np.array([1.0, 3.0]))
    np.testing.assert_array_equal(m.metrics["reward"], [1.0, 1.0, 3.0, 3.0])
    Rt = np.zeros((2, 2, 2))
    Rt[0, 0, 1] = 10.0  # action 0 in state 0 pays 10 on moving to 1 (probability 0.5)
    m = MDP.from_mdptoolbox(P, Rt)
    np.testing.assert_allclose(m.metrics["reward"], [5.0, 0.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r"R must have shape \(2,\), \(2, 2\) or \(2, 2, 2\)"):
        MDP.from_mdptoolbox(P, np.ones(3))


# --- QuantEcon ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def DiscreteDP():
    return pytest.importorskip("quantecon.markov", reason="quantecon not installed").DiscreteDP


def test_quantecon_product_form_with_inadmissible_actions(DiscreteDP):
    """A 3-state, 3-action model (S == A, so no shape could tell the axes apart) with
    -inf rewards: the values of QuantEcon's own policy iteration, to 1e-9; the -inf pairs
    are not in the model."""
    rng = np.random.default_rng(11)
    R = rng.random((3, 3)) * 10
    R[0, 2] = R[2, 1] = -np.inf
    Q = rng.random((3, 3, 3))
    Q /= Q.sum(axis=2, keepdims=True)
    ddp = DiscreteDP(R, Q, 0.95)
    m = MDP.from_quantecon(ddp)
    assert m.n_pairs == 7
    res = secopt.solve(m, MAX, discount=ddp.beta)
    ref = ddp.solve(method="policy_iteration")
    np.testing.assert_allclose(res.values, ref.v, rtol=1e-9)
    np.testing.assert_array_equal(res.sigma, ref.sigma)
    # independent: numpy VI with the inadmissible pairs at -1e300
    Rn = np.where(np.isfinite(R), R, -1e300)
    v, sigma = _numpy_vi(np.transpose(Q, (1, 0, 2)), Rn, 0.95)
    np.testing.assert_allclose(res.values, v, rtol=1e-9)


def test_quantecon_s_equal_a_is_read_right(DiscreteDP):
    """pymdptoolbox's small() as a DiscreteDP (S == A == 2) read as (S, A, S): the optimum
    from state 0 is 42.44 (QuantEcon's own value), not the 61.08 of reading Q as
    (A, S, S)."""
    P = np.array([[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]])
    R = np.array([[5.0, 10.0], [-1.0, 2.0]])
    ddp = DiscreteDP(R, np.transpose(P, (1, 0, 2)), 0.9)
    res = secopt.solve(MDP.from_quantecon(ddp), MAX, discount=0.9)
    ref = ddp.solve(method="policy_iteration").v
    np.testing.assert_allclose(res.values, ref, rtol=1e-12)
    assert res.values[0] == pytest.approx(42.44186046511628, rel=1e-12)


@pytest.mark.parametrize("sparse", [False, True])
def test_quantecon_pair_form_dense_and_sparse(DiscreteDP, sparse):
    """State-action pair form (pairs given out of order, one state with one action):
    QuantEcon's own policy iteration, to 1e-9, and the average reward by secopt's LP and
    PI agreeing."""
    s_idx = np.array([2, 0, 1, 0, 2, 1, 3])
    a_idx = np.array([1, 0, 0, 1, 0, 1, 0])
    rng = np.random.default_rng(2)
    Q = rng.random((7, 4))
    Q /= Q.sum(axis=1, keepdims=True)
    R = rng.random(7)
    ddp = DiscreteDP(R, sp.csr_matrix(Q) if sparse else Q, 0.9, s_idx, a_idx)
    m = MDP.from_quantecon(ddp)
    res = secopt.solve(m, MAX, discount=0.9)
    np.testing.assert_allclose(res.values, ddp.solve(method="policy_iteration").v, rtol=1e-9)
    lp, pi = (secopt.solve(m, MAX, method=k) for k in ("lp", "pi"))
    assert lp.objective == pytest.approx(pi.objective, rel=1e-12)


def test_quantecon_refuses_what_is_not_a_discretedp():
    with pytest.raises(InputError, match="quantecon.markov.DiscreteDP"):
        MDP.from_quantecon({"R": 1})


# --- gymnasium ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def gym():
    return pytest.importorskip("gymnasium", reason="gymnasium not installed")


def _episode_arrays(env):
    """Independent reading of ``env.unwrapped.P`` (absorbing terminal, reward on the
    transition): dense ``P[a, s, s']`` over S + 1 states and ``R[s, a]``."""
    table = env.unwrapped.P
    S, A = len(table), len(table[0])
    P = np.zeros((A, S + 1, S + 1))
    R = np.zeros((S + 1, A))
    for s in range(S):
        for a in range(A):
            for p, nxt, r, done in table[s][a]:
                P[a, s, S if done else nxt] += p
                R[s, a] += p * r
    P[:, S, S] = 1.0
    return P, R


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("FrozenLake", {"map_name": "4x4", "is_slippery": True}),
        ("FrozenLake", {"map_name": "8x8", "is_slippery": True}),
        ("CliffWalking", {}),
        ("Taxi", {}),
    ],
)
def test_gymnasium_toy_text_discounted_rewards_match_numpy_vi(gym, name, kwargs):
    """Each toy-text environment, absorbing terminal, discounted at 0.95: the value from
    every state and from the initial distribution equal numpy VI on the table read here."""
    env = gym.make(name, **kwargs)
    m = MDP.from_gymnasium(env)
    S = len(env.unwrapped.P)
    assert m.n_states == S + 1
    res = secopt.solve(m, MAX, discount=0.95)
    P, R = _episode_arrays(env)
    v, _ = _numpy_vi(P, R, 0.95)
    np.testing.assert_allclose(res.values, v, rtol=1e-9, atol=1e-12)
    start = env.unwrapped.initial_state_distrib
    assert res.objective == pytest.approx(start @ v[:S], rel=1e-9)


def test_frozenlake_restart_average_reward_is_the_success_rate(gym):
    """FrozenLake 4x4 slippery with ``terminal="restart"``: the long-run average reward
    per step. Independent check: under the returned policy, the episode's success
    probability ``q`` and expected length ``T`` (absorbing chain, dense solves here) give
    the renewal reward rate ``q / T``; LP and PI agree."""
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    m = MDP.from_gymnasium(env, terminal="restart")
    assert m.n_states == 16
    pi = secopt.solve(m, MAX, method="pi")
    lp = secopt.solve(m, MAX, method="lp")
    assert lp.objective == pytest.approx(pi.objective, rel=1e-9)
    P, R = _episode_arrays(env)
    sigma = pi.sigma
    Ppi = P[sigma, np.arange(16)][:, :16]  # transient part (terminations leave)
    rpi = R[np.arange(16), sigma]
    start = env.unwrapped.initial_state_distrib
    N = np.linalg.solve(np.eye(16) - Ppi, np.eye(16))
    success, length = start @ N @ rpi, start @ N @ np.ones(16)
    assert pi.objective == pytest.approx(success / length, rel=1e-9)


def test_gymnasium_refuses_an_environment_without_a_table(gym):
    env = gym.make("CartPole-v1")
    with pytest.raises(InputError, match="finite transition table env.unwrapped.P"):
        MDP.from_gymnasium(env)
    with pytest.raises(InputError, match="terminal must be one of 'absorb', 'restart'"):
        MDP.from_gymnasium(gym.make("FrozenLake-v1"), terminal="reset")
