"""The one door on models that used to be refused or answered wrong (issue 37's small
models): repeated budgets, a start that splits, two traps, a nearly decomposable chain.

Every reference is independent of secopt: brute force over the deterministic policies
(:func:`tests.textbook.brute_force_average`), HiGHS on the same occupation LP, exact
rationals, or a hand derivation in the docstring.
"""

from fractions import Fraction

import numpy as np
import pytest

import secopt
from secopt import MDP, Constraint, Objective
from secopt.io.formulation import load
from tests.helpers import highs_occupation_lp
from tests.textbook import brute_force_average, two_traps

FORMULATIONS = __import__("pathlib").Path(__file__).parents[2] / "formulations"


def _random_user_model(seed, S=4, A=2):
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S))
    P /= P.sum(axis=2, keepdims=True)
    return P, rng.random((S, A)), rng.random((S, A))


def test_a_budget_given_twice_changes_nothing_on_the_paper_model():
    """The paper's rate-limited design with its ``estimation_error at_most 6`` budget once
    and twice: the same status, objective and policy (the duplicate used to break the
    duality certificate: "gap 0.021")."""
    problem = load(FORMULATIONS / "design-min-information-error-budget.toml")
    problem = problem.replace(truncation=12)
    once = problem.solve()
    twice = problem.replace(constraints=problem.constraints * 2).solve()
    assert twice.status == once.status
    assert twice.objective == pytest.approx(once.objective, rel=1e-12)
    np.testing.assert_allclose(twice.policy, once.policy, atol=1e-9)
    assert any("merged" in n for n in twice.notes)


def test_a_budget_given_fifty_times_is_the_budget_once():
    """A 4-state user model with ``d <= b`` given 50 times (and a looser copy): the answer
    is HiGHS's optimum of the LP with the one tightest row."""
    P, c, d = _random_user_model(3)
    m = MDP.from_arrays(P, {"c": c, "d": d})
    free = secopt.solve(m, Objective({"c": 1.0}))
    least = secopt.solve(m, Objective({"d": 1.0}))
    bound = 0.5 * (free.metrics["d"] + least.objective)  # binding, and feasible
    cons = [Constraint("d", at_most=bound)] * 50 + [Constraint("d", at_most=bound + 1)]
    res = secopt.solve(m, Objective({"c": 1.0}), cons)
    ref = highs_occupation_lp(m, Objective({"c": 1.0}), [("d", "<=", bound)], tight=True)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(ref, rel=1e-9)
    assert res.metrics["d"] <= bound * (1 + 1e-12)


def test_a_start_that_splits_into_two_traps_gets_its_multichain_optimum():
    """State 0 moves to trap 1 (cost 1) or trap 2 (cost 3) with probability 1/2 each under
    either action, and its actions cost 0 or 5. The gain from 0 is (1 + 3) / 2 = 2 whatever
    is chosen (a transient state costs nothing in the long run); the LP used to crash on
    its missing reset action."""
    P = np.zeros((2, 3, 3))
    P[:, 0, 1] = P[:, 0, 2] = 0.5
    P[:, 1, 1] = P[:, 2, 2] = 1.0
    c = np.array([[0.0, 5.0], [1.0, 1.0], [3.0, 3.0]])
    m = MDP.from_arrays(P, {"cost": c})
    for method in (None, "pi", "lp"):
        res = secopt.solve(m, Objective({"cost": 1.0}), method=method)
        assert res.objective == pytest.approx(2.0, rel=1e-12), method


@pytest.mark.parametrize("method", [None, "pi", "lp"])
def test_two_traps_from_every_start(method):
    """The optimum from each start is brute force's (Cesàro gains of all policies)."""
    for start in (0, 1, 2):
        m = two_traps(start=start)
        P = np.stack([m.P[m.pair_index()[:, a]].toarray() for a in range(2)])
        C = m.metrics["cost"][m.pair_index()]
        ref, _ = brute_force_average(P, C, start=start)
        res = secopt.solve(m, Objective({"cost": 1.0}), method=method)
        assert res.objective == pytest.approx(ref, rel=1e-12), (method, start)


def _coupled_blocks(eps):
    """Two 2-state blocks {0, 1} and {2, 3}, each mixing fast inside, coupled by ``eps``
    from 1 to 2 (action 0) or by 0.5 (action 1); 3 goes back to 0 by ``eps``. The block
    {2, 3} costs 1 a step, {0, 1} nothing, so action 0 is optimal (gain about 1/2, against
    nearly 1 for action 1) and its chain mixes once in ``1/eps`` steps. The diagonal is
    one minus the off-diagonal sum, as the exact model means it."""
    P = np.zeros((2, 4, 4))
    for a in (0, 1):
        P[a, 0, 1] = 0.5
        P[a, 1, 0] = 0.5
        P[a, 2, 3] = 0.5
        P[a, 3, 2] = 0.5
        P[a, 3, 0] = eps
    P[0, 1, 2] = eps
    P[1, 1, 2] = 0.5
    P[1, 1, 0] = 0.0
    for a in (0, 1):
        for s in range(4):
            P[a, s, s] = 1.0 - (P[a, s].sum() - P[a, s, s])
    c = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    return P, c


