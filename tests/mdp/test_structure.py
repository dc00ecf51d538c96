"""Chain structure (scipy.sparse.csgraph), against networkx as an independent reference."""

import math

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, known_model
from secopt.mdp.structure import ChainStructure, _period, chain_structure


def test_chain_structure(paper_system, channel):
    m = known_model(paper_system, channel, 6)
    # always transmit: one aperiodic class containing (0, 0) (self-loop w.p. lam lam_e)
    st = chain_structure(m, np.ones(m.n_states))
    assert st.recurrent_classes == 1 and st.periods == (1,)
    # never transmit: (0,0) -> (1,1) -> ... -> (6,6) absorbing; 6 transient states
    assert chain_structure(m, np.zeros(m.n_states)) == ChainStructure(7, 1, (1,), (1,), 6)


def test_period_of_cycles():
    """A 4-cycle has period 4; a 6-cycle with a chord 0 -> 3 has cycles 6 and 4: gcd 2."""
    ring = sp.csr_array(np.roll(np.eye(4), 1, axis=1))
    assert _period(ring, np.arange(4)) == 4
    P = np.roll(np.eye(6), 1, axis=1)
    P[0] = 0.0
    P[0, [1, 3]] = 0.5
    assert _period(sp.csr_array(P), np.arange(6)) == 2


def _networkx(model, policy) -> ChainStructure:
    """The same structure by networkx (attracting components, gcd of level differences)."""
    G = nx.from_scipy_sparse_array(model.policy_matrix(policy), create_using=nx.DiGraph)
    reach = nx.descendants(G, model.start) | {model.start}
    H = G.subgraph(reach)
    classes = [sorted(c) for c in nx.attracting_components(H)]
    periods = []
    for c in classes:
        K = H.subgraph(c)
        level = nx.single_source_shortest_path_length(K, c[0])
        g = 0
        for u, v in K.edges:
            g = math.gcd(g, level[u] + 1 - level[v])
        periods.append(abs(g) or 1)
    order = np.argsort([min(c) for c in classes])
    sizes = tuple(len(classes[i]) for i in order)
    return ChainStructure(
        len(reach), len(classes), sizes, tuple(periods[i] for i in order), len(reach) - sum(sizes)
    )


@pytest.mark.parametrize("seed", range(6))
def test_random_sparse_chains_agree_with_networkx(seed):
    """Random sparse 40-state models with two actions and a random deterministic policy:
    multichain, periodic and transient structures appear; both computations agree."""
    rng = np.random.default_rng(seed)
    S = 40
    P = np.zeros((2, S, S))
    for a in range(2):
        for s in range(S):
            targets = rng.choice(S, size=rng.integers(1, 3), replace=False)
            P[a, s, targets] = 1.0 / targets.size
    m = MDP.from_arrays(P, {"c": np.zeros((S, 2))})
    policy = m.deterministic(rng.integers(0, 2, size=S))
    got = chain_structure(m, policy)
    want = _networkx(m, policy)
    assert got.reachable == want.reachable and got.transient == want.transient
    assert got.recurrent_classes == want.recurrent_classes
    got_classes = sorted(zip(got.class_sizes, got.periods, strict=True))
    assert got_classes == sorted(zip(want.class_sizes, want.periods, strict=True))
