"""``secopt.solve`` on other people's models: every method, every criterion, known answers.

References are computed in the tests (tests/textbook.py: enumeration of deterministic
policies with dense algebra) or derived by hand in the docstrings; the models come from
pymdptoolbox's examples, QuantEcon's DiscreteDP tests and Puterman (1994).
"""

import numpy as np
import pytest

from secopt import MDP, InputError, Objective, SolverError, solve
from tests.textbook import (
    brute_force_average,
    cesaro_gain,
    machine_replacement,
    mdptoolbox_rand,
    mdptoolbox_small,
    puterman_inventory,
    service_queue,
    two_traps,
)

REWARD = Objective({"reward": -1.0})  # pymdptoolbox and QuantEcon maximise rewards
COST = Objective({"cost": 1.0})
AVERAGE = ("pi", "lp", "rvi", "all")


def _dense(model, metric):
    """``(P (A, S, S), C (S, A), admissible)`` of a model, for the brute-force references."""
    S, A = model.n_states, model.n_actions
    P = np.zeros((A, S, S))
    C = np.full((S, A), np.inf)
    adm = np.zeros((S, A), dtype=bool)
    dense = model.P.toarray()
    P[model.action_of, model.state_of] = dense
    C[model.state_of, model.action_of] = model.metrics[metric]
    adm[model.state_of, model.action_of] = True
    return P, C, adm


