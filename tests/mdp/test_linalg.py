"""Linear algebra of the MDP core (secopt.mdp.linalg)."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import secopt.mdp.linalg as linalg
from secopt.mdp.linalg import factor_m_matrix, gth_stationary, spectral_radius_below
from tests.textbook import birth_death


def test_gth_keeps_relative_accuracy_on_a_nearly_decomposable_birth_death_chain():
    """A birth-death chain whose up-probabilities are 1e-12 and whose down-probabilities
    are 0.5: detailed balance gives p(i+1)/p(i) = up(i)/down(i+1) in closed form, so
    p(i) ~ (2e-12)^i spans 10^-60 and more. GTH matches every entry to ~1e-14
    relative, however small."""
    n = 6
    up, down = 1e-12, 0.5
    P = birth_death(n, up, down)
    ratio = up / down
    exact = ratio ** np.arange(n)
    exact /= exact.sum()
    p = gth_stationary(P)
    np.testing.assert_allclose(p, exact, rtol=1e-13)
    assert p[-1] == pytest.approx(ratio**5, rel=1e-13)


def test_gth_refuses_a_reducible_chain():
    with pytest.raises(ValueError, match="not irreducible"):
        gth_stationary(np.eye(2))


@pytest.mark.parametrize("ordering", ["natural", "rcm"])
def test_both_orderings_solve_scaled_m_matrices_as_a_dense_solve_does(ordering):
    """Random sparse substochastic P (with a hub column every row reaches, and a replaced
    reference row given as ``last``): M = I - P solved both ways, transposed too, equals
    numpy's dense solve to 1e-12."""
    import scipy.sparse as sp

    from secopt.mdp.linalg import factor_m_matrix

    rng = np.random.default_rng(3)
    for _ in range(5):
        m = 300
        P = sp.random_array((m, m), density=0.01, random_state=rng, format="lil")
        P[:, 0] = 0.05  # a hub: every state can move to state 0
        P = sp.csr_array(P)
        P = sp.diags_array(0.98 / np.asarray(P.sum(axis=1)).ravel()) @ P
        M = sp.csr_array(sp.eye_array(m) - P)
        rhs = rng.standard_normal(m)
        solve = factor_m_matrix(M, last=7, ordering=ordering)
        dense = M.toarray()
        np.testing.assert_allclose(solve(rhs), np.linalg.solve(dense, rhs), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            solve(rhs, "T"), np.linalg.solve(dense.T, rhs), rtol=1e-12, atol=1e-12
        )


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 60),
    density=st.floats(0.02, 0.5),
    self_loops=st.booleans(),
    transposed=st.booleans(),
)
def test_scaled_m_matrix_is_scipys_composition_bit_for_bit(
    seed, m, density, self_loops, transposed
):
    """``I - diag(l) P diag(r)`` from one construction equals scipy's own composition of
    the same operators (the reference), entry for entry and with the same stored pattern:
    a zero row (``l = 0`` at the replaced reference row) stores only its diagonal, and a
    self-loop's 1 - x is the composition's. A CSC ``P`` (a CSR matrix's transpose, as the
    stationary equations pass it) gives the same matrix in CSC."""
    rng = np.random.default_rng(seed)
    P = sp.random_array((m, m), density=density, random_state=rng, format="csr")
    if self_loops:
        P = sp.csr_array(P + sp.diags_array(rng.random(m)))
    if transposed:
        P = P.T
    left, right = rng.random(m) + 0.5, rng.random(m) * 3 + 1
    left[rng.integers(m)] = 0.0
    composed = sp.eye_array(m) - sp.diags_array(left) @ P @ sp.diags_array(right)
    reference = sp.csc_array(composed) if transposed else sp.csr_array(composed)
    reference.sum_duplicates()
    M = linalg.scaled_m_matrix(P, left, right)
    assert M.format == ("csc" if transposed else "csr")
    assert np.array_equal(M.indptr, reference.indptr)
    assert np.array_equal(M.indices, reference.indices)
    assert np.array_equal(M.data, reference.data)


def test_an_unknown_ordering_is_named():
    import scipy.sparse as sp

    from secopt.base.errors import InputError
    from secopt.mdp.linalg import factor_m_matrix

    with pytest.raises(InputError, match="ordering must be one of natural, rcm, auto, found 'amd'"):
        factor_m_matrix(sp.eye_array(3), ordering="amd")


