"""Policy iteration against RVI (an independent algorithm)."""

import numpy as np
import pytest

from secopt import MDP, InputError, Objective, SolverError, known_model, solve, solve_pi, solve_rvi
from tests.solvers.average.test_lp import OBJECTIVES


def test_pi_matches_rvi_everywhere(paper_system, channel):
    m = known_model(paper_system, channel, 40)
    for obj in OBJECTIVES:
        pi, rvi = solve_pi(m, obj), solve_rvi(m, obj)
        assert pi.truncated.objective == pytest.approx(rvi.truncated.objective, rel=1e-12)


def test_initial_policy_and_budget(paper_system, channel):
    m = known_model(paper_system, channel, 20)
    obj = Objective.information_tradeoff(0.05)
    waits = m.deterministic(np.zeros(m.n_states, dtype=int))
    waits[m.layout.index(n=20, n_e=20)] = [0.0, 1.0]
    a = solve_pi(m, obj, initial=waits)
    assert a.truncated.objective == pytest.approx(solve_pi(m, obj).truncated.objective, rel=1e-12)
    with pytest.raises(SolverError, match="did not terminate"):
        solve_pi(m, obj, initial=waits, max_iter=1)
    with pytest.raises(InputError, match="initial must have shape"):
        solve_pi(m, obj, initial=np.ones(3))


def test_is_optimal_against_every_deterministic_policy():
    """On random 4-state, 2-action models with full-support rows (unichain), every
    deterministic policy's gain is computed here from its stationary law (numpy's
    eigenvector); a policy is_optimal certifies has the least gain, the least-gain
    policies PI finds are certified, and a policy with a larger gain never is."""
    import itertools

    from secopt import MDP
    from secopt.solvers.average.pi import is_optimal

    rng = np.random.default_rng(7)
    for _ in range(20):
        P = rng.dirichlet(np.ones(4), size=(2, 4))
        cost = rng.uniform(0, 1, (4, 2))
        m = MDP.from_arrays(P, {"cost": cost})
        obj = Objective({"cost": 1.0})
        gains = {}
        for acts in itertools.product(range(2), repeat=4):
            Pp = np.array([P[a, s] for s, a in enumerate(acts)])
            w, v = np.linalg.eig(Pp.T)
            law = np.real(v[:, np.argmin(abs(w - 1))])
            law /= law.sum()
            gains[acts] = float(law @ cost[np.arange(4), acts])
        best = min(gains.values())
        for acts, g in gains.items():
            certified = is_optimal(m, m.deterministic(np.array(acts)), obj)
            if certified:
                assert g == pytest.approx(best, rel=1e-12, abs=1e-14)
            if g > best + 1e-9:
                assert not certified
        assert is_optimal(m, solve_pi(m, obj).policy, obj)


def test_the_convergence_note_comes_from_the_certificate(paper_system, paper_channel):
    """The paper's N = 10 optimum (boundary mass 2e-4), extended to N = 20, satisfies the
    optimality equations there (checked here by is_optimal), so the note reports the same
    untruncated objective, a change of exactly 0; RVI solved at N = 20 agrees."""
    from secopt.solvers.average.pi import is_optimal

    obj = Objective.information_tradeoff(0.7)
    res = solve_rvi(known_model(paper_system, paper_channel, 10), obj)
    big = known_model(paper_system, paper_channel, 20)
    lay = big.layout
    small = np.ravel_multi_index(
        (np.minimum(lay.coordinate("n"), 10), np.minimum(lay.coordinate("n_e"), 10)), (11, 11)
    )
    assert is_optimal(big, res.policy[small], obj)
    (note,) = [n for n in res.notes if "boundary mass" in n]
    assert "a change of 0)" in note
    assert solve_rvi(big, obj).objective == pytest.approx(res.objective, rel=1e-12)


@pytest.mark.parametrize("B", [50, 100])
def test_the_service_rate_queue_terminates_at_every_weight(B):
    """Issue 37: from the greedy start "never serve", Howard's steps pass through policies
    whose biases reach 1e18 (a queue that leaves its low states once in 4.9^B steps); an
    LU's bias was off by its own size and PI never ended. References, at each weight where
    PI used to loop: Odoni's bracket of the returned policy by dense algebra (its exact
    gain, and a lower bound on the optimum to 1e-9) and, loosely, HiGHS's LP value."""
    from tests.textbook import average_bracket, highs_average, rate_queue

    for w in (13.0, 18.0, 22.0, 28.0, 31.0, 37.0):
        m = rate_queue(B, w)
        obj = Objective({"cost": 1.0})
        res = solve_pi(m, obj)
        lower, gain = average_bracket(m, m.cost(obj), res.policy.argmax(axis=1))
        assert res.objective == pytest.approx(gain, rel=1e-12), w
        assert gain - lower <= 1e-9 * max(1.0, abs(gain)), w
        assert highs_average(m, m.cost(obj)) == pytest.approx(gain, rel=1e-6), w


