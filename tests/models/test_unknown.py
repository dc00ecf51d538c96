"""Unknown-eavesdropper belief MDP (Sections IV, V-B; remark belief_discret_remark)."""

import itertools
import warnings

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt import (
    Channel,
    Constraint,
    InputError,
    Objective,
    TruncationWarning,
    known_model,
    solve_rvi,
)
from secopt.mdp.evaluate import evaluate_policy
from secopt.solvers.lp import solve_lp
from secopt.solvers.pi import solve_pi
from secopt.problem import Problem, crosscheck
from secopt.analysis.structure import check_thresholds
from secopt.models.unknown import belief_set, unknown_model
from tests.helpers import random_problem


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


def test_state_count_n10(paper_system, paper_channel):
    assert unknown_model(paper_system, paper_channel, 10).n_states == 22_517


def test_too_large_truncation_names_the_size(paper_system, paper_channel):
    predicted = f"(17+1)(2^(17+1)-1) = {18 * (2**18 - 1):,} states"
    with pytest.raises(InputError) as exc:
        unknown_model(paper_system, paper_channel, 17)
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
    m = unknown_model(paper_system, Channel(0.6, 0.6), 1)
    bf = _brute_force_n1(paper_system, 0.6, 0.6, weights)
    for solver in (solve_lp, solve_rvi, solve_pi):
        assert solver(m, Objective(weights)).objective == pytest.approx(bf, rel=1e-11), (
            solver.__name__
        )


@pytest.mark.parametrize("beta", [0.01, 0.05, 0.3])
def test_lp_matches_rvi_n10(paper_system, paper_channel, beta):
    m = unknown_model(paper_system, paper_channel, 10)
    obj = Objective.information_tradeoff(beta)
    lp, rvi = solve_lp(m, obj), solve_rvi(m, obj)
    cc = crosscheck(lp, rvi)
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8
    assert lp.solver_stats["status"] == "optimal"
    # single recurrent class under the returned policy (networkx, independently)
    Ppi = m.policy_matrix(lp.policy)
    G = nx.from_scipy_sparse_array(Ppi, create_using=nx.DiGraph)
    reach = nx.descendants(G, m.start) | {m.start}
    classes = [c for c in nx.attracting_components(G.subgraph(reach))]
    assert len(classes) == 1
    # threshold in n for every visited belief
    B = m.info["beliefs"].vectors.shape[0]
    rep = check_thresholds(lp.policy[:, 1].reshape(11, B), (lp.distribution > 0).reshape(11, B))
    assert not rep.violations_n


@pytest.mark.parametrize("N", [3, 6, 10])
@pytest.mark.parametrize(
    "obj",
    [Objective.information_tradeoff(b) for b in (0.01, 0.05, 0.2, 0.7)]
    + [Objective({"estimation_error": 1.0, "transmission_rate": 3.0})],
)
def test_unknown_never_better_than_known(paper_system, paper_channel, N, obj):
    u = solve_rvi(unknown_model(paper_system, paper_channel, N), obj).objective
    k = solve_rvi(known_model(paper_system, paper_channel, N), obj).objective
    assert u >= k - 1e-12 * max(1.0, abs(k))


def test_unknown_strictly_worse_somewhere(paper_system, paper_channel):
    """Otherwise the comparison above could not fail."""
    obj = Objective.information_tradeoff(0.05)
    u = solve_rvi(unknown_model(paper_system, paper_channel, 10), obj).objective
    k = solve_rvi(known_model(paper_system, paper_channel, 10), obj).objective
    assert u > k + 1e-6


def test_always_transmit_is_pattern_independent(paper_system, paper_channel):
    """Under always-transmit the schedule ignores P_e, so both models give the same metrics."""
    mu = unknown_model(paper_system, paper_channel, 12)
    mk = known_model(paper_system, paper_channel, 12)
    eu = evaluate_policy(mu, np.ones(mu.n_states)).metrics
    ek = evaluate_policy(mk, np.ones(mk.n_states)).metrics
    for k in eu:
        assert eu[k] == pytest.approx(ek[k], rel=1e-12)


def test_constraints_on_unknown_model(paper_system, paper_channel):
    p = Problem(
        paper_system,
        paper_channel,
        Objective({"information": 1.0}),
        constraints=(Constraint("estimation_error", at_most=6.0),),
        eavesdropper="unknown",
        truncation=8,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
        known = p.replace(eavesdropper="known").solve()
    assert r.status == "optimal" and r.randomized_states <= 1
    assert r.metrics["estimation_error"] == pytest.approx(6.0, abs=1e-9)
    assert r.extra["duality"]["gap"] < 1e-7
    assert r.objective >= known.objective - 1e-9


def test_unbounded_cases_with_unknown_eavesdropper(paper_system, paper_channel):
    """Theorem infinite_horizon_unbounded_thm's policy needs no knowledge of P_e, so the
    unknown pattern is unbounded too; showing it must not build a 2N belief model."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = Problem(
            paper_system,
            paper_channel,
            Objective.trace_tradeoff(0.7),
            eavesdropper="unknown",
            truncation=10,
        ).solve()
        assert (
            r.status == "unbounded"
            and r.extra["truncated_objective_2N"] < r.extra["truncated_objective"]
        )
        r = Problem(
            paper_system,
            paper_channel,
            Objective({"eavesdropper_error": -1.0}),
            constraints=(Constraint("estimation_error", at_most=8.0),),
            eavesdropper="unknown",
            truncation=10,
        ).solve()
        assert r.status == "unbounded"
        w = r.extra["witness"]
        assert w["threshold"] == 2 and w["eavesdropper_error_2N"] > 5 * w["eavesdropper_error_N"]


def test_lp_crossover_start_is_unichain():
    """Random problem from a sweep (rho(A) = 0.99, lambda = 0.3, N = 8): the LP's greedy
    completion of massless states waited into a closed set of its own, and the crossover
    refused the multichain start. Completing them by transmitting instead, the LP and RVI
    (independent) agree."""
    m, obj = random_problem(2045921456)
    um = unknown_model(m.info["system"], m.info["channel"], 8)
    cc = crosscheck(solve_lp(um, obj), solve_rvi(um, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), N=st.sampled_from([4, 6, 8]))
def test_unknown_lp_equals_rvi_on_random_problems(seed, N):
    """Property: on the belief MDP of random bounded problems the LP and RVI agree."""
    prob = random_problem(seed)
    if prob is None:
        return
    m, obj = prob
    um = unknown_model(m.info["system"], m.info["channel"], N)
    cc = crosscheck(solve_lp(um, obj), solve_rvi(um, obj))
    assert cc["policy_mismatches"] == 0 and cc["relative_difference"] <= 1e-8