def test_a_belief_model_on_a_markov_link_asks_for_rcm_and_both_give_one_answer(paper_system):
    """The unknown eavesdropper's model hints "rcm"; a Howard step's law, gain and bias
    are the same (1e-12) under the natural order the counter grids use."""
    import dataclasses

    from secopt import MarkovChannel, Objective, solve_rvi, unknown_model
    from secopt.mdp.bias import unichain_step

    link = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], [0.6, 0.2])
    model = unknown_model(paper_system, link, 4)
    assert model.hint("lu_ordering") == "rcm"
    obj = Objective({"estimation_error": 0.3, "information": 0.7})
    pol = solve_rvi(model, obj).policy
    natural = dataclasses.replace(
        model, extensions=(dataclasses.replace(model.extensions[0], lu_ordering="natural"),)
    )
    c, w = model.cost(obj), model.magnitude(obj)
    a, b = unichain_step(model, pol, c, w), unichain_step(natural, pol, c, w)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-12, atol=1e-15)
    assert a[1] == pytest.approx(b[1], rel=1e-12)
    np.testing.assert_allclose(a[2], b[2], rtol=1e-10, atol=1e-10)


def _dense_radius(T) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(T, dtype=float)))))


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 30),
    density=st.sampled_from([0.05, 0.2, 0.6]),
    offset=st.sampled_from([-0.3, -1e-3, -1e-5, 1e-5, 1e-3, 0.3]),
)
def test_the_radius_test_agrees_with_dense_eigenvalues(seed, n, density, offset):
    """Sparse non-negative matrices (reducible, with zero rows, or nilpotent at low
    density): the test's answer is numpy's eigenvalues' at limits on either side."""
    rng = np.random.default_rng(seed)
    T = rng.random((n, n)) * (rng.random((n, n)) < density)
    rho = _dense_radius(T)
    limit = rho * (1 + offset) if rho > 0 else abs(offset)
    assert spectral_radius_below(sp.csr_array(T), limit) == (rho < limit)


def test_the_bracket_decides_without_eigenvalues_far_from_the_limit(monkeypatch):
    """A substochastic survival chain (the counter survives with 0.4, waits with 1 twice):
    rho = 0.4^(1/3) = 0.7368 (T^3 = 0.4 I on the cycle), so ||T^k|| <= 0.4^(k/3 - 1)
    and the norm bound decides 0.8 alone; a permutation (rho = 1, every power of norm 1,
    T 1 = 1) is decided on both sides."""
    calls = []
    monkeypatch.setattr(linalg, "spectral_radius", lambda T: calls.append(T) or 0.0)
    cycle = sp.csr_array(np.array([[0, 1, 0], [0, 0, 1], [0.4, 0, 0]]))
    assert spectral_radius_below(cycle, 0.8)
    perm = sp.csr_array(np.eye(4)[[1, 2, 3, 0]])
    assert spectral_radius_below(perm, 1.01) and not spectral_radius_below(perm, 0.99)
    assert calls == []
    nilpotent = sp.csr_array(np.triu(np.ones((5, 5)), 1))
    assert spectral_radius_below(nilpotent, 1e-300) and calls == []


