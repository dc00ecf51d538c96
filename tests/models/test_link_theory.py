"""The theory on Markov links: reduction to the paper's classification, exact threshold
evaluation against the closed form and against growing truncations, witnesses and
stability against the exact evaluation of the model's tails."""

import math

import numpy as np
import pytest

from secopt import Channel, Constraint, InputError, Objective, System, evaluate_threshold
from secopt.mdp.evaluate import evaluate_policy
from secopt.models.known import known_model
from secopt.models.link_theory import (
    classify_link,
    evaluate_link_threshold,
    survival_radius,
    threshold_policy,
    witness_threshold,
)
from secopt.plant.link import MarkovChannel
from secopt.plant.theory import classify
from secopt.plant.threshold import min_threshold_unbounded

OBJECTIVES = [
    Objective.trace_tradeoff(0.7),
    Objective.information_tradeoff(0.3),
    Objective({"estimation_error": -1.0, "eavesdropper_error": 1.0}),
    Objective({"estimation_error": -1.0, "information": 1.0}),
]


@pytest.mark.parametrize("seed", range(12))
def test_one_state_chain_classifies_as_the_paper(paper_system, seed):
    """Random i.i.d. channels and the four kinds of objective: the same verdict as
    :func:`secopt.plant.theory.classify` (eq. (13), Theorem 3.4 and its mirror); the exact
    witness threshold is at most the paper's sufficient one (eq. (14)), and at it the
    closed-form evaluation has E[tr P_e] = inf."""
    rng = np.random.default_rng(seed)
    ch = Channel(rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95))
    link = MarkovChannel.iid(ch)
    for obj in OBJECTIVES:
        a, b = classify(paper_system, ch, obj), classify_link(paper_system, link, obj)
        assert a.status == b.status, (ch, obj)
        if b.witness_threshold is not None:
            assert b.witness_threshold <= min_threshold_unbounded(paper_system, ch)
            ev = evaluate_threshold(paper_system, ch, b.witness_threshold)
            assert math.isinf(ev.metrics["eavesdropper_error"])
            assert math.isfinite(ev.metrics["estimation_error"])


@pytest.mark.parametrize("T", [0, 1, 2, 5])
@pytest.mark.parametrize("lam, lam_e", [(0.6, 0.6), (0.9, 0.2), (0.7, 0.9)])
def test_exact_threshold_evaluation_on_one_state_is_the_closed_form(paper_system, T, lam, lam_e):
    """The model-and-tails evaluation equals the closed form of plant.threshold (a matrix
    generating function, a different derivation) metric by metric, inf included."""
    ch = Channel(lam, lam_e)
    closed = evaluate_threshold(paper_system, ch, T).metrics
    exact = evaluate_link_threshold(paper_system, ch, T)
    for m, v in closed.items():
        if math.isinf(v):
            assert math.isinf(exact.metrics[m]) and exact.status[m] == "inf"
        else:
            assert exact.metrics[m] == pytest.approx(v, rel=1e-11), m


def test_threshold_evaluation_is_the_limit_of_growing_truncations(paper_system):
    """Gilbert-Elliott link, thresholds (2, 0): the truncated evaluations at N = 10..160
    approach the exact values, monotonically for the traces (the truncation clips
    covariances from above), and are within 1e-9 at N = 160."""
    link = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.6], [0.9, 0.8])
    exact = evaluate_link_threshold(paper_system, link, (2, 0))
    assert exact.status["eavesdropper_error"] == "exact"
    gaps = []
    for N in (10, 20, 40, 80, 160):
        m = known_model(paper_system, link, N)
        tr = evaluate_policy(m, threshold_policy(m, (2, 0))).metrics
        gaps.append({k: abs(tr[k] - v) / abs(v) for k, v in exact.metrics.items()})
        for k in ("estimation_error", "eavesdropper_error"):
            assert tr[k] <= exact.metrics[k] * (1 + 1e-13)
    for k in exact.metrics:
        assert gaps[-1][k] <= 1e-9, k
        seq = [g[k] for g in gaps]
        assert all(b <= a * (1 + 1e-9) + 1e-15 for a, b in zip(seq, seq[1:], strict=False)), k


@pytest.mark.parametrize("seed", range(6))
def test_witness_is_the_first_threshold_with_infinite_eavesdropper_error(paper_system, seed):
    """On random two-state links the witness threshold t of the small survival chain makes
    the model's exact evaluation (the tails' spectral radius of the full model, another
    computation) report E[tr P_e] = inf at t but not at t - 1."""
    rng = np.random.default_rng(100 + seed)
    T = rng.uniform(0.05, 1, size=(2, 2))
    T /= T.sum(axis=1, keepdims=True)
    link = MarkovChannel(
        T,
        rng.uniform(0.6, 0.99, 2),
        rng.uniform(0.3, 0.9, 2),
        observed=["current", "previous"][seed % 2],
    )
    rule = link.failure_radius()[1]
    t = witness_threshold(paper_system, link, "receiver", rule)
    assert t is not None
    assert (
        evaluate_link_threshold(paper_system, link, t, rule).status["eavesdropper_error"] == "inf"
    )
    if t > 0:
        before = evaluate_link_threshold(paper_system, link, t - 1, rule)
        assert before.status["eavesdropper_error"] == "exact"


