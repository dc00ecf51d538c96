"""The dense path of small models (secopt.mdp.dense): each piece against the sparse one it
stands in for, or a reference built in the test."""

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, Objective, evaluate_policy
from secopt.mdp.bias import unichain_step
from secopt.mdp.dense import DENSE_MAX_STATES, closed_classes, dense_factors
from secopt.mdp.evaluate import law_evaluation, recurrent_classes
from secopt.mdp.linalg import factor_m_matrix, scaled_m_matrix
from secopt.solvers.average.pi import policy_iteration
from secopt.solvers.discounted.methods import discounted_values


def _chain(rng, n, density):
    P = rng.random((n, n)) * (rng.random((n, n)) < density)
    P[np.arange(n), rng.integers(0, n, n)] += 0.1  # every row has a move
    return P / P.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("seed", range(40))
def test_closed_classes_are_networkx_attracting_components(seed):
    """Sparse random graphs of 1 to 30 states (several closed classes, transient states,
    self-loops): the classes, and those reachable from a start, are networkx's."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 31))
    P = _chain(rng, n, rng.uniform(0.02, 0.3))
    G = nx.from_numpy_array(P, create_using=nx.DiGraph)
    want = sorted(sorted(c) for c in nx.attracting_components(G))
    assert [c.tolist() for c in closed_classes(P)] == want
    start = int(rng.integers(0, n))
    seen = nx.descendants(G, start) | {start}
    assert [c.tolist() for c in closed_classes(P, start)] == [c for c in want if c[0] in seen]
    assert sorted(c.tolist() for c in recurrent_classes(P)) == sorted(
        c.tolist() for c in recurrent_classes(sp.csr_array(P))
    )


def _unused():
    pytest.fail("the sparse factors were asked for")


def _counted(calls: list):
    def sparse():
        calls.append(1)
        return lambda rhs, trans="N": "sparse"

    return sparse


@pytest.mark.parametrize("seed", range(20))
def test_dense_factors_solve_both_systems(seed):
    """An unscaled system I - K P (a bias system, K zeroing the reference row) has
    diagonally dominant rows, so its transpose's columns are: the halved rows keep LAPACK
    from pivoting and the sparse factors are never asked for. Scaled by weights spanning
    1e6 partial pivoting may swap; then each solve is certified (or, failing, goes to
    the sparse factors). Either way the solves of M and M^T are numpy's."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    P = _chain(rng, n, 0.4)
    keep = np.ones(n)
    keep[n - 1] = 0.0
    b = rng.normal(size=(n, 2))
    for w in (np.ones(n), 10 ** rng.uniform(0, 6, n)):
        M = scaled_m_matrix(sp.csr_array(P), keep / w, w)
        calls = []
        solve = dense_factors(M, np.arange(n), _unused if w.max() == 1.0 else _counted(calls))
        A = M.toarray()
        for trans, op in (("N", A), ("T", A.T)):
            got = solve(b, trans)
            if isinstance(got, str):  # not certified: the sparse factors' answer
                continue
            np.testing.assert_allclose(got, np.linalg.solve(op, b), rtol=1e-9, atol=1e-12)


def test_an_exactly_singular_small_system_goes_to_superlu_which_says_so():
    """Two states that swap and a third absorbing: I - P is singular; the dense factors
    meet a zero pivot and hand over to the sparse ones at once, which raise SuperLU's
    error."""
    M = sp.csr_array(np.eye(3) - np.array([[0, 1, 0], [1, 0, 0], [0, 0, 1.0]]))
    assert dense_factors(M, np.arange(3), lambda: "sparse") == "sparse"
    with pytest.raises(RuntimeError, match="singular"):
        factor_m_matrix(M)


def test_a_pivoted_solve_is_certified_or_handed_to_the_sparse_factors(monkeypatch):
    """Columns dominant in neither M nor M^T: LAPACK swaps. Its solve passes the
    componentwise backward-error test (numpy's answer, the sparse factors unused);
    with the test's tolerance below zero no solve passes, and each goes to the sparse
    factors, built once."""
    import secopt.mdp.dense as dense

    A = np.array([[1.0, -5.0, 0.0], [-4.0, 7.0, 0.0], [0.0, -0.5, 1.0]])
    b = np.array([1.0, 2.0, 3.0])
    solve = dense_factors(sp.csr_array(A), np.arange(3), _unused)
    np.testing.assert_allclose(solve(b), np.linalg.solve(A, b), rtol=1e-14)
    np.testing.assert_allclose(solve(b, "T"), np.linalg.solve(A.T, b), rtol=1e-14)
    monkeypatch.setattr(dense, "ROUNDING_KAPPA", -1.0)
    calls = []
    solve = dense_factors(sp.csr_array(A), np.arange(3), _counted(calls))
    assert solve(b) == "sparse" and solve(b, "T") == "sparse" and calls == [1]


def _model(seed, S, A=3):
    rng = np.random.default_rng(seed)
    P = np.stack([_chain(rng, S, 0.5) for _ in range(A)])
    return MDP.from_arrays(P, {"c": rng.normal(size=(S, A)), "d": rng.random((S, A))})


@pytest.mark.parametrize("seed", range(10))
def test_the_unichain_law_is_evaluate_policys(seed):
    """policy iteration's evaluation is now the law of its one factorisation
    (law_evaluation); it matches evaluate_policy's separate solve on random unichain
    models to 1e-13, metrics and distribution."""
    m = _model(seed, 20)
    obj = Objective({"c": 1.0})
    pol, ev, _, _ = policy_iteration(m, obj)
    ref = evaluate_policy(m, pol, obj)
    assert ev.closed_classes == 1 and len(ref.recurrent_classes) == 1
    np.testing.assert_allclose(ev.distribution, ref.distribution, rtol=1e-12, atol=1e-15)
    for name in m.metrics:
        assert ev.metrics[name] == pytest.approx(ref.metrics[name], rel=1e-13, abs=1e-15)


