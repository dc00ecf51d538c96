"""Stationary laws of closed classes (secopt.mdp.stationary) against dense, closed-form
and GTH references."""

import numpy as np
import scipy.sparse as sp

from secopt.mdp.evaluate import recurrent_classes
from secopt.mdp.stationary import stationary_distribution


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
