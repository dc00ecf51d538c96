"""The scaled LP (secopt.solvers.backends.scaled_lp): negligible coefficients, stationary support,
the status table, the dual built once per model."""

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import Channel, unknown_model
from secopt.models.extension import estimation
from secopt.solvers.backends import scaled_lp
from secopt.solvers.backends.scaled_lp import LP_STATUS, drop_negligible, stationary_support


def test_drop_negligible_by_hand():
    """Row [1, 1e-17, -0.5]: |1e-17| < eps * 1 (eps = 2.2e-16) is dropped, -0.5 is kept.
    Row [1e-20, 2e-20, 0]: relative to its own largest entry nothing is negligible."""
    A = sp.csr_array(np.array([[1.0, 1e-17, -0.5], [1e-20, 2e-20, 0.0]]))
    B, n = drop_negligible(A, np.finfo(float).eps)
    assert n == 1
    np.testing.assert_array_equal(B.toarray(), [[1.0, 0.0, -0.5], [1e-20, 2e-20, 0.0]])
    assert drop_negligible(A, 0.0)[1] == 0


def test_stationary_support_by_hand(paper_system):
    """Unknown model, N = 3 (15 beliefs, counter n in 0..3). No cycle reaches
    (a) a belief of a history shorter than N (once the history is long it stays long):
        7 beliefs in each of the 4 rows;
    (b) a state (n, window) with n < N whose decision n + 1 steps back (bit n of the
        window, most recent in bit 0) is "wait": n < N counts the steps since a reception,
        which needs a transmission then. That is 4 of the 8 windows in each row n = 0, 1, 2.
    Together 28 + 12 = 40 states carry no stationary mass under any policy."""
    m = unknown_model(paper_system, Channel(0.6, 0.4), 3)
    alive = stationary_support(m)
    bs = estimation(m).params.beliefs
    b, n = m.layout.coordinate("belief"), m.layout.coordinate("n")
    short = bs.length[b] < 3
    waited = (n < 3) & (((bs.bits[b] >> np.minimum(n, 2)) & 1) == 0)
    np.testing.assert_array_equal(~alive, short | waited)
    assert int((~alive).sum()) == 40


def test_status_table_maps_dual_status_to_the_problem():
    assert LP_STATUS["unbounded"] == "infeasible" and LP_STATUS["optimal"] == "optimal"


def test_the_scaled_dual_is_reused_and_gives_the_cold_answer(paper_system):
    """Three objectives on one model share one scaled dual (the costs are its right-hand
    side); each answer equals the solve on a freshly built one (cache cleared first)."""
    from secopt import Objective, known_model, solve_lp

    model = known_model(paper_system, Channel(0.6, 0.5), 20)
    objectives = [Objective.information_tradeoff(beta) for beta in (0.3, 0.5, 0.7)]
    warm = [solve_lp(model, obj).truncated.objective for obj in objectives]
    assert len(scaled_lp._DUALS[model]) == 1
    for obj, value in zip(objectives, warm, strict=True):
        scaled_lp._DUALS.pop(model, None)
        assert solve_lp(model, obj).truncated.objective == pytest.approx(value, rel=1e-12)
