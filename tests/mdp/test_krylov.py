"""The iterative solves of large unordered graphs (secopt.mdp.krylov) against numpy's
dense solves of the same systems, and against value iteration (an independent method)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, Objective, solve
from secopt.mdp.krylov import (
    ITERATIVE_MIN_STATES,
    SAMPLE,
    envelope_work,
    fills_in,
    poisson_bias,
    sparse_solve,
)
from secopt.mdp.linalg import factor_m_matrix
from tests.textbook import random_sparse


def random_sparse_model(S: int, A: int = 3, seed: int = 0) -> MDP:
    """A random sparse MDP (tests.textbook.random_sparse: six successors per pair)."""
    P, cost, A = random_sparse(S, A, seed=seed)
    s, a = np.repeat(np.arange(S), A), np.tile(np.arange(A), S)
    return MDP.from_pairs(s, a, P, {"cost": cost})


S = ITERATIVE_MIN_STATES + 500


@pytest.fixture(scope="module")
def model():
    return random_sparse_model(S)


def test_an_unordered_graph_fills_in_and_a_lattice_does_not(model):
    Ppi = model.policy_matrix(model.deterministic(np.zeros(S, dtype=int)))
    M = sp.csr_array(sp.eye_array(S) - 0.5 * Ppi)
    assert fills_in(M, np.arange(S))
    side = 60  # a 60 x 60 lattice walk: widths of 60, 1.7 % of the size
    grid = sp.kron(
        sp.eye_array(side), sp.diags_array([0.25, 0.25], offsets=[-1, 1], shape=(side, side))
    )
    grid = grid + sp.kron(
        sp.diags_array([0.25, 0.25], offsets=[-1, 1], shape=(side, side)), sp.eye_array(side)
    )
    assert not fills_in(sp.csr_array(sp.eye_array(side * side) - grid), np.arange(side * side))


@pytest.mark.parametrize("seed", range(4))
def test_the_envelope_is_that_of_the_symmetrised_pattern(seed):
    """With every state sampled (n <= SAMPLE) the estimate is exact, so it must equal the
    brute-force envelope of the pattern of A + A^T, built densely here: f_i the first
    column of row i of that pattern in the order, W = sum_i (i - f_i)^2. A hub's row
    (an upper arrow) and a hub's column (a lower arrow) must count alike, in CSR and
    CSC and transposed."""
    rng = np.random.default_rng(seed)
    n = 300
    assert n <= SAMPLE
    dense = (rng.random((n, n)) < 0.01) * rng.random((n, n))
    dense[0, :] = 1.0 if seed % 2 else dense[0, :]  # a hub's row in half the cases
    dense[np.arange(n), np.arange(n)] = 1.0
    order = rng.permutation(n) if seed >= 2 else np.arange(n)
    B = (dense != 0) | (dense.T != 0)
    Bo = B[np.ix_(order, order)]
    first = np.argmax(Bo, axis=1)  # first column in the order, <= the diagonal
    widths = np.arange(n) - first
    expected = (float(np.sum(widths.astype(float) ** 2)), float(np.median(widths)))
    for A in (sp.csr_array(dense), sp.csc_array(dense), sp.csr_array(dense.T)):
        work, width = envelope_work(A, order)
        assert work == pytest.approx(expected[0], rel=1e-12) and width == expected[1]


def test_the_iterative_solves_match_numpys_dense_ones(model):
    rng = np.random.default_rng(1)
    Ppi = model.policy_matrix(model.deterministic(rng.integers(0, 3, S)))
    M = sp.csr_array(sp.eye_array(S) - 0.9 * Ppi)
    b = rng.random(S)
    dense = np.linalg.solve(M.toarray(), b)
    np.testing.assert_allclose(sparse_solve(M, b), dense, rtol=1e-12)
    solver = factor_m_matrix(M)
    assert getattr(solver, "iterative", False)
    np.testing.assert_allclose(solver(b), dense, rtol=1e-12)
    np.testing.assert_allclose(solver(b, "T"), np.linalg.solve(M.toarray().T, b), rtol=1e-12)
    # the bias of the policy: (I - P) h = c - g with p h = 0, p the stationary law
    Pd = Ppi.toarray()
    w, V = np.linalg.eig(Pd.T)
    p = np.real(V[:, np.argmin(np.abs(w - 1))])
    p /= p.sum()
    c = rng.random(S)
    g = p @ c
    h = poisson_bias(Ppi, p, c - g)
    np.testing.assert_allclose(h - Pd @ h, c - g, atol=1e-12)


def test_average_and_discounted_answers_match_value_iteration(model):
    """The default (PI, iterative evaluations) against RVI and VI, independent methods,
    and the discounted values of the returned policy against numpy's dense solve."""
    o = Objective({"cost": 1.0})
    pi, rvi = solve(model, o), solve(model, o, method="rvi")
    assert pi.objective == pytest.approx(rvi.objective, rel=1e-10)
    d, vi = solve(model, o, discount=0.95), solve(model, o, discount=0.95, method="vi")
    np.testing.assert_allclose(d.values, vi.values, rtol=1e-10)
    Ppi = model.policy_matrix(d.policy).toarray()
    cpi = model.policy_average(d.policy, model.metrics["cost"])
    np.testing.assert_allclose(d.values, np.linalg.solve(np.eye(S) - 0.95 * Ppi, cpi), rtol=1e-12)


