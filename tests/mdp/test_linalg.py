"""Linear algebra of the MDP core (secopt.mdp.linalg)."""

import numpy as np
import pytest

from secopt.mdp.linalg import gth_stationary


def test_gth_keeps_relative_accuracy_on_a_nearly_decomposable_birth_death_chain():
    """A birth-death chain whose up-probabilities are 1e-12 and whose down-probabilities
    are 0.5: detailed balance gives p(i+1)/p(i) = up(i)/down(i+1) in closed form, so
    p(i) ~ (2e-12)^i spans 10^-60 and more. GTH matches every entry to ~1e-14
    relative, however small."""
    n = 6
    up, down = 1e-12, 0.5
    P = np.zeros((n, n))
    for i in range(n):
        if i + 1 < n:
            P[i, i + 1] = up
        if i > 0:
            P[i, i - 1] = down
        P[i, i] = 1.0 - P[i].sum()
    ratio = up / down
    exact = ratio ** np.arange(n)
    exact /= exact.sum()
    p = gth_stationary(P)
    np.testing.assert_allclose(p, exact, rtol=1e-13)
    assert p[-1] == pytest.approx(ratio**5, rel=1e-13)


def test_gth_refuses_a_reducible_chain():
    with pytest.raises(ValueError, match="not irreducible"):
        gth_stationary(np.eye(2))