@pytest.mark.parametrize("method", ["pi", "lp", "all"])
def test_a_gain_tie_within_tolerance_does_not_cycle(method):
    """Found by the conformance property: states 0 (cost 0) and 2 (cost 1) absorb; state 1
    may stay at cost 1, or at cost 0 leave for 0 w.p. 1e-6 and for 2 w.p. 1/4 (action 1),
    or leave for 2 w.p. 1e-6 (action 2). Action 1 absorbs in 0 with probability
    1e-6 / (1e-6 + 1/4), so its gain at state 1 is 0.25 / 0.250001, the least; action 2's
    P g exceeds that gain by only 4e-12 (inside GAIN_RTOL), but adopting it raises the gain
    to 1. Policy iteration used to cycle between the two."""
    P = [
        np.eye(3),
        [[1.0, 0, 0], [1e-6, 0.749999, 0.25], [0, 0, 1.0]],
        [[1.0, 0, 0], [0, 0.999999, 1e-6], [0, 0, 1.0]],
    ]
    m = MDP.from_arrays(P, {"cost": [[0, 0, 0], [1, 0, 0], [1, 1, 1]]}, start=1)
    r = solve(m, Objective({"cost": 1.0}), method=method)
    assert r.sigma[1] == 1
    assert r.objective == pytest.approx(0.25 / 0.250001, rel=1e-13)


def test_a_second_gain_tie_found_by_the_property_matches_brute_force():
    """A 22-state chain found by the conformance property (states 19 and 20 leave each
    other with probabilities 1e-4 and 1e-5). Reference: each of the four deterministic
    choices at states 19 and 20, its gain ``lim P^n c`` by 40 squarings of the policy's
    matrix; the optimal gain is their least in every state (a deterministic stationary
    policy attains it in all states at once, Puterman Theorem 9.1.8)."""
    S = 22
    P0, P1 = np.eye(S), np.eye(S)
    P0[19] = 0.0
    P0[19, [18, 19, 20]] = [1e-4, 0.6249, 0.375]
    P0[20] = 0.0
    P0[20, [19, 20, 21]] = [1e-5, 0.62499, 0.375]
    P1[20] = 0.0
    P1[20, [20, 21]] = [0.875, 0.125]
    C = np.zeros((S, 2))
    C[19], C[21] = [2.0, 1.0], [1.0, 1.0]
    best = np.full(S, np.inf)
    for a19 in (0, 1):
        for a20 in (0, 1):
            act = np.zeros(S, dtype=int)
            act[19], act[20] = a19, a20
            Ppi = np.array([(P0, P1)[act[s]][s] for s in range(S)])
            limit = Ppi
            for _ in range(40):
                limit = limit @ limit
            best = np.minimum(best, limit @ C[np.arange(S), act])
    m = MDP.from_arrays([P0, P1], {"cost": C})
    for method in ("pi", "lp"):
        r = solve(m, Objective({"cost": 1.0}), method=method)
        np.testing.assert_allclose(r.gain, best, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("method", [None, "pi", "lp", "rvi"])
def test_a_cheap_class_reached_through_a_rare_exit_is_found(method):
    """Found by the conformance property (reduced to two states). State 1 absorbs at
    cost 0. State 0 may stay at cost 1e-4 (action 0), or pay 75 and leave for state 1
    with probability 1e-6 (action 1). By hand: action 1 reaches state 1 with
    probability one, so its gain from state 0 is 0, the optimum; action 0's is 1e-4.
    From action 0, action 1's P g is 1e-4 (1 - 1e-6): better by 1e-10, a millionth of the
    gain, which a gain test relative to max(1, |g|) (1e-9) did not see."""
    P = [np.eye(2), [[1.0 - 1e-6, 1e-6], [0.0, 1.0]]]
    m = MDP.from_arrays(P, {"cost": [[1e-4, 75.0], [0.0, 0.0]]})
    r = solve(m, Objective({"cost": 1.0}), method=method)
    assert r.objective == 0.0 and r.sigma[0] == 1
