"""The known-eavesdropper model's coarsening (:func:`secopt.models.known.coarsen_known`)
and the LP by successive truncations on it: the same policy and value as the full LP and
as policy iteration, two independent solves of the full model, on random i.i.d. links,
Markov links and power levels, including weak links whose first coarse model is too small.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secopt import Channel, Constraint, Objective, known_model, solve_lp, solve_pi
from secopt.models.known import coarsen_known
from secopt.plant.link import MarkovChannel
from secopt.solvers.average.successive import Coarsening


def _same(a, b):
    np.testing.assert_array_equal(a.policy, b.policy)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)


def test_first_coarse_truncation_from_the_decay_rates(paper_system):
    """lambda = 0.7, lambda_e = 0.4. The receiver's counter survives a transmission with
    0.3, so mass 1e-9 lies log(1e-9)/log(0.3) = 17.21 transmissions out: 1.25 * 17.21 =
    21.5 -> 22, + 2 = 24; the eavesdropper's with 0.6: 40.57 -> 51 + 2 = 53. Level 1 is
    1.5 times that: 36 and 79.5 -> 80."""
    ch = Channel(0.7, 0.4)
    c0 = coarsen_known(paper_system, ch, 200, 200, 0, 1e-9)
    c1 = coarsen_known(paper_system, ch, 200, 200, 1, 1e-9)
    assert (c0.model.layout.shape, c1.model.layout.shape) == ((25, 54), (37, 81))
    # a counter whose coarse range is not smaller keeps its full one
    assert coarsen_known(paper_system, ch, 200, 50, 0, 1e-9).model.layout.shape == (25, 51)
    # at N = 40 the coarse model (25 x 41 states) would have more than half of 41 x 41
    assert coarsen_known(paper_system, ch, 40, 40, 0, 1e-9) is None
    # a counter that never decays (no reception at all) is not coarsened
    never = MarkovChannel([[1.0]], [[0.0]], [[0.4]])
    assert coarsen_known(paper_system, never, 200, 200, 0, 1e-9).model.layout.shape[0] == 201


def test_the_map_clips_the_counters_and_marks_the_exact_states(paper_system):
    m = known_model(paper_system, Channel(0.6, 0.5), 100)
    c = coarsen_known(paper_system, Channel(0.6, 0.5), 100, 100, 0, 1e-9)
    Nc, Nec = (e - 1 for e in c.model.layout.shape)
    assert Nc < Nec < 100  # 1 - 0.6 decays faster than 1 - 0.5
    n, ne = m.layout.coordinate("n"), m.layout.coordinate("n_e")
    cn = c.model.layout.coordinate("n")[c.to_coarse]
    cne = c.model.layout.coordinate("n_e")[c.to_coarse]
    np.testing.assert_array_equal(cn, np.minimum(n, Nc))
    np.testing.assert_array_equal(cne, np.minimum(ne, Nec))
    np.testing.assert_array_equal(c.exact, (n < Nc) & (ne < Nec))
    # an exactly represented state has the same metrics in both models
    s = np.flatnonzero(c.exact)
    for name, v in m.metrics.items():
        fine = v.reshape(m.n_states, 2)[s]
        np.testing.assert_array_equal(fine, c.model.metrics[name].reshape(-1, 2)[c.to_coarse[s]])


def test_the_next_coarse_model_is_sized_from_the_last_law(paper_system):
    """A rejected 31 x 31 coarse model whose law has the tail t(k) = P(n >= k) = 0.9^k in n
    and all its mass at n_e = 0. Decay per step (t(30)/t(15))^(1/15) = 0.9; the length
    still missing is log(1e-9 / (2 * 0.9^30)) / log(0.9) = 173.3; n grows to
    30 + ceil(1.25 * 173.3) + 2 = 30 + 217 + 2 = 249 (more than 1.5 * 30), n_e keeps 30."""
    ch = Channel(0.6, 0.5)
    last = known_model(paper_system, ch, 30)
    t = 0.9 ** np.arange(32.0)
    t[31] = 0.0
    law = np.zeros((31, 31))
    law[:, 0] = t[:31] - t[1:]
    previous = (Coarsening(last, None, None), law.ravel())
    c = coarsen_known(paper_system, ch, 600, 600, 1, 1e-9, previous)
    assert c.model.layout.shape == (250, 31)


@settings(max_examples=6, deadline=None, derandomize=True, database=None)
@given(
    lam=st.floats(0.55, 0.95),
    lam_e=st.floats(0.5, 0.95),
    beta=st.sampled_from([0.05, 0.3, 0.7]),
)
def test_iid_links_same_answer_as_the_full_lp_and_pi(paper_system, lam, lam_e, beta):
    """N is three first coarse truncations, so two coarse models fit; one that lumps
    mass under the optimum (a leak-averse objective waits long) falls back, with why."""
    ch = Channel(lam, lam_e)
    rho = max(1 - lam, 1 - lam_e)
    N = 3 * (math.ceil(1.25 * math.log(1e-9) / math.log(rho)) + 2) + 2
    m = known_model(paper_system, ch, N)
    obj = Objective.information_tradeoff(beta)
    succ = solve_lp(m, obj)
    stats = succ.solver.stats
    assert ("coarse_states" in stats) != ("lumped states" in stats.get("successive_fallback", ""))
    _same(succ, solve_lp(m, obj, successive=False))
    _same(succ, solve_pi(m, obj))


@pytest.mark.parametrize(
    "link, objective",
    [
        (
            MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.2], 0.5, states=["good", "bad"]),
            Objective.information_tradeoff(0.7),
        ),
        (
            MarkovChannel([[0.8, 0.2], [0.4, 0.6]], [0.9, 0.5], [0.6, 0.3], observed="previous"),
            Objective({"estimation_error": 1.0, "information": 2.0}),
        ),
        (
            MarkovChannel.iid([0.5, 0.9], [0.3, 0.6], powers=[1.0, 3.0]),
            Objective({"estimation_error": 1.0, "information": 2.0, "energy": 0.1}),
        ),
    ],
    ids=["gilbert-elliott", "observed-previous", "power-levels"],
)
def test_markov_links_and_power_levels_same_answer(paper_system, link, objective):
    m = known_model(paper_system, link, 100)
    succ = solve_lp(m, objective)
    assert "coarse_states" in succ.solver.stats
    _same(succ, solve_lp(m, objective, successive=False))
    _same(succ, solve_pi(m, objective))


def test_a_weak_link_grows_the_coarse_model(paper_system):
    """Two power levels, reception 0.9 at the top: the first coarse model (N_c = 31) is
    built for always transmitting at full power (failure 0.1, eavesdropper 0.4:
    1.25 log(1e-9)/log(0.4) + 2 -> 31), but energy makes the optimum use the low level
    too, so the coarse optimum puts mass 5.3e-8 on its lumped states; N_c = 47 decides it."""
    link = MarkovChannel.iid([0.5, 0.9], [0.3, 0.6], powers=[1.0, 3.0])
    obj = Objective({"estimation_error": 1.0, "information": 2.0, "energy": 0.5})
    m = known_model(paper_system, link, 100)
    succ = solve_lp(m, obj)
    assert succ.solver.stats["coarse_level"] == 1
    _same(succ, solve_lp(m, obj, successive=False))
    _same(succ, solve_pi(m, obj))


def test_a_design_warm_started_on_the_coarse_model(paper_system):
    """The constrained LP on the coarse model only warms the exact dual ascent: the design
    equals the one warmed by the full LP (objective, policy, multiplier)."""
    m = known_model(paper_system, Channel(0.6, 0.6), 100)
    obj, con = Objective({"information": 1.0}), Constraint("estimation_error", at_most=6.0)
    succ = solve_lp(m, obj, con)
    full = solve_lp(m, obj, con, successive=False)
    assert succ.solver.stats["coarse_states"] < m.n_states / 4
    assert "coarse_states" not in full.solver.stats
    _same(succ, full)
    assert succ.bounds[0].multiplier == pytest.approx(full.bounds[0].multiplier, rel=1e-9)
