"""The known-eavesdropper model on Markov links and with power levels (docs/conventions.md,
"Markov channels"): reductions to the paper's model, an independent state-by-state build,
and the solvers against dense references built in the tests."""

import numpy as np
import pytest

from secopt import Constraint, Objective, known_model, solve_lp, solve_rvi
from secopt.models.extension import estimation
from secopt.plant.link import MarkovChannel
from secopt.solvers.solve import solve_dp, solve_pi
from tests.helpers import dense_occupation_lp, dense_policy_iteration, reference_markov

GE_T = [[0.9, 0.1], [0.3, 0.7]]


def _dense(model):
    """(A, S, S) transitions and (A, S) metrics of a regular model."""
    S, A = model.n_states, model.n_actions
    P = model.P.toarray().reshape(S, A, S).transpose(1, 0, 2)
    return P, {k: v.reshape(S, A).T for k, v in model.metrics.items()}


@pytest.mark.parametrize("observed", ["current", "previous"])
@pytest.mark.parametrize("powers", [None, (1.0, 2.5)])
def test_builder_matches_the_state_by_state_reference(paper_system, observed, powers):
    """Transitions and every metric equal the reference built from the model's description."""
    rec = [[0.8, 0.3]] if powers is None else [[0.6, 0.2], [0.9, 0.5]]
    eav = [[0.5, 0.1]] if powers is None else [[0.3, 0.05], [0.7, 0.3]]
    link = MarkovChannel(
        GE_T,
        rec[0] if powers is None else rec,
        eav[0] if powers is None else eav,
        observed=observed,
        powers=powers,
    )
    model = known_model(paper_system, link, 5)
    P_ref, met_ref, start = reference_markov(
        paper_system, GE_T, rec, eav, 5, observed=observed, powers=powers
    )
    P, met = _dense(model)
    assert model.start == start
    assert np.allclose(P, P_ref, rtol=0, atol=1e-15)
    assert met.keys() == met_ref.keys()
    for k in met:
        assert np.allclose(met[k], met_ref[k], rtol=1e-13, atol=1e-14), k


def test_one_state_chain_is_the_paper_model(paper_system, channel):
    """A one-state chain built directly is the i.i.d. model, entry for entry."""
    iid = known_model(paper_system, channel, 12)
    one = known_model(
        paper_system, MarkovChannel([[1.0]], [channel.reception], [channel.eavesdrop]), 12
    )
    assert (iid.P != one.P).nnz == 0
    for k, v in iid.metrics.items():
        assert np.array_equal(v, one.metrics[k])
    assert one.layout.names == ("n", "n_e")


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_identical_rows_and_equal_probabilities_reproduce_the_iid_optimum(
    paper_system, channel, observed
):
    """Two channel states with identical transition rows and equal probabilities are one
    i.i.d. link: the same optimum (to rounding) and the same policy in both states."""
    N = 20
    obj = Objective.information_tradeoff(0.3)
    iid = solve_lp(known_model(paper_system, channel, N), obj)
    link = MarkovChannel(
        [[0.3, 0.7], [0.3, 0.7]],
        [channel.reception] * 2,
        [channel.eavesdrop] * 2,
        observed=observed,
    )
    two = solve_lp(known_model(paper_system, link, N), obj)
    assert two.truncated.objective == pytest.approx(iid.truncated.objective, rel=1e-13)
    g2, g1 = two.grid(), iid.grid()
    visited = iid.model.layout.grid(iid.distribution) > 0
    for c in range(2):
        assert np.array_equal(g2[..., c][visited], g1[visited])


def test_single_power_level_is_the_paper_model(paper_system, channel):
    """One level of power 2.5: the paper's optimum and policy, and energy = 2.5 x rate."""
    obj = Objective.information_tradeoff(0.2)
    paper = solve_lp(known_model(paper_system, channel, 20), obj)
    link = MarkovChannel.iid([channel.reception], [channel.eavesdrop], powers=[2.5])
    one = solve_lp(known_model(paper_system, link, 20), obj)
    assert one.truncated.objective == pytest.approx(paper.truncated.objective, rel=1e-13)
    assert np.array_equal(one.grid(), paper.grid())
    assert one.metrics["energy"] == pytest.approx(
        2.5 * paper.metrics["transmission_rate"], rel=1e-12
    )


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_lp_rvi_pi_match_dense_policy_iteration(paper_system, observed):
    """Gilbert-Elliott link, N = 6: the three solvers' truncated optimum equals Howard's
    policy iteration on the independently built dense model."""
    rec, eav = [[0.9, 0.4]], [[0.7, 0.2]]
    N = 6
    obj = Objective.information_tradeoff(0.1)
    P, met, start = reference_markov(paper_system, GE_T, rec, eav, N, observed=observed)
    cost = sum(w * met[k] for k, w in obj.weights.items())
    g, _ = dense_policy_iteration(P, cost, start)
    model = known_model(paper_system, MarkovChannel(GE_T, rec[0], eav[0], observed=observed), N)
    for solver in (solve_lp, solve_rvi, solve_pi):
        assert solver(model, obj).truncated.objective == pytest.approx(g, rel=1e-10), solver


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_constrained_design_matches_the_dense_occupation_lp(paper_system, observed):
    """Two levels with an energy budget and an error budget, N = 5: the certified basic
    optimum equals HiGHS on the occupation-measure LP of the independent dense model."""
    rec, eav, powers = [[0.6, 0.2], [0.9, 0.5]], [[0.3, 0.05], [0.7, 0.3]], (1.0, 3.0)
    N = 5
    P, met, _ = reference_markov(paper_system, GE_T, rec, eav, N, observed=observed, powers=powers)
    obj = Objective({"information": 1.0})
    ref = dense_occupation_lp(
        P,
        met["information"],
        [(met["estimation_error"], "<=", 6.0), (met["energy"], "<=", 0.8)],
    )
    link = MarkovChannel(GE_T, rec, eav, observed=observed, powers=powers)
    res = solve_lp(
        known_model(paper_system, link, N),
        obj,
        [Constraint("estimation_error", at_most=6.0), Constraint("energy", at_most=0.8)],
    )
    assert res.truncated.objective == pytest.approx(ref, rel=1e-9)
    assert res.certificate is not None and not res.certificate.error