def test_every_method_on_a_nearly_decomposable_chain_gives_the_hand_value():
    """Coupling 1e-9: RVI's span would shrink by about 1e-9 a sweep, so at its first
    stall it restarts from the bias of the policy PI completes, and Odoni's bracket then
    certifies the answer (module docstring of ``secopt.solvers.average.rvi``). The
    optimum, by hand: under action 0 the balance of state 1 is ``0.5 p0 = (0.5 + eps) p1``
    and of 3 likewise, and the flows between the blocks give ``eps p1 = eps p3``: the law
    is symmetric, the gain (the mass of {2, 3}) exactly 1/2. Action 1 in state 1 sends the
    chain to {2, 3} at once, where it stays ``1/eps`` steps: a gain near 1. (Dense least
    squares, the brute force of the other tests, is 5.7e-8 off here.) The unichain LP's
    interior point cannot see the coupling (its value is -1.5e-5); its crossed-over policy
    is the answer."""
    P, c = _coupled_blocks(1e-9)
    m = MDP.from_arrays(P, {"cost": c})
    ref = 0.5
    for method in (None, "pi", "lp", "rvi", "all"):
        got = secopt.solve(m, Objective({"cost": 1.0}), method=method)
        assert got.objective == pytest.approx(ref, rel=1e-12), method
        np.testing.assert_array_equal(got.policy.argmax(axis=1), [0, 0, 0, 0])
    rvi = secopt.solve(m, Objective({"cost": 1.0}), method="rvi")
    low, high = rvi.solver.stats["gain_bracket"]
    assert low <= ref <= high and high - low <= 1e-9


def test_all_cross_checks_lp_and_pi_where_the_gain_depends_on_the_start():
    """Two traps of costs 1 and 3 reached from a start whose actions both split 1/2-1/2:
    the optimal gain is 1 in one trap and 3 in the other, not constant, so RVI refuses
    naming both gains, and ``all`` cross-checks LP and PI, saying why; the gain from the
    start is (1 + 3) / 2 = 2 by hand."""
    P = np.zeros((2, 3, 3))
    P[:, 0, 1] = P[:, 0, 2] = 0.5
    P[:, 1, 1] = P[:, 2, 2] = 1.0
    m = MDP.from_arrays(P, {"cost": np.array([[0.0, 5.0], [1.0, 1.0], [3.0, 3.0]])})
    with pytest.raises(secopt.SolverError, match="constant optimal gain.*'pi'"):
        secopt.solve(m, Objective({"cost": 1.0}), method="rvi")
    res = secopt.solve(m, Objective({"cost": 1.0}), method="all")
    assert res.objective == pytest.approx(2.0, rel=1e-12)
    assert any("depends on the start (multichain): RVI does not apply" in n for n in res.notes)
    assert res.crosscheck is not None


def test_the_law_of_a_slowly_mixing_class_is_exact():
    """Under action 0 everywhere the chain above is one class whose blocks swap once in
    1e9 steps. Its law in exact rationals (the model's own diagonal): the reported
    metrics match it to 1e-13, where an LU of the coupled system loses about 1e-7."""
    eps = 1e-9
    P, c = _coupled_blocks(eps)
    m = MDP.from_arrays(P, {"cost": c, "in_first": np.array([[1.0, 1], [1, 1], [0, 0], [0, 0]])})
    policy = np.zeros((4, 2))
    policy[:, 0] = 1.0
    ev = secopt.evaluate_policy(m, policy)
    # exact law of P[0]: solve p (I - P) = 0, sum p = 1 over the rationals
    Pq = [[Fraction(P[0, i, j]) for j in range(4)] for i in range(4)]
    for i in range(4):
        Pq[i][i] = 1 - sum(Pq[i][j] for j in range(4) if j != i)
    A = [[(1 if i == j else 0) - Pq[j][i] for j in range(4)] for i in range(4)]
    A[3] = [Fraction(1)] * 4
    b = [Fraction(0)] * 3 + [Fraction(1)]
    for k in range(4):
        piv = next(r for r in range(k, 4) if A[r][k] != 0)
        A[k], A[piv], b[k], b[piv] = A[piv], A[k], b[piv], b[k]
        for r in range(4):
            if r != k and A[r][k] != 0:
                f = A[r][k] / A[k][k]
                A[r] = [x - f * y for x, y in zip(A[r], A[k], strict=True)]
                b[r] -= f * b[k]
    law = np.array([float(b[i] / A[i][i]) for i in range(4)])
    np.testing.assert_allclose(ev.distribution, law, rtol=1e-13)
    assert ev.metrics["in_first"] == pytest.approx(law[:2].sum(), rel=1e-13)
    assert ev.metrics["cost"] == pytest.approx(law[2:].sum(), rel=1e-13)


def test_a_transient_start_that_randomizes_is_counted():
    """Two traps with a budget: trap 1 costs 3 and uses no ``d``, trap 2 costs 1 and uses
    ``d = 1``; with ``d <= 0.6`` the best start (transient) goes to trap 2 with
    probability 0.6: cost ``0.4 * 3 + 0.6 * 1 = 1.8`` by hand. The randomization sits at
    the transient start, which has no long-run mass, and is counted."""
    m0 = two_traps()
    d = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    m = MDP.from_arrays(
        np.stack([m0.P[m0.pair_index()[:, a]].toarray() for a in range(2)]),
        {"cost": m0.metrics["cost"][m0.pair_index()], "d": d},
    )
    res = secopt.solve(m, Objective({"cost": 1.0}), [Constraint("d", at_most=0.6)])
    assert res.objective == pytest.approx(1.8, rel=1e-9)
    np.testing.assert_allclose(res.policy[0], [0.4, 0.6], atol=1e-9)
    assert res.randomized_states == 1
    assert res.randomized().tolist() == [0]
    assert res.basis.basic and res.basis.randomized == (0,)
