"""Policy iteration against RVI (an independent algorithm)."""

import numpy as np
import pytest

from secopt import InputError, Objective, SolverError, known_model, solve_pi, solve_rvi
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
