"""The Markov-channel and power-level formulations (added after the redesign, so not pinned):
each answer is checked against a second method solved here."""

import warnings

import numpy as np
import pytest

from secopt import TruncationWarning, load
from secopt.analysis.structure import (
    belief_violations,
    check_finite_belief_thresholds,
    check_thresholds,
)
from secopt.base.tolerances import DUALITY_GAP_TOL
from secopt.solvers.solve import solve_pi, solve_rvi
from tests.helpers import FORMULATIONS, highs_occupation_lp
from tests.regression.test_formulations import NEWER


def _solve(name, overrides=()):
    p = load(FORMULATIONS / f"{name}.toml", list(overrides))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        return p, p.solve()


@pytest.mark.parametrize("name", ["markov-gilbert-elliott", "markov-correlated-blocked"])
def test_unconstrained_optimum_agrees_with_rvi_and_pi(name):
    p, res = _solve(name)
    assert res.status == "optimal"
    model = p.model()
    for other in (solve_rvi(model, p.objective), solve_pi(model, p.objective)):
        assert res.truncated.objective == pytest.approx(other.truncated.objective, rel=1e-10)
    grid, mass = res.grid(), model.layout.grid(res.distribution)
    for c in range(grid.shape[-1]):  # Theorem 5.7's structure in every channel state
        assert check_thresholds(grid[..., c], mass[..., c] > 0).ok


def test_blocked_state_waits_and_thresholds_move_between_states():
    """Nothing gets through in the blocked state, so the optimum never transmits there; the
    eavesdropper hears little while fading, so the sensor transmits earlier then than
    when the link is clear (the README's worked example)."""
    p, res = _solve("markov-correlated-blocked")
    grid, mass = res.grid(), p.model().layout.grid(res.distribution)
    blocked, clear, fading = 2, 0, 1
    assert grid[..., blocked][mass[..., blocked] > 0].max() == 0.0
    t_clear = check_thresholds(grid[..., clear], mass[..., clear] > 0).n_threshold
    t_fading = check_thresholds(grid[..., fading], mass[..., fading] > 0).n_threshold
    assert (t_fading[:8] <= t_clear[:8]).all() and (t_fading[:8] < t_clear[:8]).any()


def test_two_level_energy_budget_against_highs():
    """The certified basic optimum (N = 20) equals HiGHS on the occupation-measure LP,
    both budgets bind, and the optimum randomizes in at most two states."""
    p, res = _solve("power-two-levels-energy-budget", ["model.truncation=20"])
    assert res.status == "optimal"
    bounds = [(c.metric, "<=", c.at_most) for c in p.constraints]
    ref = highs_occupation_lp(p.model(), p.objective, bounds, tight=True)
    assert res.truncated.objective == pytest.approx(ref, rel=1e-8)
    assert res.certificate.gap <= DUALITY_GAP_TOL
    assert all(b.active for b in res.bounds)
    assert res.randomized_states <= 2


def test_unknown_eavesdropper_on_a_gilbert_elliott_link():
    """LP, RVI and PI agree on the belief model (N = 5), the policy is a threshold in n for
    every visited (belief, channel state), and the sensor waits one step after a success
    while the link is good (the eavesdropper then hears 0.6 of packets) but transmits in
    every visited state while it is bad (0.2)."""
    p, res = _solve("markov-unknown-gilbert-elliott")
    assert res.status == "optimal" and res.model.layout.names == ("n", "belief", "c")
    model = p.model()
    for other in (solve_rvi(model, p.objective), solve_pi(model, p.objective)):
        assert res.truncated.objective == pytest.approx(other.truncated.objective, rel=1e-10)
    grid, mass = res.grid(), model.layout.grid(res.distribution)
    assert not belief_violations(grid, mass > 0)
    good, bad = (grid[..., c][mass[..., c] > 0] for c in (0, 1))
    assert bad.min() == 1.0
    visited_good = mass[..., 0] > 0
    assert np.all(grid[0, :, 0][visited_good[0]] == 0.0)  # n = 0: waits
    assert np.all(grid[1:, :, 0][visited_good[1:]] == 1.0) and good.size > 0


def test_unknown_eavesdropper_with_power_levels_under_budgets_against_highs():
    """The certified basic optimum of the belief model with two levels equals HiGHS on the
    occupation-measure LP built here, and randomizes in at most one state (one active
    budget)."""
    p, res = _solve("power-unknown-energy-budget")
    assert res.status == "optimal"
    bounds = [(c.metric, "<=", c.at_most) for c in p.constraints]
    ref = highs_occupation_lp(p.model(), p.objective, bounds, tight=True)
    assert res.truncated.objective == pytest.approx(ref, rel=1e-8)
    assert res.certificate.gap <= DUALITY_GAP_TOL
    assert res.randomized_states <= sum(b.active for b in res.bounds)


def test_unknown_eavesdropper_finite_horizon_on_a_markov_link_by_forward_evaluation():
    """The DP's value (backward induction) equals the forward evaluation of its policy: the
    law propagated from the start through each stage's decisions, with the stage costs of
    the pairs it visits, summed over k = 1..K."""
    p, res = _solve("markov-unknown-finite-trace")
    model = res.model
    cost = model.cost(p.objective)
    law = np.zeros(model.n_states)
    law[model.start] = 1.0
    total = 0.0
    for k in range(p.horizon):
        pol = res.policy[k]
        total += law @ model.policy_average(pol, cost)
        law = law @ model.policy_matrix(pol)
    assert res.objective == pytest.approx(total, rel=1e-12)
    assert not any(check_finite_belief_thresholds(res))


@pytest.mark.parametrize("name", ["markov-measurement-known", "power-measurement-unknown"])
def test_measurement_on_a_link_forward_evaluation_and_the_other_pattern(name):
    """The DP's value equals the forward evaluation of its decisions, the stage metrics'
    averages are the reported metrics, and the unknown pattern is never better than the
    known one on the same link (tests/models/test_measurement_link.py checks the DP itself
    against a recursion over decision trees)."""
    p, res = _solve(name)
    assert res.link is p.channel and res.forward_objective == pytest.approx(
        res.objective, rel=1e-12
    )
    for m, v in res.stage_metrics.items():
        assert res.metrics[m] == pytest.approx(v.mean(), rel=1e-14)
    other = "unknown" if p.eavesdropper == "known" else "known"
    alt = p.replace(eavesdropper=other).solve()
    known, unknown = (res, alt) if other == "unknown" else (alt, res)
    assert unknown.objective >= known.objective - 1e-12 * max(1.0, abs(known.objective))


def test_every_newer_formulation_is_checked_here():
    assert NEWER == {
        "markov-gilbert-elliott",
        "markov-correlated-blocked",
        "power-two-levels-energy-budget",
        "markov-unknown-gilbert-elliott",
        "markov-unknown-finite-trace",
        "power-unknown-energy-budget",
        "markov-measurement-known",
        "power-measurement-unknown",
    }
