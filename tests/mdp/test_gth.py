"""Subtraction-free solves of (I - Q) x = b against exact rational arithmetic and closed forms."""

from fractions import Fraction

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt.mdp import gth
from secopt.mdp.gth import gth_solve


def _birth_death(n, up, down):
    """Q of a birth-death chain on 0..n-1 that is left only upwards from n - 1."""
    rows, cols, vals = [], [], []
    for s in range(n):
        if s + 1 < n:
            rows.append(s), cols.append(s + 1), vals.append(up)
        if s > 0:
            rows.append(s), cols.append(s - 1), vals.append(down)
    exits = np.zeros(n)
    exits[-1] = up
    return sp.csr_array((vals, (rows, cols)), shape=(n, n)), exits


def _exact(Q, exits, b, transpose=False):
    """The solution in exact rationals (Gauss-Jordan over fractions), the diagonal written
    as exit + off-diagonal row sum, as the model means it (``transpose``: of the
    transposed system, that same matrix transposed)."""
    Qd = Q.toarray()
    n = Qd.shape[0]
    M = [[Fraction(0)] * n + [Fraction(b[i])] for i in range(n)]
    for i in range(n):
        for j in range(n):
            if i != j:
                M[i][j] = -Fraction(Qd[i, j])
        M[i][i] = Fraction(exits[i]) + sum(Fraction(Qd[i, j]) for j in range(n) if j != i)
    if transpose:
        M = [[M[j][i] for j in range(n)] + [M[i][n]] for i in range(n)]
    for k in range(n):
        p = M[k][k]
        M[k] = [v / p for v in M[k]]
        for i in range(n):
            if i != k and M[i][k] != 0:
                f = M[i][k]
                M[i] = [a - f * c for a, c in zip(M[i], M[k], strict=True)]
    return np.array([float(M[i][n]) for i in range(n)])


def test_a_queue_that_is_left_once_in_1e21_steps():
    """A birth-death chain of 30 states drifting down (0.44) against a rare step up (0.09):
    leaving from the top takes about 1.7e21 steps. The LU of I - Q loses every digit (its
    answer is off by 100 %); the GTH solve matches exact rational arithmetic to 1e-14."""
    Q, exits = _birth_death(30, 0.09, 0.44)
    b = np.ones(30)
    exact = _exact(Q, exits, b)
    assert exact[0] > 1e21
    np.testing.assert_allclose(gth_solve(Q, exits, b), exact, rtol=1e-14)
    lu = spla.spsolve(sp.csc_array(sp.eye_array(30) - Q), b)
    assert np.max(np.abs(lu / exact - 1)) > 1e-2  # what the careful path is for


def test_a_right_hand_side_of_both_signs_and_several_columns():
    """Costs of both signs (the c - g of a bias) and two right-hand sides at once."""
    Q, exits = _birth_death(12, 0.2, 0.7)
    b = np.column_stack([np.linspace(-3, 5, 12), np.cos(np.arange(12.0))])
    x = gth_solve(Q, exits, b)
    for k in range(2):
        np.testing.assert_allclose(x[:, k], _exact(Q, exits, b[:, k]), rtol=1e-12, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 9), dense=st.booleans())
def test_random_substochastic_matrices_match_exact_arithmetic(seed, n, dense):
    """Random sparse or dense Q (the wide-band path and the band path), exits of 1e-12 to
    0.5 in some rows, rows whose diagonal holds what is not left: entrywise accurate."""
    rng = np.random.default_rng(seed)
    A = rng.random((n, n)) * (rng.random((n, n)) < (1.0 if dense else 0.35))
    A[np.arange(n), (np.arange(n) + 1) % n] += 0.1  # a cycle through every state
    exits = np.zeros(n)
    exits[-1] = 10.0 ** rng.uniform(-12, np.log10(0.5))
    A *= ((1.0 - exits) / A.sum(axis=1))[:, None]
    b = rng.normal(size=n)
    np.testing.assert_allclose(
        gth_solve(sp.csr_array(A), exits, b),
        _exact(sp.csr_array(A), exits, b),
        rtol=1e-9,
        atol=1e-9 * np.abs(_exact(sp.csr_array(A), exits, np.abs(b))).max(),
    )


