"""The unknown eavesdropper's aggregation (:func:`secopt.models.unknown.coarsen_unknown`)
and the LP by successive truncations on it: the shorter window's beliefs commute with the
updates, the full model's transitions lump exactly onto the coarse model's, and the LP's
answer is the full LP's and policy iteration's (two independent solves of the full model)
whether the coarse model decided it or was rejected.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from secopt import Channel, MarkovChannel, Objective, System, solve_lp, solve_pi, solve_rvi
from secopt.models.beliefs import belief_set
from secopt.models.extension import estimation
from secopt.models.unknown import coarsen_unknown, unknown_model
from secopt.solvers.crosscheck import crosscheck
from tests.helpers import random_problem, two_level_link

GILBERT_ELLIOTT = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], [0.6, 0.2])


def _same(a, b):
    np.testing.assert_array_equal(a.policy, b.policy)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)


def test_the_window_is_shortened_to_an_eighth_of_the_beliefs(paper_system):
    """Beliefs grow as Q^N: with Q = 2 symbols (i.i.d. link) 2^-3 = 1/8 is three symbols
    shorter; with Q = 3 (Gilbert-Elliott, two eavesdrop probabilities) 3^-2 = 1/9 <= 1/8 <
    3^-1, two shorter. The receiver's counter keeps its range M."""
    c = coarsen_unknown(paper_system, Channel(0.6, 0.6), 12, 12, 0, 1e-9)
    assert (estimation(c.model).truncation, c.model.layout.shape) == (9, (13, 2**10 - 1))
    c = coarsen_unknown(paper_system, GILBERT_ELLIOTT, 6, 6, 0, 1e-9)
    assert (estimation(c.model).truncation, c.model.layout.shape) == (4, (7, (3**5 - 1) // 2, 2))
    c = coarsen_unknown(paper_system, Channel(0.6, 0.6), 8, 20, 0, 1e-9)  # finite horizon
    assert c.model.layout.shape == (21, 2**6 - 1)
    # one level only, and no window shorter than 2
    assert coarsen_unknown(paper_system, Channel(0.6, 0.6), 12, 12, 1, 1e-9) is None
    assert coarsen_unknown(paper_system, Channel(0.6, 0.6), 4, 4, 0, 1e-9) is None


@pytest.mark.parametrize("alphabet", [(0.0, 0.6), (0.0, 0.1, 0.5), (0.0, 0.2, 0.3, 0.9)])
@pytest.mark.parametrize("N, Nc", [(5, 2), (6, 4), (4, 4)])
def test_the_window_commutes_with_the_updates_and_keeps_the_recent_mass(alphabet, N, Nc):
    """Independent of the index arithmetic: the vectors (replayed symbol by symbol) agree
    below N_c and the shorter one holds the rest at N_c; the rendered histories end alike."""
    long, short = belief_set(N, alphabet), belief_set(Nc, alphabet)
    w = long.window_in(short)
    for k in range(len(alphabet)):
        np.testing.assert_array_equal(short.next[w, k], w[long.next[:, k]])
    np.testing.assert_allclose(short.vectors[w, :Nc], long.vectors[:, :Nc], atol=1e-15)
    np.testing.assert_allclose(short.vectors[w, Nc], long.vectors[:, Nc:].sum(axis=1))
    for b in range(long.length.size):
        h, hs = long.history(b).lstrip("."), short.history(int(w[b])).lstrip(".")
        assert h.endswith(hs) and len(hs) == min(int(long.length[b]), Nc)


def test_a_window_needs_the_same_alphabet_and_a_shorter_truncation():
    with pytest.raises(ValueError, match="alphabet"):
        belief_set(4, 0.6).window_in(belief_set(3, 0.5))
    with pytest.raises(ValueError, match="truncation of at most 3"):
        belief_set(3, 0.6).window_in(belief_set(4, 0.6))


@pytest.mark.parametrize(
    "channel",
    [Channel(0.6, 0.45), GILBERT_ELLIOTT, two_level_link()],
    ids=["iid", "gilbert-elliott", "two-levels-previous"],
)
def test_the_dynamics_lump_exactly_and_only_the_belief_costs_differ(paper_system, channel):
    """Strong lumpability, checked on the matrices: P @ E (E the indicator of the map) is
    the coarse model's P at each pair's image, for every pair. The receiver's error and
    the rate agree everywhere; the belief metrics where the history is shorter than N_c."""
    N = 6 if isinstance(channel, Channel) else 5
    m = unknown_model(paper_system, channel, N)
    c = coarsen_unknown(paper_system, channel, N, N, 0, 1e-9)
    S, Sc = m.n_states, c.model.n_states
    E = sp.csr_array((np.ones(S), (np.arange(S), c.to_coarse)), shape=(S, Sc))
    image = c.model.pair_index()[c.to_coarse[m.state_of], m.action_of]
    assert (image >= 0).all()
    lumped = (m.P @ E).toarray()
    np.testing.assert_allclose(lumped, c.model.P[image].toarray(), rtol=0, atol=1e-15)
    for name in ("estimation_error", "transmission_rate"):
        np.testing.assert_array_equal(m.metrics[name], c.model.metrics[name][image])
    exact = c.exact[m.state_of]
    assert exact.any() and not exact.all()
    for name in ("eavesdropper_error", "information"):
        np.testing.assert_allclose(
            m.metrics[name][exact], c.model.metrics[name][image[exact]], rtol=1e-14
        )


@pytest.mark.parametrize(
    "channel, N, objective",
    [
        (Channel(0.6, 0.6), 10, Objective.information_tradeoff(0.05)),
        (Channel(0.6, 0.6), 9, Objective.information_tradeoff(0.3)),
        (GILBERT_ELLIOTT, 5, Objective.information_tradeoff(0.05)),
    ],
    ids=["iid-0.05", "iid-0.3", "gilbert-elliott"],
)
def test_the_coarse_lp_decides_and_the_answer_is_the_full_lps(paper_system, channel, N, objective):
    m = unknown_model(paper_system, channel, N)
    succ = solve_lp(m, objective)
    assert (
        succ.solver.stats["coarse_states"]
        == coarsen_unknown(paper_system, channel, N, N, 0, 1e-9).model.n_states
    )
    _same(succ, solve_lp(m, objective, successive=False))
    _same(succ, solve_pi(m, objective))


def test_a_tail_weighing_objective_rejects_the_coarse_policy(paper_system):
    """A stable plant, the eavesdropper's error rewarded (trace trade-off, beta = 0.6):
    the optimum holds 5 % of its mass at the boundary, the costs there depend on the
    beliefs' tails the shorter window merges, and the Howard steps move recurrent
    actions: the full LP answers, as PI does."""
    system = System([[0.95, 0.2], [0.0, 0.7]], [[1, 0]], np.eye(2), [[1]])
    m = unknown_model(system, Channel(0.6, 0.6), 8)
    obj = Objective.trace_tradeoff(0.6)
    succ = solve_lp(m, obj)
    why = succ.solver.stats["successive_fallback"]
    assert "recurrent state(s) changed by the Howard steps" in why and "mass" not in why
    assert "coarse_states" not in succ.solver.stats
    _same(succ, solve_lp(m, obj, successive=False))
    _same(succ, solve_pi(m, obj))
    assert succ.boundary_mass > 1e-2


@settings(max_examples=6, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), N=st.sampled_from([5, 7]))
def test_random_problems_same_answer_as_the_full_lp_and_rvi(seed, N):
    """Random bounded problems (accepted or rejected coarse models alike): the LP's answer
    equals the full LP's and RVI's, with the same actions on visited states."""
    prob = random_problem(seed)
    assume(prob is not None)
    base, obj = prob
    m = unknown_model(estimation(base).params.system, estimation(base).params.channel, N)
    succ = solve_lp(m, obj)
    crosscheck(succ, solve_lp(m, obj, successive=False), solve_rvi(m, obj))


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::secopt.TruncationWarning")
def test_an_explicit_lp_at_n_13_runs_on_the_shorter_window_and_is_rvis_answer(paper_system):
    """N = 13: 229,362 states, past the LP's limit of 150,000 (the full LP would take more
    than 400 s and 2.2 GB), so the default method is RVI; an explicit ``lp`` runs on the
    window three symbols shorter (28,658 states, an eighth) and the Howard steps on the
    full model, and returns RVI's policy and objective (RVI on the full model, an
    independent method)."""
    from secopt import Problem

    problem = Problem(
        paper_system,
        Channel(0.6, 0.6),
        Objective.information_tradeoff(0.7),
        eavesdropper="unknown",
        truncation=13,
    )
    model = problem.model()
    lp, rvi = problem.solve("lp", model=model), problem.solve(model=model)
    assert rvi.method == "rvi" and lp.method == "lp"
    assert lp.solver.stats["coarse_states"] == 28_658
    on = lp.distribution > 1e-9
    np.testing.assert_array_equal(lp.policy[on], rvi.policy[on])
    assert lp.objective == pytest.approx(rvi.objective, rel=1e-12)