def test_the_power_law_is_the_dense_solves_law(model):
    """A fast-mixing class's law by damped power iteration (krylov.power_law) against
    numpy's dense solve of p (I - P) = 0, sum p = 1; and the stationary module takes it
    (the graph fills in, its magnitudes share one scale)."""
    from secopt.mdp.krylov import power_law
    from secopt.mdp.stationary import stationary_distribution

    pol = model.deterministic(model.action_of[model.greedy_pairs(model.metrics["cost"])])
    P = model.policy_matrix(pol)
    dense = np.eye(S) - P.toarray().T
    dense[-1] = 1.0
    ref = np.linalg.solve(dense, np.r_[np.zeros(S - 1), 1.0])
    p = power_law(P)
    assert p is not None and np.max(np.abs(p - ref)) <= 1e-12 * ref.max()
    q = stationary_distribution(P, np.arange(S), np.ones(S))
    assert np.max(np.abs(q - ref)) <= 1e-12 * ref.max()


def test_a_periodic_chain_meets_the_power_rule_through_its_damping():
    """A cycle 0 -> 1 -> ... -> n-1 -> 0 is periodic: undamped powers never settle; the
    damped iteration converges to the uniform law (exact: the chain is doubly stochastic)."""
    from secopt.mdp.krylov import power_law

    n = 5
    P = sp.csr_array((np.ones(n), (np.arange(n), (np.arange(n) + 1) % n)), shape=(n, n))
    p = power_law(P)
    assert p is not None and np.allclose(p, 1.0 / n, rtol=0, atol=1e-15)


@pytest.mark.parametrize("beta", [0.5, 0.99])
def test_discounted_sweeps_meet_numpys_solve_within_their_bound(model, beta):
    """MacQueen's bounds on a random sparse graph: the midpoint against numpy's dense
    solve of (I - beta P_pi) v = c, to the acceptance bound (KRYLOV_RTOL of 2|v| + |c|),
    for one column and for two at once."""
    from secopt.mdp.krylov import KRYLOV_RTOL, discounted_sweeps

    rng = np.random.default_rng(3)
    Ppi = model.policy_matrix(model.deterministic(rng.integers(0, 3, S)))
    C = rng.random((S, 2))
    ref = np.linalg.solve(np.eye(S) - beta * Ppi.toarray(), C)
    both = discounted_sweeps(Ppi, C, beta)
    one = discounted_sweeps(Ppi, C[:, 0], beta)
    bound = KRYLOV_RTOL * (2 * np.abs(ref).max(axis=0) + np.abs(C).max(axis=0))
    assert np.all(np.abs(both - ref).max(axis=0) <= bound)
    assert np.abs(one - ref[:, 0]).max() <= bound[0]


def test_discounted_sweeps_give_up_on_a_periodic_chain():
    """A two-cycle: the span of T v - v never shrinks (each sweep swaps the states), so
    the sweeps give up (None) within their window and GMRES answers instead."""
    from secopt.mdp.krylov import SWEEP_MAX, discounted_sweeps

    P = sp.csr_array(np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert SWEEP_MAX > 20 and discounted_sweeps(P, np.array([1.0, 0.0]), 0.99) is None


def test_the_bias_sweeps_hand_a_slowly_mixing_chain_to_gmres():
    """Two 150-state random blocks coupled by 1e-6 each way: the damped sweeps'
    residual stops shrinking (the coupling mode decays by 1e-6 a sweep), so they give up
    and GMRES answers; on the fast-mixing random graph the sweeps answer themselves. Each
    bias solves the Poisson equation (the law by numpy's dense solve of p (I - P) = 0 with
    one equation replaced by the normalisation)."""
    from secopt.mdp.krylov import _bias_sweeps

    rng = np.random.default_rng(5)
    n, eps = 150, 1e-6
    blocks = [rng.random((n, n)) * (rng.random((n, n)) < 0.02) + np.eye(n) * 1e-3 for _ in "ab"]
    P = np.zeros((2 * n, 2 * n))
    P[:n, :n], P[n:, n:] = blocks
    P /= P.sum(axis=1, keepdims=True)
    P[:n, :n] *= 1 - eps
    P[n:, n:] *= 1 - eps
    P[np.arange(n), n + np.arange(n)] = eps
    P[n + np.arange(n), np.arange(n)] = eps
    for chain in (P, random_sparse_model(S).policy_matrix(np.eye(3)[np.zeros(S, int)]).toarray()):
        A = np.eye(chain.shape[0]) - chain.T
        A[0] = 1.0
        p = np.linalg.solve(A, np.eye(chain.shape[0])[0])
        c = rng.random(chain.shape[0])
        excess = c - p @ c
        slow = chain is P
        Pm = sp.csr_array(chain)
        assert (_bias_sweeps(Pm, excess) is None) == slow
        h = poisson_bias(Pm, p, excess)
        np.testing.assert_allclose(h - chain @ h, excess, atol=1e-10 * np.abs(h).max())