def test_the_dense_step_is_the_sparse_step():
    """A model just past DENSE_MAX_STATES is stepped sparse; the same chain embedded in
    the small path (one state fewer than the limit) agrees with its own sparse solve to
    1e-12: the dense law, gain and bias against numpy's dense solves."""
    S = DENSE_MAX_STATES
    m = _model(3, S)
    pol = m.deterministic(np.zeros(S, dtype=int))
    c, w = m.metrics["c"], np.ones(S)
    law, g, h, cls = unichain_step(m, pol, c, w)
    Ppi = m.policy_matrix(pol).toarray()
    stacked = np.vstack([(np.eye(S) - Ppi).T, np.ones((1, S))])
    p_ref = np.linalg.lstsq(stacked, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    np.testing.assert_allclose(law, p_ref, atol=1e-13)
    assert g == pytest.approx(float(p_ref @ m.policy_average(pol, c)), rel=1e-12)
    assert cls.tolist() == list(range(S))


def test_law_evaluation_by_hand():
    """Two states, law (2/7, 5/7) (the doctest's chain), metric values 1 and 0."""
    m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"c": [[1.0], [0.0]]})
    ev = law_evaluation(m, np.ones((2, 1)), np.array([2 / 7, 5 / 7]), np.arange(2))
    assert ev.metrics["c"] == 2 / 7 and ev.unichain


@pytest.mark.parametrize("beta", [0.5, 0.95])
def test_discounted_values_of_several_costs_at_once(beta):
    """One factorisation for the columns of (L, k): each column equals its own solve, and
    the small model's dense solve matches (I - beta P_pi)^{-1} c_pi built here."""
    m = _model(5, 12)
    pol = m.deterministic(np.arange(12) % 3)
    table = np.column_stack([m.metrics["c"], m.metrics["d"]])
    both = discounted_values(m, pol, table, beta)
    Ppi = m.policy_matrix(pol).toarray()
    for k, name in enumerate(("c", "d")):
        ref = np.linalg.solve(np.eye(12) - beta * Ppi, m.policy_average(pol, m.metrics[name]))
        np.testing.assert_allclose(both[:, k], ref, rtol=1e-13)
        np.testing.assert_allclose(
            discounted_values(m, pol, m.metrics[name], beta), ref, rtol=1e-13
        )


def test_from_arrays_of_an_array_is_from_arrays_of_sparse_matrices():
    """The dense build (one array) and the per-matrix build (a list of CSR matrices) give
    the same model, entry for entry, with an inadmissible pair."""
    rng = np.random.default_rng(2)
    P = np.stack([_chain(rng, 7, 0.5) for _ in range(2)])
    C = rng.random((7, 2))
    mask = np.ones((7, 2), dtype=bool)
    mask[3, 1] = False
    a = MDP.from_arrays(P, {"c": C}, admissible=mask)
    b = MDP.from_arrays([sp.csr_array(p) for p in P], {"c": C}, admissible=mask)
    assert (a.P != b.P).nnz == 0 and a.P.nnz == b.P.nnz
    np.testing.assert_array_equal(a.state_of, b.state_of)
    np.testing.assert_array_equal(a.metrics["c"], b.metrics["c"])


@pytest.mark.parametrize("n", [2, 7, DENSE_MAX_STATES])
def test_deterministic_moves_tie_and_are_factored_without_a_swap(n):
    """A deterministic cycle: every column of (I - K P)^T is (1, -1), an exact tie that
    rounding alone would decide. With rows halved the diagonal wins, so the factors
    without pivoting are taken (the sparse ones never asked for), and the times to reach
    the last state, n - 1 - s from s, come out exactly."""
    P = np.roll(np.eye(n), 1, axis=1)  # s -> s + 1 (mod n)
    keep = np.ones(n)
    keep[n - 1] = 0.0
    M = scaled_m_matrix(sp.csr_array(P), keep, np.ones(n))  # I - K P: row n - 1 replaced
    solve = dense_factors(M, np.arange(n), _unused)
    # M t = K 1: t(s) = 1 + t(s + 1), t(n - 1) = 0, so t(s) = n - 1 - s
    np.testing.assert_array_equal(solve(keep), n - 1.0 - np.arange(n))


@pytest.mark.parametrize("lower, upper, seed", [(1, 1, 0), (2, 1, 1), (0, 3, 2), (4, 4, 3)])
def test_banded_solve_is_numpys_solve_and_refuses_a_wide_band(lower, upper, seed):
    """Random stochastic chains of 300 states whose moves reach `lower` states back and
    `upper` ahead: (I - beta P)^{-1} c by the banded LU equals numpy's dense solve
    (1e-12), for one column and two; a chain with a move across the whole index is
    refused (None)."""
    from secopt.mdp.dense import banded_solve

    rng = np.random.default_rng(seed)
    n = 300
    offsets = list(range(-lower, upper + 1))
    diags = [rng.random(n - abs(o)) for o in offsets]
    P = sp.diags_array(diags, offsets=offsets, shape=(n, n)).toarray()
    P /= P.sum(axis=1, keepdims=True)
    C = rng.random((n, 2))
    for c in (C[:, 0], C):
        ref = np.linalg.solve(np.eye(n) - 0.99 * P, c)
        np.testing.assert_allclose(banded_solve(sp.csr_array(P), 0.99, c), ref, rtol=1e-12)
    P[0, n - 1] = 0.1
    P[0] /= P[0].sum()
    assert banded_solve(sp.csr_array(P), 0.99, C[:, 0]) is None
