"""The expected total until a target (``until=``), against brute force and closed forms.

References built here: every deterministic stationary policy of a small model enumerated
(its properness read on its graph by transitive closure, its totals by numpy's dense
solve), which gives the optimum over proper policies in every state (Bertsekas and
Tsitsiklis 1991: a deterministic stationary policy attains it) and Storm's infinities
(no proper policy: a minimum is infinite; some improper one: a maximum is); the gambler's
ruin duration :math:`i(N-i)`; and, for budgets, the LP over mixtures of the enumerated
policies' (objective, budget) points at the start, a different LP from secopt's visits LP.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from scipy.optimize import linprog

from secopt import MDP, Constraint, Objective, solve
from secopt.base.errors import InputError

METHODS = ("pi", "vi", "lp", "all")


def _closure(adj: np.ndarray) -> np.ndarray:
    """Reflexive transitive closure of a boolean adjacency matrix (Warshall)."""
    reach = adj | np.eye(adj.shape[0], dtype=bool)
    for k in range(adj.shape[0]):
        reach |= reach[:, [k]] & reach[[k], :]
    return reach


def brute_force(P, cost, target):
    """Per state: the min and max total until ``target`` over deterministic stationary
    policies with Storm's infinities (module docstring). ``P[a]`` is (S, S), ``cost`` is
    (S, A); every action is admissible."""
    A, S = len(P), P[0].shape[0]
    free = np.flatnonzero(~target)
    lo, hi = np.full(S, np.inf), np.full(S, -np.inf)
    lo[target] = hi[target] = 0.0
    for choice in itertools.product(range(A), repeat=free.size):
        act = np.zeros(S, dtype=int)
        act[free] = choice
        Ppi = np.array([P[act[s]][s] for s in range(S)])
        reach = _closure(Ppi > 0)
        hits = reach[:, target].any(axis=1)
        proper = ~target & np.array([hits[reach[s]].all() for s in range(S)])
        K = np.flatnonzero(proper)
        v = np.zeros(S)
        if K.size:
            c = cost[np.arange(S), act]
            v[K] = np.linalg.solve(np.eye(K.size) - Ppi[np.ix_(K, K)], c[K])
        v[~target & ~proper] = np.inf  # a path that misses the target counts +inf
        lo = np.minimum(lo, v)
        hi = np.maximum(hi, v)
    return lo, hi


def random_model(seed: int, S: int = 5, A: int = 2, traps: bool = True):
    rng = np.random.default_rng(seed)
    P = []
    for _ in range(A):
        M = rng.random((S, S)) * (rng.random((S, S)) < 0.45)
        M[np.arange(S), rng.integers(0, S, S)] += 0.1
        P.append(M / M.sum(axis=1, keepdims=True))
    target = np.zeros(S, dtype=bool)
    target[S - 1] = True
    if traps:  # state 0 may loop for ever at no cost under action 0
        P[0][0] = np.eye(S)[0]
    cost = rng.random((S, A)) * 3.0
    cost[0, 0] = 0.0
    return P, cost, target


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("method", METHODS)
def test_minimum_and_maximum_match_the_enumerated_policies(seed, method):
    P, cost, target = random_model(seed)
    lo, hi = brute_force(P, cost, target)
    m = MDP.from_arrays(P, {"c": cost}, labels={"goal": target})
    for sense, ref in (("min", lo), ("max", hi)):
        r = solve(m, Objective({"c": 1.0}, sense=sense), until="goal", method=method)
        assert np.array_equal(np.isinf(r.values), np.isinf(ref)), (sense, r.values, ref)
        fin = np.isfinite(ref)
        np.testing.assert_allclose(r.values[fin], ref[fin], rtol=1e-9, atol=1e-12)
        assert r.objective == pytest.approx(ref[0], rel=1e-9) or r.objective == ref[0]
        assert np.isinf(ref[0]) == (r.status != "optimal")
        assert r.sense == sense
        np.testing.assert_array_equal(r.infinite_states, np.flatnonzero(np.isinf(ref)))


def test_the_policy_returned_has_the_values_reported():
    """Re-evaluate the returned deterministic policy by numpy on its proper states."""
    P, cost, target = random_model(3, S=6, traps=False)
    m = MDP.from_arrays(P, {"c": cost}, labels={"goal": target})
    r = solve(m, Objective({"c": 1.0}), until="goal")
    act = r.sigma
    K = np.flatnonzero(~target)
    Ppi = np.array([P[act[s]][s] for s in range(6)])
    v = np.linalg.solve(np.eye(K.size) - Ppi[np.ix_(K, K)], cost[K, act[K]])
    np.testing.assert_allclose(r.values[K], v, rtol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_gamblers_ruin_duration_is_i_times_n_minus_i(method):
    """A fair walk on 0..N absorbed at 0 and N lasts i(N - i) steps from i (Feller 1968,
    XIV.3)."""
    N = 12
    P = np.zeros((N + 1, N + 1))
    P[0, 0] = P[N, N] = 1.0
    for i in range(1, N):
        P[i, i - 1] = P[i, i + 1] = 0.5
    m = MDP.from_arrays([P], {"steps": np.ones((N + 1, 1))}, start=5, labels={"ends": [0, N]})
    r = solve(m, Objective({"steps": 1.0}), until="ends", method=method)
    i = np.arange(N + 1)
    np.testing.assert_allclose(r.values, i * (N - i), rtol=1e-12)
    assert r.objective == pytest.approx(5 * 7, rel=1e-12)


def test_a_zero_cost_loop_is_not_an_answer():
    """Looping at cost 0 for ever never reaches the target, so the minimum is the proper
    route: 1 + 2 = 3 (value iteration from below would stop at 0)."""
    keep, go = np.eye(3), np.array([[0, 1, 0], [0, 0, 1], [0, 0, 1.0]])
    m = MDP.from_arrays([keep, go], {"c": [[0, 1], [0, 2], [0, 0]]}, labels={"goal": [2]})
    for method in METHODS:
        r = solve(m, Objective({"c": 1.0}), until="goal", method=method)
        assert r.objective == 3.0 and r.sigma.tolist()[:2] == [1, 1], method


def test_an_improper_minimum_is_infinite_and_names_the_states():
    """State 1 can only loop: no policy reaches the target from it (Storm: inf)."""
    P = [np.array([[0, 0, 1.0], [0, 1, 0], [0, 0, 1]])]
    m = MDP.from_arrays(P, {"c": np.ones((3, 1))}, start=1, labels={"goal": [2]})
    r = solve(m, Objective({"c": 1.0}), until="goal")
    assert r.status == "diverges" and r.objective == np.inf
    assert r.infinite_states.tolist() == [1] and r.values.tolist() == [1.0, np.inf, 0.0]
    assert "state 1" in r.notes[0]
    assert json.loads(r.to_json())["objective"] == "inf"
    assert r.to_dict()["criterion"] == "total" and r.to_dict()["infinite_states"] == [1]


@pytest.mark.parametrize("budget", [3.5, 4.0, 5.0])
def test_a_budget_matches_the_lp_over_mixtures_of_deterministic_policies(budget):
    """Min time s.t. energy <= budget from state 0; reference: the mixture LP over every
    deterministic proper policy's (time, energy) at the start."""
    fast = np.array([[0, 0.1, 0, 0.9], [0.2, 0, 0, 0.8], [0, 0, 0.4, 0.6], [0, 0, 0, 1]])
    slow = np.array([[0, 0.5, 0.5, 0], [0, 0, 1.0, 0], [0, 0, 0.4, 0.6], [0, 0, 0, 1]])
    time = np.array([[1, 3], [1, 3], [1, 1], [0, 0.0]])
    energy = np.array([[5, 1], [5, 1], [1, 1], [0, 0.0]])
    target = np.array([False, False, False, True])
    points = []
    for a0, a1 in itertools.product(range(2), repeat=2):
        act = np.array([a0, a1, 0, 0])
        Ppi = np.array([(fast, slow)[act[s]][s] for s in range(4)])[:3, :3]
        t = np.linalg.solve(np.eye(3) - Ppi, time[np.arange(3), act[:3]])[0]
        e = np.linalg.solve(np.eye(3) - Ppi, energy[np.arange(3), act[:3]])[0]
        points.append((t, e))
    t, e = np.array(points).T
    mix = linprog(t, A_ub=[e], b_ub=[budget], A_eq=[np.ones(4)], b_eq=[1.0])
    m = MDP.from_arrays([fast, slow], {"time": time, "energy": energy}, labels={"goal": target})
    r = solve(m, Objective({"time": 1.0}), [Constraint("energy", at_most=budget)], until="goal")
    assert r.objective == pytest.approx(mix.fun, rel=1e-9)
    assert r.metrics["energy"] <= budget * (1 + 1e-12)
    assert r.certificate.gap < 1e-9
    assert budget < e[np.argmin(t)] and r.bounds[0].active  # it binds below 5.61
    assert r.randomized_states == 1  # one budget: a basic optimum mixes in one state


