"""Exact policy evaluation: recurrent classes, policy checks, long-run metrics."""

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, InputError, evaluate_policy, known_model
from secopt.mdp.evaluate import check_policy, recurrent_classes


def test_recurrent_classes_match_networkx():
    P = np.zeros((6, 6))
    P[0, 1] = P[0, 3] = 0.5
    P[1, 2] = P[2, 1] = P[3, 4] = 1
    P[4, 3] = P[4, 4] = 0.5
    P[5, 0] = 1
    ours = sorted(sorted(c.tolist()) for c in recurrent_classes(sp.csr_array(P)))
    ref = sorted(
        sorted(c) for c in nx.attracting_components(nx.from_numpy_array(P, create_using=nx.DiGraph))
    )
    assert ours == ref == [[1, 2], [3, 4]]


def test_a_stored_zero_is_no_move_and_the_callers_matrix_keeps_it():
    """State 0 is absorbing; the stored 0.0 at (0, 1) is no edge, so {0} is the only
    closed class and state 1 (which moves to 0 half the time) is transient. Counted as an
    edge, {0, 1} would be one closed class. The caller's matrix is left as it was."""
    P = sp.csr_array((np.array([1.0, 0.0, 0.5, 0.5]), np.array([0, 1, 0, 1]), [0, 2, 4]))
    classes = recurrent_classes(P)
    assert [c.tolist() for c in classes] == [[0]]
    assert P.nnz == 4 and P.data.tolist() == [1.0, 0.0, 0.5, 0.5]


def test_policy_matrix_is_the_policy_weighted_sum_of_the_action_rows():
    """Reference built by hand in the test: row s of P_pi is sum_a pi(a|s) P[pair(s, a)],
    on a model with unequal action sets (state 1 has one action)."""
    from secopt.mdp.core import MDP

    P = np.array([[0.2, 0.5, 0.3], [1.0, 0.0, 0.0], [0.0, 0.4, 0.6], [0.1, 0.1, 0.8]])
    m = MDP.from_pairs([0, 0, 1, 2], [0, 1, 0, 1], P, {"c": np.zeros(4)})
    pol = np.array([[0.25, 0.75], [1.0, 0.0], [0.0, 1.0]])
    want = np.array([0.25 * P[0] + 0.75 * P[1], P[2], P[3]])
    np.testing.assert_array_equal(m.policy_matrix(pol).toarray(), want)


def test_multichain_policy_averages_by_absorption(paper_system, channel):
    """Never transmit in states n >= 1 ... except at the start: from (0, 0) the chain
    transmits once, then waits forever, ending in the truncation corner (N, N) whatever the
    outcome; a single closed class {(N, N)} absorbs with probability 1."""
    m = known_model(paper_system, channel, 5)
    pol = np.zeros(m.n_states)
    pol[m.start] = 1.0
    ev = evaluate_policy(m, pol)
    corner = m.layout.index(n=5, n_e=5)
    assert ev.unichain and ev.distribution[corner] == pytest.approx(1.0)
    assert ev.metrics["transmission_rate"] == 0.0


@pytest.mark.parametrize(
    "policy, message",
    [
        (np.ones((3, 2)), "shape"),
        (["a", "b"], "array of action probabilities"),
        (np.full((36, 2), 0.7), "sum to 1"),
        (np.full(36, 1.5), r"\[0, 1\]"),
        (np.full(36, np.nan), r"\[0, 1\]"),
    ],
)
def test_bad_policies_are_input_errors(paper_system, channel, policy, message):
    m = known_model(paper_system, channel, 5)
    with pytest.raises(InputError, match=message):
        check_policy(m, policy)


@pytest.mark.parametrize("weight", [np.zeros(36), np.ones(5), np.full(36, np.nan)])
def test_bad_weights_are_input_errors(paper_system, channel, weight):
    m = known_model(paper_system, channel, 5)
    with pytest.raises(InputError, match="weight"):
        evaluate_policy(m, np.ones(36), weight=weight)


def test_evaluate_policy_rejects_a_dict_objective(paper_system, channel):
    m = known_model(paper_system, channel, 5)
    with pytest.raises(InputError, match="objective must be a Objective"):
        evaluate_policy(m, np.ones(36), {"information": 1.0})


def test_transient_average_is_the_mean_of_the_first_distributions(paper_system, channel):
    """(1/K) sum_{k<K} p_0 P^k c by dense matrix powers in the test; for large K it tends
    to the long-run value (evaluate_policy)."""
    from secopt import known_model
    from secopt.mdp.evaluate import transient_average
    from secopt.models.link_theory import threshold_policy

    m = known_model(paper_system, channel, 6)
    pol = threshold_policy(m, 2)
    P = m.policy_matrix(pol).toarray()
    w = pol[m.state_of, m.action_of]
    c = np.bincount(m.state_of, w * m.metrics["information"], m.n_states)
    p0 = np.zeros(m.n_states)
    p0[m.start] = 1.0
    K = 7
    dense = np.mean([p0 @ np.linalg.matrix_power(P, k) @ c for k in range(K)])
    assert transient_average(m, pol, K)["information"] == pytest.approx(dense, rel=1e-13)
    long_run = evaluate_policy(m, pol).metrics["transmission_rate"]
    assert transient_average(m, pol, 20_000)["transmission_rate"] == pytest.approx(
        long_run, rel=1e-3
    )


def test_absorption_after_a_passage_of_1e11_steps():
    """The start (state 4) moves to state 0 or to state 5 with probability 1/2 each; state 5
    falls into trap B. States 0 and 1 swap with probability 1 - eps and 1 - 2 eps, and
    leave to trap A (from 0, eps) or trap B (from 1, 2 eps). From state 0,
    a_A = eps + (1 - eps) (1 - 2 eps) a_A, so a_A = 1 / (3 - 2 eps), and from the start
    half of it (a hand derivation). The passage takes about 1/(3 eps) = 3e11 steps: an
    LU's pivot 1 - (1 - eps)(1 - 2 eps) keeps four digits (3e-5 off here; a normalisation
    would hide it without the second branch), the subtraction-free solve
    (secopt.mdp.gth) all of them."""
    eps = 1e-12
    P = np.zeros((6, 6))
    P[0, 1], P[0, 2] = 1.0 - eps, eps
    P[1, 0], P[1, 3] = 1.0 - 2 * eps, 2 * eps
    P[2, 2] = P[3, 3] = P[5, 3] = 1.0
    P[4, 0] = P[4, 5] = 0.5
    m = MDP.from_arrays([P], {"in_B": [[0.0], [0.0], [0.0], [1.0], [0.0], [0.0]]}, start=4)
    ev = evaluate_policy(m, np.ones((6, 1)))
    a_A = 0.5 / (3.0 - 2.0 * eps)
    assert ev.metrics["in_B"] == pytest.approx(1.0 - a_A, rel=1e-12)
    np.testing.assert_allclose(ev.absorption, [a_A, 1.0 - a_A], rtol=1e-12)
