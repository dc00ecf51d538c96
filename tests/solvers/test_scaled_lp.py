"""The scaled LP (secopt.solvers.scaled_lp): negligible coefficients, stationary support."""

import numpy as np
import scipy.sparse as sp

from secopt import Channel, unknown_model
from secopt.solvers.scaled_lp import drop_negligible, stationary_support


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
    bs = m.params.beliefs
    b, n = m.layout.coordinate("belief"), m.layout.coordinate("n")
    short = bs.length[b] < 3
    waited = (n < 3) & (((bs.bits[b] >> np.minimum(n, 2)) & 1) == 0)
    np.testing.assert_array_equal(~alive, short | waited)
    assert int((~alive).sum()) == 40