def test_a_close_call_goes_to_the_eigenvalues(monkeypatch):
    """Within the margin, or below the limit where the Collatz-Wielandt lower bound of a
    periodic chain stays at 0.4 (the cycle's ratios repeat), the eigenvalues decide."""
    calls = []
    real = linalg.spectral_radius
    monkeypatch.setattr(linalg, "spectral_radius", lambda T: calls.append(1) or real(T))
    cycle = sp.csr_array(np.array([[0, 1, 0], [0, 0, 1], [0.4, 0, 0]]))
    rho = 0.4 ** (1 / 3)
    assert spectral_radius_below(cycle, rho * (1 + 1e-9)) and calls == [1]
    assert not spectral_radius_below(cycle, 0.7) and calls == [1, 1]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_states=st.integers(1, 30),
    n_actions=st.integers(1, 4),
    deterministic=st.booleans(),
    stored_zeros=st.booleans(),
)
def test_policy_rows_is_the_weighted_sum_of_the_chosen_rows(
    seed, n_states, n_actions, deterministic, stored_zeros
):
    """``policy_rows`` equals the dense ``Σ_a π(a|s) P(pair(s, a), ·)`` written out in
    the test (a loop over states and their pairs), for deterministic policies (the row
    gather) and randomized ones (the product), on a model where some states miss some
    actions and ``P`` may store explicit zeros: canonical CSR with no stored zero, 32-bit
    indices."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, n_actions + 1, size=n_states)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    n_pairs = int(counts.sum())
    dense = rng.random((n_pairs, n_states)) * (rng.random((n_pairs, n_states)) < 0.4)
    dense[np.arange(n_pairs), rng.integers(n_states, size=n_pairs)] += 1.0
    dense /= dense.sum(axis=1, keepdims=True)
    P = sp.csr_array(dense)
    if stored_zeros:  # an explicit zero stored in P's pattern
        P = sp.csr_array((np.where(P.data < 0.2, 0.0, P.data), P.indices, P.indptr), P.shape)
        dense = P.toarray()
    weights = np.zeros(n_pairs)
    for s in range(n_states):
        if deterministic:
            weights[starts[s] + rng.integers(counts[s])] = 1.0
        else:
            weights[starts[s] : starts[s] + counts[s]] = rng.dirichlet(np.ones(counts[s]))
    want = np.zeros((n_states, n_states))
    for s in range(n_states):
        for k in range(starts[s], starts[s] + counts[s]):
            want[s] += weights[k] * dense[k]
    got = linalg.policy_rows(P, starts, weights)
    np.testing.assert_allclose(got.toarray(), want, rtol=1e-15, atol=0)
    assert got.has_canonical_format and np.all(got.data != 0)
    assert got.indices.dtype == np.int32


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 50))
def test_a_permuted_m_matrix_is_scipys_indexing_and_factors_either_format(seed, m):
    """``_permuted_csc`` gives scipy's ``M[order][:, order]`` in canonical CSC, array for
    array; and ``factor_m_matrix`` of a CSR ``M`` (which factors ``M^T`` from the same
    arrays) solves both ``M y = b`` and ``M^T y = b`` as the CSC ``M`` does and as
    numpy's dense solve does (1e-12)."""
    rng = np.random.default_rng(seed)
    P = sp.random_array((m, m), density=0.2, random_state=rng, format="csr")
    P = sp.csr_array(P + sp.diags_array(rng.random(m)))
    P = sp.diags_array(0.9 / np.asarray(P.sum(axis=1)).ravel()) @ P
    M = sp.csr_array(sp.eye_array(m) - P)
    order = rng.permutation(m)
    want = sp.csc_array(M[order][:, order])
    want.sum_duplicates()
    got = linalg._permuted_csc(sp.csc_array(M), order)
    assert np.array_equal(got.indptr, want.indptr)
    assert np.array_equal(got.indices, want.indices)
    assert np.array_equal(got.data, want.data)
    b = rng.standard_normal(m)
    dense = M.toarray()
    for form in (M, sp.csc_array(M)):
        solve = linalg.factor_m_matrix(form, last=int(order[0]))
        np.testing.assert_allclose(solve(b), np.linalg.solve(dense, b), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            solve(b, "T"), np.linalg.solve(dense.T, b), rtol=1e-12, atol=1e-12
        )


def test_gth_law_of_masses_spanning_past_the_floating_point_range():
    """A birth-death chain with up 0.09 and down 0.44 per step over 600 states: its law is
    geometric, p(k) proportional to (0.09 / 0.44)^k (detailed balance, a closed form),
    spanning 1e-413: the masses past 1e-308 of the largest are zero, the others exact."""
    n, up, down = 600, 0.09, 0.44
    P = birth_death(n, up, down)
    p = gth_stationary(P)
    r = up / down
    k = np.arange(n)
    with np.errstate(under="ignore"):
        ref = (1 - r) * r**k / (1 - r**n)
    assert np.all(np.isfinite(p)) and abs(p.sum() - 1.0) < 1e-15
    big = ref > 1e-290
    np.testing.assert_allclose(p[big], ref[big], rtol=1e-12)


def test_a_lattice_past_lattice_work_is_factored_by_minimum_degree(monkeypatch):
    """A 40 x 40 grid walk's system I - 0.99 P (its factors stay sparse): with
    LATTICE_WORK lowered below its envelope work, the "auto" order (a bare model's)
    takes SuperLU's minimum-degree order, without pivoting, and both solves equal those
    in index order and numpy's dense ones (1e-12)."""
    side = 40
    walk = sp.diags_array([0.25, 0.25], offsets=[-1, 1], shape=(side, side))
    grid = sp.kron(sp.eye_array(side), walk) + sp.kron(walk, sp.eye_array(side))
    n = side * side
    M = sp.csr_array(sp.eye_array(n) - 0.99 * grid)
    b = np.random.default_rng(0).random(n)
    natural = factor_m_matrix(M, last=n - 1)
    monkeypatch.setattr(linalg, "LATTICE_WORK", 0.0)
    calls = []
    real_splu = linalg.spla.splu
    monkeypatch.setattr(
        linalg.spla, "splu", lambda A, **kw: calls.append(kw["permc_spec"]) or real_splu(A, **kw)
    )
    mmd = factor_m_matrix(M, last=n - 1, ordering="auto")
    assert calls == ["MMD_AT_PLUS_A"]
    dense = M.toarray()
    for trans, op in (("N", dense), ("T", dense.T)):
        ref = np.linalg.solve(op, b)
        np.testing.assert_allclose(mmd(b, trans), ref, rtol=1e-12)
        np.testing.assert_allclose(natural(b, trans), ref, rtol=1e-12)
