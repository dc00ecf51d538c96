"""Stationary laws of closed classes (secopt.mdp.stationary) against dense, closed-form
and GTH references."""

import numpy as np
import pytest
import scipy.sparse as sp

from secopt.mdp.evaluate import recurrent_classes
from secopt.mdp.stationary import stationary_distribution
from secopt.models.extension import estimation


def test_stationary_matches_dense_solve():
    rng = np.random.default_rng(1)
    P = rng.random((12, 12)) * (rng.random((12, 12)) < 0.4) + np.eye(12) * 0.01
    P /= P.sum(axis=1, keepdims=True)
    cls = recurrent_classes(sp.csr_array(P))
    assert len(cls) == 1
    p = stationary_distribution(sp.csr_array(P), cls[0])
    vals, vecs = np.linalg.eig(P.T)  # dense reference: left eigenvector of eigenvalue 1
    v = np.real(vecs[:, np.argmin(np.abs(vals - 1))])
    np.testing.assert_allclose(p, (v / v.sum())[cls[0]], rtol=1e-10, atol=1e-14)


def test_stiff_birth_death_chain():
    """Birth-death chain with ratio 1e-3 per step: masses span 1e-57 to 1. Detailed
    balance gives p(k) proportional to r^k (hand derivation), compared relatively."""
    n, r = 20, 1e-3
    P = np.zeros((n, n))
    for k in range(n):
        up = 0.5 * r if k < n - 1 else 0.0
        down = 0.5 if k > 0 else 0.0
        if k < n - 1:
            P[k, k + 1] = up
        if k > 0:
            P[k, k - 1] = down
        P[k, k] = 1 - up - down
    p = stationary_distribution(sp.csr_array(P), np.arange(n))
    ref = r ** np.arange(n)
    np.testing.assert_allclose(p, ref / ref.sum(), rtol=1e-10)


def test_stationary_vs_gth_on_stiff_chain():
    """GTH (Grassmann-Taksar-Heyman) reference, written here, on a chain whose masses span
    1e-30: the scaled sparse solve agrees componentwise."""
    n = 16
    rng = np.random.default_rng(0)
    P = np.zeros((n, n))
    for k in range(n):
        P[k, 0] = 0.9
        if k + 1 < n:
            P[k, k + 1] = 1e-2 * rng.uniform(0.5, 1)
        P[k, k] = 1 - P[k].sum()

    def gth(P):
        A = P.copy()
        m = A.shape[0]
        for k in range(m - 1, 0, -1):
            s = A[k, :k].sum()
            A[:k, k] /= s
            A[:k, :k] += np.outer(A[:k, k], A[k, :k])
        x = np.zeros(m)
        x[0] = 1.0
        for k in range(1, m):
            x[k] = x[:k] @ A[:k, k]
        return x / x.sum()

    ref = gth(P)
    assert ref.min() < 1e-28
    np.testing.assert_allclose(
        stationary_distribution(sp.csr_array(P), np.arange(n)), ref, rtol=1e-9
    )


def test_a_sticky_corner_reached_rarely_keeps_every_digit(paper_system):
    """Always transmit, but at the corner (N, N) transmit with probability 2e-6 only: the
    corner is left with probability 2e-6 * (1 - 0.4 * 0.7) and reached about once in
    (0.4 * 0.7)^-8 steps, nearly decomposable both ways. The LU lost 1.3e-10 in every
    metric. The reference solves the stationary system in 40-digit mpmath, each diagonal
    entry one minus its row's other probabilities (the float diagonal, 1 - 1.4e-6
    rounded, fixes the escape probability only to 1e-10)."""
    import mpmath as mp

    from secopt import Channel, evaluate_policy, known_model

    m = known_model(paper_system, Channel(0.6, 0.3), 8)
    pol = m.deterministic(estimation(m).reset_action)
    corner = m.layout.index(n=8, n_e=8)
    pol[corner] = [1.0 - 2e-6, 2e-6]
    ev = evaluate_policy(m, pol)
    (cls,) = ev.recurrent_classes
    P = m.policy_matrix(pol).toarray()[np.ix_(cls, cls)]
    with mp.workdps(40):
        A = mp.matrix(P.T.tolist())
        for i in range(cls.size):  # P(i, i) = 1 - the row's other entries, exactly
            A[i, i] = -mp.fsum(A[j, i] for j in range(cls.size) if j != i)
        A[0, :] = mp.matrix([[1] * cls.size])  # one balance equation -> normalisation
        rhs = mp.matrix([1] + [0] * (cls.size - 1))
        p = mp.lu_solve(A, rhs)
        for name, values in m.metrics.items():
            per_state = m.policy_average(pol, values)[cls]
            exact = mp.fsum(p[i] * mp.mpf(float(per_state[i])) for i in range(cls.size))
            assert ev.metrics[name] == pytest.approx(float(exact), rel=1e-14, abs=1e-300), name


def test_a_law_referred_to_a_light_state_is_taken_from_a_heavy_one():
    """A birth-death chain drifting up (up 0.44, down 0.09) over 1,000 states, referred to
    state 0, whose mass is (0.09/0.44)^999 ~ 1e-689 of the top's: the visits between two
    returns to 0 overflow, and the law comes from the likeliest state instead (banded
    GTH, not the dense O(n^3) elimination). Reference: detailed balance, the geometric
    law p(k) ~ (0.44/0.09)^k normalised at the top."""
    import numpy as np
    import scipy.sparse as sp

    from secopt.mdp.stationary import stationary_distribution
    from tests.textbook import birth_death

    n, up, down = 1000, 0.44, 0.09
    k = np.arange(n)
    P = sp.csr_array(birth_death(n, up, down))
    p = stationary_distribution(P, k, np.ones(n))
    r = down / up
    with np.errstate(under="ignore"):
        ref = (1 - r) * r ** (n - 1 - k) / (1 - r**n)
    big = ref > 1e-290
    np.testing.assert_allclose(p[big], ref[big], rtol=1e-12)
