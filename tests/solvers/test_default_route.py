"""The average-cost default's route by structure and size (secopt/solvers/default_route.py).

References: the answers of the route are checked against a second algorithm forced by
``method=`` (policy iteration with its exact evaluations, or the LP) and, on fast-mixing
models, against a lean value iteration written here; the route itself against what the
module docstring says."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, Objective, solve
from secopt.base.errors import BiasOverflowError
from tests.textbook import random_sparse, rate_queue, service_queue


def _sparse(S, seed=0):
    P, c, A = random_sparse(S, seed=seed)
    return MDP.from_pairs(np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": c})


def _hand_rvi(m, tau=0.1, tol=1e-13):
    """Relative value iteration (aperiodicity-transformed), span rule: the optimal gain."""
    c = m.metrics["cost"]
    h = np.zeros(m.n_states)
    while True:
        Th = np.minimum.reduceat(c + (1 - tau) * (m.P @ h), m.state_starts) + tau * h
        D = Th - h
        if np.ptp(D) < tol:
            return 0.5 * (D.max() + D.min())
        h = Th - Th[0]


O = Objective({"cost": 1.0})


def test_a_random_sparse_model_runs_rvi_and_says_why():
    """1,500 states, six random successors per pair: the LU of I - P_pi would fill in and
    RVI contracts fast, so the default is RVI from the probe's values; its gain equals
    forced PI's and a hand RVI's."""
    m = _sparse(1500)
    r = solve(m, O)
    assert r.method == "rvi" and "fill in" in r.solver.route and "sweeps" in r.solver.route
    ref = solve(m, O, method="pi")
    assert r.objective == pytest.approx(ref.objective, rel=1e-12)
    assert r.objective == pytest.approx(_hand_rvi(m), rel=1e-12)
    np.testing.assert_array_equal(r.policy, ref.policy)
    assert ref.solver.route == "method 'pi' as asked"


def test_a_queue_keeps_direct_policy_iteration():
    """A service queue of 800 states (tridiagonal: its factors stay sparse); its law falls
    by 1e400 over the buffer, which GTH's masses now hold by rescaling (they overflowed
    to inf, and the LP's crossover failed)."""
    m = service_queue(n=800)
    r = solve(m, O)
    assert r.method == "pi" and "stay sparse" in r.solver.route
    assert r.objective == pytest.approx(solve(m, O, method="lp").objective, rel=1e-12)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # the overflow stays inside
def test_a_policy_whose_bias_overflows_restarts_policy_iteration(monkeypatch):
    """The queue at B = 600: policy iteration's second policy from the costs' greedy start
    serves at 0.8 below 584 and never at 595 and above, so the chain leaves its low states
    once in about (0.44 / 0.09)^584 ~ 1e400 steps before the full buffer absorbs it: its
    bias is past the floating-point range. Policy iteration starts again from the greedy
    policy of RVI sweeps and answers the optimum of the LP (a second algorithm); without
    restarts (a budget of 0 sweeps) it raises, and the default falls back to RVI. At
    B = 450 the overflow happens inside GTH's substitutions, which numpy would warn of."""
    import secopt.solvers.average.routes as routes

    for B in (450, 600):
        m = rate_queue(B, 5.0)
        lp = solve(m, O, method="lp").objective
        for r in (solve(m, O, method="pi"), solve(m, O)):
            assert r.method == "pi" and any("started again" in n for n in r.notes)
            assert r.objective == pytest.approx(lp, rel=1e-12)
    monkeypatch.setattr(routes, "RESTART_MAX_SWEEPS", 0)
    with pytest.raises(BiasOverflowError, match="floating-point range"):
        solve(m, O, method="pi")
    r = solve(m, O)
    assert r.method == "rvi" and "so rvi answered" in r.solver.route
    assert r.objective == pytest.approx(lp, rel=1e-12)


def test_a_small_model_keeps_policy_iteration():
    m = MDP.from_arrays([[[0.5, 0.5], [0.2, 0.8]]], {"cost": [[1.0], [0.0]]})
    r = solve(m, O)
    assert r.method == "pi" and "direct" in r.solver.route
    assert r.objective == pytest.approx(2 / 7, rel=1e-15)  # the law (2/7, 5/7)


