"""Classification by the paper's theory: diverges, unbounded (Theorem 3.4), ordinary."""

import math

import numpy as np

from secopt import Channel, Constraint, Objective, System
from secopt.plant.theory import classify, diverges, unbounded_witness
from secopt.plant.threshold import evaluate_threshold, min_threshold_unbounded


def test_min_threshold_matches_the_paper(paper_system):
    """Section VII-B: t* = 2 for lambda = lambda_e = 0.6 and t* = 3 for lambda_e = 0.8."""
    assert min_threshold_unbounded(paper_system, Channel(0.6, 0.6)) == 2
    assert min_threshold_unbounded(paper_system, Channel(0.6, 0.8)) == 3


def test_min_threshold_by_hand(paper_system):
    """Eq. (14): lambda_e < 1 - 1/(lambda rho^(2(t+1))) iff (t+1) 2 log rho > -log(lambda (1-lambda_e)).
    For lambda = 0.7, lambda_e = 0.2: -log(0.56)/(2 log(1 + sqrt 0.1)) = 1.057, so t + 1 = 2."""
    rho = 1 + math.sqrt(0.1)
    need = -math.log(0.7 * 0.8) / (2 * math.log(rho))
    assert 1 < need < 2
    assert min_threshold_unbounded(paper_system, Channel(0.7, 0.2)) == 1
    stable = System([[0.5]], [[1.0]], [[1.0]], [[1.0]])
    assert min_threshold_unbounded(stable, Channel(0.7, 0.2)) is None


def test_diverges_needs_a_penalised_estimation_error(paper_system):
    """Critical reception 1 - 1/rho^2 = 0.4228 for the paper's A."""
    low = Channel(0.4, 0.6)
    assert diverges(paper_system, low, Objective.information_tradeoff(0.5))
    assert not diverges(paper_system, low, Objective({"information": 1.0}))
    assert not diverges(paper_system, Channel(0.45, 0.6), Objective.information_tradeoff(0.5))
    v = classify(paper_system, low, Objective.information_tradeoff(0.5))
    assert v.status == "diverges" and "eq. (13) (stability_condition)" in v.reason


def test_unbounded_without_constraints(paper_system, channel):
    v = classify(paper_system, channel, Objective.trace_tradeoff(0.7))
    assert v.status == "unbounded" and "Theorem 3.4 (infinite_horizon_unbounded_thm)" in v.reason
    assert v.witness_threshold == min_threshold_unbounded(paper_system, channel)
    assert classify(paper_system, channel, Objective.information_tradeoff(0.7)).ordinary


def test_unbounded_with_constraints_needs_the_witness_to_meet_them(paper_system, paper_channel):
    """The witness t = 2 has exact E[tr P] = 7.53 (paper's table): a budget of 8 admits it,
    a budget of 5 does not, but "always transmit" meets 5 with a margin (its E[tr P] is
    below 5), so the family witness shows unboundedness there; adding a rate cap of 0.8,
    which always transmitting (rate 1) misses, leaves neither witness. An upper bound on
    E[tr P_e] rules both out."""
    obj = Objective({"eavesdropper_error": -1.0})
    ok = (Constraint("estimation_error", at_most=8.0),)
    assert evaluate_threshold(paper_system, paper_channel, 2).metrics["estimation_error"] < 8.0
    assert unbounded_witness(paper_system, paper_channel, obj, ok) == (True, 2, "threshold")
    assert classify(paper_system, paper_channel, obj, ok).status == "unbounded"
    tight = (Constraint("estimation_error", at_most=5.0),)
    always = evaluate_threshold(paper_system, paper_channel, 0).metrics
    assert always["estimation_error"] < 5.0 and always["transmission_rate"] == 1.0
    assert unbounded_witness(paper_system, paper_channel, obj, tight) == (True, 2, "family")
    capped_rate = tight + (Constraint("transmission_rate", at_most=0.8),)
    assert classify(paper_system, paper_channel, obj, capped_rate).ordinary
    capped = ok + (Constraint("eavesdropper_error", at_most=100.0),)
    assert classify(paper_system, paper_channel, obj, capped).ordinary


def test_stable_system_is_never_unbounded(channel):
    s = System([[0.9, 0.1], [0.0, 0.5]], [[1.0, 0.0]], np.eye(2), [[1.0]])
    assert classify(s, channel, Objective.trace_tradeoff(0.3)).ordinary


def test_a_reward_under_a_rate_floor_is_unbounded_through_the_family_witness(paper_system):
    """Issue 25, item 4 (lambda = 0.7843, lambda_e = 0.7867): min information - 0.01
    E[tr P_e] s.t. rate >= 0.671359 exited 2. The threshold witness t = 3 misses the rate
    floor, but "transmit always while n_e < 4, iff n >= 3 beyond" meets it (rate 0.9945)
    and its truncated E[tr P_e] keeps growing as N doubles (evaluated here on models
    truncated at 16, 32 and 64): the problem is unbounded below."""
    from secopt import Constraint, Problem, evaluate_policy, known_model

    ch = Channel(0.7843, 0.7867)
    floor = Constraint("transmission_rate", at_least=0.671359)
    values = []
    for N in (16, 32, 64):
        m = known_model(paper_system, ch, N)
        n, ne = m.layout.coordinate("n"), m.layout.coordinate("n_e")
        ev = evaluate_policy(m, m.deterministic(((ne < 4) | (n >= 3)).astype(int)))
        assert ev.metrics["transmission_rate"] >= 0.671359
        values.append(ev.metrics["eavesdropper_error"])
    assert values[1] > 3 * values[0] and values[2] > 3 * values[1]
    obj = Objective({"information": 1.0, "eavesdropper_error": -0.01})
    verdict = classify(paper_system, ch, obj, (floor,))
    assert verdict.status == "unbounded" and "transmit always while n_e < M" in verdict.reason
    res = Problem(paper_system, ch, obj, (floor,), truncation=12).solve()
    assert res.status == "unbounded" and res.objective == -np.inf
