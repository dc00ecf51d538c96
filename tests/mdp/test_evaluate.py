"""Stationary distributions and recurrent classes."""

import networkx as nx
import numpy as np
import scipy.sparse as sp

from secopt.mdp.evaluate import recurrent_classes, stationary_distribution


def test_stationary_matches_dense_solve():
    rng = np.random.default_rng(1)
    P = rng.random((12, 12)) * (rng.random((12, 12)) < 0.4) + np.eye(12) * 0.01
    P /= P.sum(axis=1, keepdims=True)
    cls = recurrent_classes(sp.csr_array(P))
    assert len(cls) == 1
    p = stationary_distribution(sp.csr_array(P), cls[0])
    # dense reference: left eigenvector of eigenvalue 1
    vals, vecs = np.linalg.eig(P.T)
    v = np.real(vecs[:, np.argmin(np.abs(vals - 1))])
    v = v / v.sum()
    np.testing.assert_allclose(p, v[cls[0]], rtol=1e-10, atol=1e-14)


def test_recurrent_classes_match_networkx():
    P = np.zeros((6, 6))
    P[0, 1] = P[0, 3] = 0.5
    P[1, 2] = 1
    P[2, 1] = 1
    P[3, 4] = 1
    P[4, 3] = 0.5
    P[4, 4] = 0.5
    P[5, 0] = 1
    ours = sorted(sorted(c.tolist()) for c in recurrent_classes(sp.csr_array(P)))
    G = nx.from_numpy_array(P, create_using=nx.DiGraph)
    ref = sorted(sorted(c) for c in nx.attracting_components(G))
    assert ours == ref == [[1, 2], [3, 4]]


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
    ref /= ref.sum()
    np.testing.assert_allclose(p, ref, rtol=1e-10)


def test_chain_structure_networkx(paper_system, paper_channel):
    from secopt import known_model
    from secopt.mdp.evaluate import chain_structure

    m = known_model(paper_system, paper_channel, 6)
    # always transmit: one aperiodic class containing (0, 0) (self-loop w.p. lam lam_e)
    st = chain_structure(m, np.ones(m.n_states))
    assert st["recurrent_classes"] == 1 and st["periods"] == [1]
    # never transmit: (0,0) -> (1,1) -> ... -> (6,6) absorbing; 6 transient states
    st = chain_structure(m, np.zeros(m.n_states))
    assert st == {
        "reachable": 7,
        "recurrent_classes": 1,
        "class_sizes": [1],
        "periods": [1],
        "transient": 6,
    }


def test_period_of_cycle():
    import networkx as nx

    from secopt.mdp.evaluate import _period

    assert _period(nx.cycle_graph(4, create_using=nx.DiGraph)) == 4