def test_dp_matches_backward_induction_on_the_reference(paper_system):
    """Finite horizon K = 5 on a Markov link with levels: the DP value equals backward
    induction on the dense reference (N = K never clips a reachable state)."""
    rec, eav, powers = [[0.6, 0.2], [0.9, 0.5]], [[0.3, 0.05], [0.7, 0.3]], (1.0, 3.0)
    K = 5
    obj = Objective({"estimation_error": 0.3, "information": 0.7, "energy": 0.05})
    P, met, start = reference_markov(
        paper_system, GE_T, rec, eav, K, observed="previous", powers=powers
    )
    cost = sum(w * met[k] for k, w in obj.weights.items())
    J = np.zeros(P.shape[1])
    for _ in range(K):
        J = (cost + P @ J).min(axis=0)
    link = MarkovChannel(GE_T, rec, eav, observed="previous", powers=powers)
    res = solve_dp(known_model(paper_system, link, K), obj, K)
    assert res.objective == pytest.approx(J[start], rel=1e-12)


def test_initial_state_is_the_start(paper_system):
    link = MarkovChannel(GE_T, [0.9, 0.4], 0.5, states=["good", "bad"], initial="bad")
    m = known_model(paper_system, link, 4)
    assert m.layout.coordinates(m.start) == {"n": 0, "n_e": 0, "c": 1}
    assert m.layout.label(m.start) == "(n, n_e, c) = (0, 0, bad)"


def test_energy_needs_power_levels(paper_system, channel):
    from secopt import InputError, Problem

    with pytest.raises(InputError, match="metric 'energy' needs power levels"):
        Problem(paper_system, channel, Objective({"energy": 1.0}))
    link = MarkovChannel(GE_T, [0.9, 0.4], 0.5)  # a link without powers, known or unknown
    with pytest.raises(InputError, match="metric 'energy' needs power levels"):
        Problem(paper_system, link, Objective({"energy": 1.0}), eavesdropper="unknown")


def test_a_transient_blocked_state_makes_the_error_diverge(paper_system):
    """Issue 25, item 3: the link starts 'blocked' (nothing gets through), stays blocked
    with probability 0.8 and then is good for ever. While blocked for k steps the
    covariance grows like rho(A)^(2k) with probability 0.8^k, and 0.8 rho(A)^2 = 1.386 > 1,
    so E[tr P_k] grows without bound under every policy. Independently of the tail
    theory: the exact law propagated forward (model truncated at K, exact for K steps)
    under "always transmit" gives K-step averages that grow geometrically, the ratio
    from K to 2K above a quarter of (0.8 rho(A)^2)^K."""
    from secopt import MarkovChannel, Objective, Problem, evaluate_link_threshold
    from secopt.mdp.evaluate import transient_average

    link = MarkovChannel(
        [[1.0, 0.0], [0.2, 0.8]],
        [0.95, 0.0],
        [0.5, 0.0],
        states=("good", "blocked"),
        initial="blocked",
    )
    rate = 0.8 * paper_system.spectral_radius**2
    averages = {}
    for K in (10, 20, 40):
        m = known_model(paper_system, link, K)
        averages[K] = transient_average(m, m.deterministic(estimation(m).reset_action), K)[
            "estimation_error"
        ]
    for K in (10, 20):
        assert averages[2 * K] / averages[K] > 0.25 * rate**K
    res = Problem(paper_system, link, Objective.information_tradeoff(0.7), truncation=20).solve()
    assert res.status == "diverges" and res.objective == np.inf
    ev = evaluate_link_threshold(paper_system, link, 1)
    assert ev.metrics["estimation_error"] == np.inf and ev.status["estimation_error"] == "inf"
    assert "transient" in ev.reasons["estimation_error"]