def test_a_closed_set_gives_inf_and_a_large_band_is_declined(monkeypatch):
    """A state that is never left: the pivot is zero, the answer inf (the caller reports
    it). Past GTH_SOLVE_MAX_WORK the solve declines (None) and the caller keeps its LU."""
    Q = sp.csr_array([[0.0, 1.0], [1.0, 0.0]])
    assert np.all(np.isinf(gth_solve(Q, np.zeros(2), np.ones(2))))
    monkeypatch.setattr(gth, "GTH_SOLVE_MAX_WORK", 1)
    Q, exits = _birth_death(10, 0.3, 0.3)
    assert gth_solve(Q, exits, np.ones(10)) is None


@pytest.mark.parametrize("n", [1, 3])
def test_tiny_systems(n):
    """One state left with probability 1/4: x = 4 b; a diagonal Q is ignored (self-loops)."""
    Q = sp.csr_array(np.diag(np.full(n, 0.75)))
    np.testing.assert_allclose(
        gth_solve(Q, np.full(n, 0.25), np.arange(1.0, n + 1)), 4 * np.arange(1.0, n + 1)
    )


def test_the_transposed_factors_solve_the_transposed_system():
    """``gth_factor(...)(b, trans=True)`` solves ``(I - Q)^T x = b``: against exact
    rationals on the transposed matrix (the diagonal is the original's: each state's exit
    plus its off-diagonal row sum)."""
    Q, exits = _birth_death(12, 0.09, 0.44)
    b = np.linspace(1.0, 2.0, 12)
    solve = gth.gth_factor(Q, exits)
    exact = _exact(Q, exits, b, transpose=True)
    assert exact[0] > 1e9  # a long passage: the LU's pivots would lose digits
    np.testing.assert_allclose(solve(b, trans=True), exact, rtol=1e-13)


def test_the_law_of_two_blocks_coupled_by_1e_12():
    """Two 3-state cycles, each left once in 1e12 steps, into the other: by symmetry each
    state carries 1/6 exactly; each block's states share its mass by the cycle's balance
    (a deterministic cycle: equal). GTH's law matches to rounding."""
    eps = 1e-12
    P = np.zeros((6, 6))
    for blk in (0, 3):
        for i in range(3):
            P[blk + i, blk + (i + 1) % 3] = 1.0
    P[2, 2 - 2], P[2, 3] = 1 - eps, eps  # state 2 goes on to 0, or rarely to 3
    P[5, 3], P[5, 0] = 1 - eps, eps
    law = gth.gth_law(sp.csr_array(P), 0)
    np.testing.assert_allclose(law, np.full(6, 1 / 6), rtol=1e-14)


@pytest.mark.parametrize(
    "lower, upper, seed", [(1, 1, 0), (1, 1, 1), (2, 1, 2), (1, 3, 3), (3, 2, 4)]
)
def test_the_scalar_elimination_is_the_vectorised_one(monkeypatch, lower, upper, seed):
    """Banded substochastic chains of 400 states (past the dense size) whose moves reach
    `lower` states back and `upper` ahead, some entries zero: the loop over Python floats
    (SCALAR_BAND) and the vectorised step give the same solves, bit for bit, as both run
    the same operations in the same order; and they solve the system (numpy's dense
    solve, 1e-12)."""
    import secopt.mdp.gth as gth

    rng = np.random.default_rng(seed)
    n = gth.DENSE_TRIANGLES + 200
    offsets = [o for o in range(-lower, upper + 1) if o != 0]
    diags = [rng.random(n - abs(o)) * (rng.random(n - abs(o)) < 0.8) for o in offsets]
    Q = sp.diags_array(diags, offsets=offsets, shape=(n, n)).tocsr()
    Q = sp.csr_array(Q / (1.2 * np.asarray(Q.sum(axis=1)).ravel().max()))
    exits = 1.0 - np.asarray(Q.sum(axis=1)).ravel()
    b = rng.random(n)
    scalar = gth.gth_factor(Q, exits)
    monkeypatch.setattr(gth, "SCALAR_BAND", -1)
    vectorised = gth.gth_factor(Q, exits)
    for trans in (False, True):
        np.testing.assert_array_equal(scalar(b, trans), vectorised(b, trans))
    M = np.eye(n) - Q.toarray()
    np.testing.assert_allclose(scalar(b), np.linalg.solve(M, b), rtol=1e-12)