def test_a_negative_cycle_is_refused():
    stay, go = np.eye(2), np.array([[0, 1.0], [0, 1]])
    m = MDP.from_arrays([stay, go], {"c": [[-1, 0], [0, 0]]}, labels={"goal": [1]})
    for method in ("pi", "lp"):
        with pytest.raises(InputError, match="unbounded below"):
            solve(m, Objective({"c": 1.0}), until="goal", method=method)


def test_bad_targets_are_refused_naming_the_argument():
    m = MDP.from_arrays([np.eye(2)], {"c": np.ones((2, 1))}, labels={"goal": [1]})
    o = Objective({"c": 1.0})
    with pytest.raises(InputError, match=r"until must be a label of the model \('goal'\)"):
        solve(m, o, until="gaol")
    with pytest.raises(InputError, match="at least one state"):
        solve(m, o, until=[])
    with pytest.raises(InputError, match="until must hold indices in 0..1"):
        solve(m, o, until=[5])
    with pytest.raises(InputError, match="give one of discount, horizon and until"):
        solve(m, o, until="goal", discount=0.9)
    with pytest.raises(InputError, match="method must be one of 'pi', 'vi', 'lp', 'all'"):
        solve(m, o, until="goal", method="rvi")


def test_budgets_with_a_start_that_may_miss_the_target_are_refused():
    m = MDP.from_arrays([np.eye(2)], {"c": np.ones((2, 1))}, labels={"goal": [1]})
    with pytest.raises(InputError, match="the target may be missed"):
        solve(m, Objective({"c": 1.0}), [Constraint("c", at_most=1)], until="goal")