def test_a_multichain_model_is_answered_by_policy_iteration():
    """Two random sparse blocks of 800 states that never meet: the optimal gain depends on
    the start, RVI says so, and policy iteration answers (the start's block: the gain of
    forced PI)."""
    a, b = random_sparse(800, seed=1), random_sparse(800, seed=2)
    A = a[2]
    P = sp.block_diag([a[0], b[0]], format="csr")
    P = sp.csr_array(P)
    # pair rows of block b index block b's states, shifted by 800
    cost = np.r_[a[1], b[1] + 1.0]
    S = 1600
    m = MDP.from_pairs(np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": cost})
    r = solve(m, O)
    ref = solve(m, O, method="pi")
    assert r.method == "pi"  # the probe sees the span stay (or RVI refuses)
    assert r.objective == pytest.approx(ref.objective, rel=1e-13)
    assert r.gain.max() > r.gain.min() + 0.5  # the other block's costs are one higher


@pytest.mark.slow
def test_a_slowly_mixing_graph_keeps_policy_iteration():
    """Two random sparse blocks coupled by 1e-7 each way: the factors would fill in, but
    RVI's span contracts by about 1 - 1e-7 per sweep once the blocks have mixed inside,
    so policy iteration (GMRES evaluations) runs; its gain equals forced LP's... here,
    independent: a 40-digit check is too large, so the hand RVI cannot serve either (it
    would take 1e8 sweeps); the reference is policy iteration started elsewhere (from
    the policy of the other action everywhere), which must reach the same optimum."""
    a, b = random_sparse(800, seed=3), random_sparse(800, seed=4)
    A = a[2]
    P = sp.lil_array(sp.block_diag([a[0], b[0]]) * (1 - 1e-7))
    L = 1600 * A
    rows = np.arange(L)
    other = np.where(rows < 800 * A, 800, 0) + rows % 800
    P = sp.csr_array(P) + sp.csr_array((np.full(L, 1e-7), (rows, other)), shape=(L, 1600))
    cost = np.r_[a[1], b[1] + 1.0]
    m = MDP.from_pairs(
        np.repeat(np.arange(1600), A), np.tile(np.arange(A), 1600), P, {"cost": cost}
    )
    r = solve(m, O)
    assert r.method == "pi" and "contracts only" in r.solver.route
    start = m.deterministic(np.full(1600, A - 1))
    ref = solve(m, O, method="pi", initial=start)
    assert r.objective == pytest.approx(ref.objective, rel=1e-12)


def test_discounted_a_random_sparse_model_runs_value_iteration():
    """Discounted at 0.99: the factors of I - beta P_pi would fill in, so value iteration
    with the span rule runs; its values equal forced policy iteration's in every state."""
    m = _sparse(1500, seed=5)
    r = solve(m, O, discount=0.99)
    ref = solve(m, O, discount=0.99, method="pi")
    assert r.method == "vi" and "span rule" in r.solver.route
    np.testing.assert_allclose(r.values, ref.values, rtol=1e-12)
    np.testing.assert_array_equal(r.policy, ref.policy)


def test_discounted_value_iteration_out_of_sweeps_leaves_it_to_policy_iteration(monkeypatch):
    """With the route's sweep budget cut to 3, value iteration cannot meet its rule and
    policy iteration answers, saying so; the values are forced PI's."""
    import secopt.solvers.default_route as default

    monkeypatch.setattr(default, "VI_ROUTE_SWEEPS", 3)
    m = _sparse(1500, seed=5)
    r = solve(m, O, discount=0.99)
    assert r.method == "pi" and "vi failed" in r.solver.route and "so pi answered" in r.solver.route
    np.testing.assert_allclose(r.values, solve(m, O, discount=0.99, method="pi").values, rtol=1e-12)


def test_discounted_a_queue_keeps_policy_iteration():
    m = service_queue(n=800)
    r = solve(m, O, discount=0.95)
    assert r.method == "pi" and "stay sparse" in r.solver.route
    np.testing.assert_allclose(r.values, solve(m, O, discount=0.95, method="vi").values, rtol=1e-10)


def _grid_world(k: int, slip: float = 0.2) -> MDP:
    """A k x k grid world: four moves, each slipping to either side with probability
    slip / 2 (walls hold), cost 1 a step; the corner (k-1, k-1) sends back to (0, 0) at
    cost 0 whatever the action."""
    S = k * k
    x, y = np.divmod(np.arange(S), k)
    moves = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    P = np.zeros((4, S, S))
    for a in range(4):
        for (mx, my), p in ((moves[a], 1 - slip), (moves[(a + 1) % 4], slip / 2),
                            (moves[(a + 3) % 4], slip / 2)):  # fmt: skip
            target = np.clip(x + mx, 0, k - 1) * k + np.clip(y + my, 0, k - 1)
            np.add.at(P[a], (np.arange(S), target), p)
    P[:, S - 1, :] = 0.0
    P[:, S - 1, 0] = 1.0
    cost = np.ones((S, 4))
    cost[S - 1] = 0.0
    return MDP.from_arrays([sp.csr_array(p) for p in P], {"cost": cost})


def test_a_grid_world_warms_policy_iteration_with_value_iteration_sweeps():
    """A 40 x 40 grid world: its factors stay sparse, and a Howard step costs as much as
    a hundred sweeps, so policy iteration starts from the greedy policy of value
    iteration's sweeps (the route says how many), which takes fewer steps than from the
    greedy policy of the costs; the gain equals forced PI's (the cold start) and the
    LP's, and the discounted values forced PI's and VI's."""
    m = _grid_world(40)
    r = solve(m, O)
    assert r.method == "pi" and "value-iteration sweeps" in r.solver.route
    cold = solve(m, O, method="pi")
    assert r.iterations < cold.iterations
    assert r.objective == pytest.approx(cold.objective, rel=1e-12)
    assert r.objective == pytest.approx(solve(m, O, method="lp").objective, rel=1e-9)
    d = solve(m, O, discount=0.99)
    assert "value-iteration sweeps" in d.solver.route
    for method in ("pi", "vi"):
        np.testing.assert_allclose(
            d.values, solve(m, O, discount=0.99, method=method).values, rtol=1e-10
        )


def test_a_cheap_howard_step_is_not_warmed():
    """A tridiagonal queue: a Howard step costs less than one sweep's worth of
    WARM_STABLE sweeps, so policy iteration starts from the costs' greedy policy."""
    r = solve(service_queue(n=800), O)
    assert "value-iteration sweeps" not in r.solver.route
