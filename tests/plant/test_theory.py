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
    a budget of 5 does not, and an upper bound on E[tr P_e] rules it out."""
    obj = Objective({"eavesdropper_error": -1.0})
    ok = (Constraint("estimation_error", at_most=8.0),)
    assert evaluate_threshold(paper_system, paper_channel, 2).metrics["estimation_error"] < 8.0
    assert unbounded_witness(paper_system, paper_channel, obj, ok) == (True, 2)
    assert classify(paper_system, paper_channel, obj, ok).status == "unbounded"
    tight = (Constraint("estimation_error", at_most=5.0),)
    assert classify(paper_system, paper_channel, obj, tight).ordinary
    capped = ok + (Constraint("eavesdropper_error", at_most=100.0),)
    assert classify(paper_system, paper_channel, obj, capped).ordinary


def test_stable_system_is_never_unbounded(channel):
    s = System([[0.9, 0.1], [0.0, 0.5]], [[1.0, 0.0]], np.eye(2), [[1.0]])
    assert classify(s, channel, Objective.trace_tradeoff(0.3)).ordinary
