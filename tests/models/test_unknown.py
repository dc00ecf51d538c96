"""Unknown-eavesdropper belief MDP (Sections IV, V-B; Remark 4.1, belief_discret_remark)."""

import itertools

import networkx as nx
import numpy as np
import pytest

from secopt import (
    Channel,
    InputError,
    Objective,
    evaluate_policy,
    known_model,
    solve_lp,
    solve_pi,
    solve_rvi,
    unknown_model,
)
from secopt.models.extension import estimation
from secopt.models.unknown import belief_set


def _phi(p, nu, lam_e):
    """Phi^N of remark belief_discret_remark, written out independently."""
    N = p.size - 1
    q = np.zeros_like(p)
    q[1:N] = p[0 : N - 1]
    q[N] = p[N - 1] + p[N]
    if nu:
        q = (1 - lam_e) * q
        q[0] += lam_e
    return q


@pytest.mark.parametrize("N", [1, 2, 3, 5, 8])
def test_reachable_beliefs_by_independent_bfs(N):
    """BFS from e_0 with the remark's Phi^N on float vectors (dedupe by rounding) finds
    2^(N+1) - 1 beliefs (the paper's count), the same set secopt enumerates by history."""
    lam_e = 0.6
    start = np.eye(N + 1)[0]
    seen = {tuple(np.round(start, 12))}
    frontier, G = [start], nx.DiGraph()
    while frontier:
        nxt = []
        for p in frontier:
            for nu in (0, 1):
                q = _phi(p, nu, lam_e)
                key = tuple(np.round(q, 12))
                G.add_edge(tuple(np.round(p, 12)), key)
                if key not in seen:
                    seen.add(key)
                    nxt.append(q)
        frontier = nxt
    assert len(seen) == 2 ** (N + 1) - 1
    assert len(nx.descendants(G, tuple(np.round(start, 12)))) + 1 == len(seen)
    bs = belief_set(N, lam_e)
    ours = {tuple(np.round(v, 12)) for v in bs.vectors}
    assert ours == seen
    np.testing.assert_allclose(bs.vectors.sum(axis=1), 1.0, atol=1e-15)
    for nu in (0, 1):  # next[] is Phi^N
        for b in range(bs.vectors.shape[0]):
            np.testing.assert_allclose(
                bs.vectors[bs.next[b, nu]], _phi(bs.vectors[b], nu, lam_e), atol=1e-15
            )


def test_state_count_and_layout(paper_system, channel):
    m = unknown_model(paper_system, channel, 10)
    assert m.n_states == 22_517 == 11 * (2**11 - 1)
    assert m.layout.names == ("n", "belief") and m.layout.shape == (11, 2047)
    bs = estimation(m).params.beliefs
    s = m.layout.index(n=1, belief=1177)
    assert m.layout.label(s) == f"(n, belief) = (1, 1177 [history {bs.history(1177)}])"


def test_too_large_truncation_names_the_size(paper_system, channel):
    predicted = f"(17+1)(2^(17+1)-1) = {18 * (2**18 - 1):,} states"
    with pytest.raises(InputError) as exc:
        unknown_model(paper_system, channel, 17)
    assert predicted in str(exc.value) and "model.truncation" in str(exc.value)


def _brute_force_n1(system, lam, lam_e, weights):
    """N = 1 by hand: beliefs e0 = [1, 0] (start), b0 = [0, 1], b1 = [lam_e, 1 - lam_e];
    Phi(., 0) = b0 and Phi(., 1) = b1 from every belief. States (n, b), n in {0, 1}; every
    deterministic policy (2^6) is evaluated on a dense chain from (0, e0)."""
    X0 = system.P_bar
    X1 = system.A @ X0 @ system.A.T + system.Q
    tr = [np.trace(X0), np.trace(X1)]
    hg = [0.0, 0.5 * (np.linalg.slogdet(X1)[1] - np.linalg.slogdet(X0)[1])]
    beliefs = [np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([lam_e, 1 - lam_e])]
    idx = lambda n, b: 3 * n + b  # noqa: E731
    P = np.zeros((2, 6, 6))
    cost = np.zeros((2, 6))
    for n in (0, 1):
        for b, pb in enumerate(beliefs):
            s = idx(n, b)
            P[0, s, idx(1, 1)] = 1
            P[1, s, idx(0, 2)] += lam
            P[1, s, idx(1, 2)] += 1 - lam
            for nu in (0, 1):
                m = {
                    "estimation_error": nu * lam * tr[0] + (1 - nu * lam) * tr[1],
                    "eavesdropper_error": nu * lam_e * tr[0]
                    + (1 - nu * lam_e) * tr[1],  # f^{min(i+1,1)} = f^1
                    "information": nu * lam_e * hg[1] * pb.sum(),
                    "transmission_rate": nu,
                }
                cost[nu, s] = sum(w * m[k] for k, w in weights.items())
    best = np.inf
    for acts in itertools.product((0, 1), repeat=6):
        a = np.array(acts)
        M = (np.eye(6) + P[a, np.arange(6)]) / 2
        for _ in range(30):
            M = M @ M
            M /= M.sum(axis=1, keepdims=True)
        best = min(best, float(M[0] @ cost[a, np.arange(6)]))
    return best


@pytest.mark.parametrize(
    "weights",
    [
        {"estimation_error": 0.05, "information": 0.95},
        {"estimation_error": 0.5, "eavesdropper_error": -0.5},
        {"estimation_error": 1.0, "transmission_rate": 4.0},
    ],
)
def test_brute_force_n1(paper_system, weights):
    m = unknown_model(paper_system, Channel(0.6, 0.35), 1)
    bf = _brute_force_n1(paper_system, 0.6, 0.35, weights)
    for solver in (solve_lp, solve_rvi, solve_pi):
        assert solver(m, Objective(weights)).truncated.objective == pytest.approx(bf, rel=1e-11), (
            solver.__name__
        )


def test_always_transmit_is_pattern_independent(paper_system, channel):
    """Under always-transmit the schedule ignores P_e, so both models give the same metrics."""
    mu = unknown_model(paper_system, channel, 12)
    mk = known_model(paper_system, channel, 12)
    eu = evaluate_policy(mu, np.ones(mu.n_states)).metrics
    ek = evaluate_policy(mk, np.ones(mk.n_states)).metrics
    for k in eu:
        assert eu[k] == pytest.approx(ek[k], rel=1e-12)