@pytest.mark.parametrize("seed", range(10))
def test_stability_condition_agrees_with_exact_evaluation(seed):
    """Random chains and 1-D systems with margin rho(A)^2 min rho(F) drawn away from 1:
    "always transmit at the rule" has finite E[tr P] exactly when the condition holds."""
    rng = np.random.default_rng(200 + seed)
    M = int(rng.integers(2, 4))
    T = rng.uniform(0.05, 1, size=(M, M))
    T /= T.sum(axis=1, keepdims=True)
    link = MarkovChannel(
        T, rng.uniform(0.0, 0.9, M), 0.5, observed=["current", "previous"][seed % 2]
    )
    radius, rule = link.failure_radius()
    target = rng.uniform(0.5, 0.97) if seed % 3 else rng.uniform(1.03, 1.6)
    a = math.sqrt(target / radius)
    system = System([[a]], [[1.0]], [[1.0]], [[1.0]])
    margin = a * a * radius
    ev = evaluate_link_threshold(system, link, 0, rule)
    assert math.isinf(ev.metrics["estimation_error"]) == (margin >= 1)
    obj = Objective.information_tradeoff(0.5)
    assert (classify_link(system, link, obj).status == "diverges") == (margin >= 1)


def test_survival_radius_of_always_transmit_is_the_eavesdropper_failure_radius():
    """t = 0 transmits every slot, so the eavesdropper's counter survives by its failure
    kernel: sigma(0) = rho(F_e) for the same rule."""
    link = MarkovChannel([[0.8, 0.2], [0.4, 0.6]], [0.9, 0.5], [0.6, 0.2], observed="previous")
    rule = (1, 1)
    assert survival_radius(link, 0, "receiver", rule) == pytest.approx(
        link.failure_radius("eavesdrop")[0], rel=1e-12
    )


def test_blocked_state_and_constraints(paper_system):
    """A witness must meet the constraints: with a budget on transmissions below the
    witness's rate the problem is an ordinary one."""
    link = MarkovChannel(
        [[0.85, 0.1, 0.05], [0.3, 0.6, 0.1], [0.4, 0.3, 0.3]], [0.95, 0.7, 0.0], [0.7, 0.2, 0.0]
    )
    obj = Objective.trace_tradeoff(0.5)
    free = classify_link(paper_system, link, obj)
    assert free.status == "unbounded"
    rate = evaluate_link_threshold(paper_system, link, free.witness_threshold).metrics[
        "transmission_rate"
    ]
    tight = classify_link(
        paper_system, link, obj, (Constraint("transmission_rate", at_most=0.5 * rate),)
    )
    loose = classify_link(
        paper_system, link, obj, (Constraint("transmission_rate", at_most=1.5 * rate),)
    )
    assert loose.status == "unbounded"
    assert tight.status in ("optimal", "unbounded")  # a larger t may still witness it
    if tight.status == "optimal":
        assert tight.witness_threshold is None


def test_threshold_arguments_are_checked(paper_system):
    link = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], 0.5)
    with pytest.raises(InputError, match="thresholds needs 2 values"):
        evaluate_link_threshold(paper_system, link, (1, 2, 3))
    with pytest.raises(InputError, match=r"levels\[0\] must be an integer >= 1 and <= 1"):
        evaluate_link_threshold(paper_system, link, 1, levels=2)
    with pytest.raises(InputError, match="thresholds must be at most"):
        evaluate_link_threshold(paper_system, link, 10**6)


def test_the_family_witness_on_a_markov_link_agrees_with_the_iid_theory(paper_system):
    """The i.i.d. link of issue 25 item 4 written as a one-state Markov link: the link
    classifier reaches 'unbounded' through the same family witness as the i.i.d. theory
    (secopt.plant.theory, whose test checks the family's growth on truncated models)."""
    from secopt import Channel, Constraint, Objective
    from secopt.models.link_theory import classify_link
    from secopt.plant.link import MarkovChannel
    from secopt.plant.theory import classify

    ch = Channel(0.7843, 0.7867)
    obj = Objective({"information": 1.0, "eavesdropper_error": -0.01})
    floor = (Constraint("transmission_rate", at_least=0.671359),)
    iid = classify(paper_system, ch, obj, floor)
    link = classify_link(paper_system, MarkovChannel.iid(ch), obj, floor)
    assert iid.status == link.status == "unbounded"
    assert "transmit always while n_e < M" in link.reason
    assert link.witness_threshold == iid.witness_threshold