@pytest.mark.parametrize("method", AVERAGE)
def test_mdptoolbox_small_average_reward_is_35_over_9(method):
    """Hand derivation: the policy (action 1 in state 0, action 0 in state 1) has
    P = [[0, 1], [.8, .2]], stationary law (4/9, 5/9) and reward 10*4/9 - 5/9 = 35/9; the
    other three deterministic policies give 30/11, 15/6 and 35/13 (enumerated here too)."""
    m, P, R = mdptoolbox_small()
    best, pol = brute_force_average(P, -R)
    assert best == pytest.approx(-35 / 9, abs=1e-14) and pol == (1, 0)
    r = solve(m, REWARD, method=method)
    assert r.status == "optimal"
    assert r.objective == pytest.approx(-35 / 9, abs=1e-13)
    assert r.policy.argmax(axis=1).tolist() == [1, 0]
    np.testing.assert_allclose(r.gain, -35 / 9, atol=1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mdptoolbox_rand_10_by_3_against_brute_force(seed):
    """A random dense 10-state, 3-action model (3^10 = 59,049 policies enumerated)."""
    m, P, R = mdptoolbox_rand(10, 3, seed)
    best, pol = brute_force_average(P, -R)
    for method in AVERAGE:
        r = solve(m, REWARD, method=method)
        assert r.objective == pytest.approx(best, abs=1e-12), method
        assert r.policy.argmax(axis=1).tolist() == list(pol), method


def test_puterman_inventory_average_reward_is_97_over_44():
    """Puterman §3.2 inventory in QuantEcon's pair form (per-state action sets): the
    enumeration of its 4*3*2*1 = 24 policies gives 97/44 (order 3 at stock 0, nothing
    otherwise); every method agrees."""
    m = puterman_inventory()[0]
    P, C, adm = _dense(m, "reward")
    best, pol = brute_force_average(P, -C, adm)
    assert best == pytest.approx(-97 / 44, abs=1e-13) and pol == (3, 0, 0, 0)
    for method in AVERAGE:
        r = solve(m, REWARD, method=method)
        assert r.objective == pytest.approx(-97 / 44, abs=1e-13), method
        assert r.policy.argmax(axis=1).tolist() == [3, 0, 0, 0], method


def test_machine_replacement_with_its_own_metric_names():
    """A user's MDP posed in a few lines with metrics "cost" and "downtime": LP = RVI = PI
    = the enumeration of its 16 policies; the report and the JSON name its states and
    actions and know nothing of transmissions."""
    m = machine_replacement()
    P, C, _ = _dense(m, "cost")
    best, pol = brute_force_average(P, C)
    for method in AVERAGE:
        r = solve(m, COST, method=method)
        assert r.objective == pytest.approx(best, rel=1e-13), method
        on = np.flatnonzero(r.distribution > 0)  # elsewhere any action is optimal
        assert r.policy.argmax(axis=1)[on].tolist() == np.array(pol)[on].tolist(), method
    text = r.summary()
    assert "state 0" in text and "repair" in text and "transmit" not in text
    d = r.to_dict()
    assert (
        d["policy"]["actions"] == ["keep", "repair"] and "transmit_probability" not in d["policy"]
    )
    assert d["metrics"].keys() == {"cost", "downtime"}
    assert r.to_json()  # strict JSON


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("start, gain", [(0, 1.0), (1, 3.0), (2, 1.0)])
def test_two_traps_from_every_start_and_with_labels_swapped(swap, start, gain):
    """Hand derivation: from state 0 the better trap (cost 1) can be chosen; state 1 is
    stuck at 3 and state 2 at 1. The optimal gain is not constant (multichain): PI and the
    LP give it from every start, with the gains (1, 3, 1) per state; RVI refuses with the
    reason instead of running out its budget."""
    m = two_traps(swap=swap, start=start)
    for method in ("pi", "lp", "all"):
        r = solve(m, COST, method=method)
        assert r.status == "optimal" and r.objective == pytest.approx(gain, abs=1e-14), method
        np.testing.assert_allclose(r.gain, [1.0, 3.0, 1.0], atol=1e-14)
    with pytest.raises(SolverError, match="constant optimal gain.*multichain.*'pi'"):
        solve(m, COST, method="rvi")


def test_communicating_stay_move_model():
    """Two states, "stay" or "move"; state 0 costs 1, state 1 costs 0 whatever the action.
    Optimal: move out of state 0 and stay in state 1, gain 0 from both states."""
    P = [np.eye(2), [[0.0, 1.0], [1.0, 0.0]]]
    m = MDP.from_arrays(P, {"cost": [[1.0, 1.0], [0.0, 0.0]]}, actions=("stay", "move"))
    for method in AVERAGE:
        r = solve(m, COST, method=method)
        assert r.objective == pytest.approx(0.0, abs=1e-14), method
        assert r.policy.argmax(axis=1).tolist() == [1, 0], method


def test_an_absorbing_corner_the_start_never_reaches():
    """States 0 and 1 alternate (cost 1 each); state 2 is absorbing with cost 0 but
    unreachable from the start: the answer from the start is 1, not 0."""
    P = np.zeros((1, 3, 3))
    P[0, 0, 1] = P[0, 1, 0] = P[0, 2, 2] = 1.0
    m = MDP.from_arrays(P, {"cost": [[1.0], [1.0], [0.0]]})
    for method in ("pi", "lp", "all"):
        r = solve(m, COST, method=method)
        assert r.objective == pytest.approx(1.0, abs=1e-14), method
    np.testing.assert_allclose(r.gain, [1.0, 1.0, 0.0], atol=1e-14)


def test_a_periodic_optimum():
    """A forced 2-cycle (period 2) with a costly "rest": flipping costs 0 in state 0 and 2
    in state 1, resting costs 3; the optimal gain is (0 + 2)/2 = 1, periodic chain."""
    flip = [[0.0, 1.0], [1.0, 0.0]]
    m = MDP.from_arrays([flip, np.eye(2)], {"cost": [[0.0, 3.0], [2.0, 3.0]]})
    for method in AVERAGE:
        r = solve(m, COST, method=method)
        assert r.objective == pytest.approx(1.0, abs=1e-13), method


@pytest.mark.parametrize("initial", [0, 1, 2])
def test_the_51_state_service_queue_from_every_initial_policy(initial):
    """Cost q + 5 power on a 51-state queue with three service rates: Howard PI used to
    cycle here (biases of transient states ~1e9). PI from each constant initial policy, the
    LP (whose crossover is the same improvement step) and RVI agree, and the policy
    satisfies the average-cost optimality equation (checked with a dense evaluation)."""
    from secopt import solve_pi

    m = service_queue()
    pi = solve_pi(m, COST, initial=m.deterministic(np.full(m.n_states, initial)))
    lp = solve(m, COST, method="lp")
    rvi = solve(m, COST, method="rvi")
    assert pi.objective == pytest.approx(lp.objective, rel=1e-12)
    assert rvi.objective == pytest.approx(lp.objective, rel=1e-12)
    P, C, _ = _dense(m, "cost")
    act = pi.policy.argmax(axis=1)
    S = m.n_states
    Ppi, c = P[act, np.arange(S)], C[np.arange(S), act]
    g = cesaro_gain(Ppi, c)
    assert g == pytest.approx(np.full(S, pi.objective), rel=1e-12)
    # bias by dense least squares; optimality: no action improves c + P h
    M = np.vstack([np.eye(S) - Ppi, np.eye(S)[:1]])
    h = np.linalg.lstsq(M, np.r_[c - g, 0.0], rcond=None)[0]
    q = C + np.einsum("ast,t->sa", P, h)
    assert np.all(q.min(axis=1) >= (c + Ppi @ h) - 1e-8 * np.abs(q).max())


def test_discount_and_horizon_are_exclusive_and_methods_checked():
    m = machine_replacement()
    with pytest.raises(InputError, match="give one of discount, horizon and until"):
        solve(m, COST, discount=0.9, horizon=3)
    with pytest.raises(InputError, match="method"):
        solve(m, COST, method="vi")
    with pytest.raises(InputError, match="no metric 'nope'.*cost, downtime"):
        solve(m, Objective({"nope": 1.0}))


def test_admission_control_cmdp_randomizes_in_one_state():
    """min E[queue] s.t. throughput >= 0.45 (Altman-style admission control): the optimum
    is a threshold policy randomized at one queue length, its value equals HiGHS on the
    occupation LP built in the test, and the multiplier is the slope of the optimum in the
    bound (a central finite difference over two more solves, d = 1e-4)."""
    from secopt import Constraint
    from tests.helpers import highs_occupation_lp
    from tests.textbook import admission_control

    m = admission_control()
    obj = Objective({"queue": 1.0})

    def at(b):
        return solve(m, obj, Constraint("throughput", at_least=b))

    r = at(0.45)
    assert r.status == "optimal" and r.randomized_states == 1
    assert r.metrics["throughput"] == pytest.approx(0.45, abs=1e-12)
    ref = highs_occupation_lp(m, obj, [("throughput", ">=", 0.45)], tight=True)
    assert r.objective == pytest.approx(ref, rel=1e-9)
    admit = r.policy[:, 1]
    on = np.flatnonzero(r.distribution > 0)
    assert np.all(np.diff(admit[on]) <= 1e-12)  # admit below a threshold, randomize at it
    d = 1e-4
    slope = (at(0.45 + d).objective - at(0.45 - d).objective) / (2 * d)
    assert r.bounds[0].multiplier == pytest.approx(slope, rel=1e-6)
    s = int(r.basis.randomized[0])
    assert f"randomizes only at state {s}, reject {r.policy[s, 0]:.12g}, admit" in r.summary()


def test_an_equality_has_one_bound_with_the_signed_shadow_price():
    """throughput == 0.45 on the admission-control CMDP: one bound, sense '==', met
    exactly; its multiplier is minus the slope of the optimum in the bound (raising it by
    d improves the optimum by about multiplier * d), a central finite difference over two
    more equality solves (d = 1e-4); the value is that of the at_least design, whose bound
    binds."""
    from secopt import Constraint
    from tests.textbook import admission_control

    m = admission_control()
    obj = Objective({"queue": 1.0})

    def at(b):
        return solve(m, obj, Constraint("throughput", at_least=b, at_most=b))

    r = at(0.45)
    (b,) = r.bounds
    assert b.sense == "==" and b.active and b.slack() == pytest.approx(0.0, abs=1e-12)
    d = 1e-4
    slope = (at(0.45 + d).objective - at(0.45 - d).objective) / (2 * d)
    assert b.multiplier == pytest.approx(-slope, rel=1e-6)
    ge = solve(m, obj, Constraint("throughput", at_least=0.45))
    assert r.objective == pytest.approx(ge.objective, rel=1e-12)
    assert "constraint throughput == 0.45" in r.summary()


@pytest.mark.parametrize("discount", [None, 0.9])
def test_infeasible_bounds_are_returned_with_each_metrics_range(discount):
    """Machine replacement, downtime <= -0.1: no policy has negative downtime. The result
    says infeasible (not raised) with downtime's range over all policies, [0, 1] on
    average (never repair; always repair, by inspection); discounted from wear 0 the range
    is [0, 1/(1 - 0.9)] = [0, 10]."""
    from secopt import Constraint

    m = machine_replacement()
    r = solve(m, Objective({"cost": 1.0}), Constraint("downtime", at_most=-0.1), discount=discount)
    assert r.status == "infeasible" and not r.success and np.isnan(r.objective)
    hi = 1.0 if discount is None else 1.0 / (1.0 - discount)
    ((lo, up),) = r.ranges.values()
    assert lo == pytest.approx(0.0, abs=1e-12) and up == pytest.approx(hi, rel=1e-9)
    assert "downtime" in r.message and r.to_dict()["status"] == "infeasible"
    assert "achievable in" in r.summary()


def test_three_actions_two_budgets_against_highs():
    """The 51-state queue, min E[queue] s.t. E[power] <= 1.2 and a cap 0.2 on the share of
    the fastest rate (a metric added here): the value equals HiGHS on the occupation LP
    built in the test (to HiGHS's own accuracy, 1.5e-9 here: plain HiGHS meets rows to
    its feasibility tolerance); the policy randomizes in at most two states (two bounds)."""
    from secopt import Constraint
    from tests.helpers import highs_occupation_lp

    base = service_queue()
    fast = np.zeros(base.n_pairs)
    fast[base.action_of == 2] = 1.0
    m = MDP(
        n_states=base.n_states,
        state_of=base.state_of,
        action_of=base.action_of,
        P=base.P,
        metrics=dict(base.metrics) | {"fast": fast},
        start=base.start,
        actions=base.actions,
    )
    obj = Objective({"queue": 1.0})
    cons = (Constraint("power", at_most=1.2), Constraint("fast", at_most=0.2))
    r = solve(m, obj, cons)
    ref = highs_occupation_lp(m, obj, [("power", "<=", 1.2), ("fast", "<=", 0.2)], tight=True)
    assert r.objective == pytest.approx(ref, rel=1e-8)  # HiGHS: 1.5e-9 below here
    assert r.randomized_states <= 2
    for c in cons:
        assert c.holds(r.metrics[c.metric], rtol=1e-10)


def test_finite_horizon_inventory_is_quantecons_backward_induction():
    """QuantEcon's TestFiniteHorizon (Puterman §3.2 / §4.6.1, T = 3): the value rows
    [67/16, 129/16, 194/16, 227/16], [2, 25/4, 10, 21/2], [0, 5, 6, 5], [0, 0, 0, 0] and
    the decisions [3, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 0], with per-state action sets."""
    m = puterman_inventory()[0]
    r = solve(m, REWARD, horizon=3)
    want = [
        [67 / 16, 129 / 16, 194 / 16, 227 / 16],
        [2, 25 / 4, 10, 21 / 2],
        [0, 5, 6, 5],
        [0, 0, 0, 0],
    ]
    np.testing.assert_allclose(-r.values, want, atol=1e-13)
    assert r.decisions.tolist() == [[3, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 0]]
    assert r.objective == pytest.approx(-67 / 16, rel=1e-14)


def test_finite_horizon_report_and_json_of_a_users_model():
    m = puterman_inventory()[0]
    r = solve(m, REWARD, horizon=3)
    text = r.summary(stage=1)
    assert "stage k=1" in text and "state 0" in text and "transmit" not in text
    d = r.to_dict()
    assert len(d["policy"]["action_probabilities"]) == 3 and d["policy"]["actions"] == [
        "0",
        "1",
        "2",
        "3",
    ]
    assert d["values"][0][0] == pytest.approx(-67 / 16, rel=1e-14)
    assert r.to_json()
