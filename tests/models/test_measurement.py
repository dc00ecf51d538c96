"""Covariance words of the measurement case (Section VI)."""

import numpy as np
import pytest

from secopt import Channel, InputError, System, load
from secopt.models.measurement import history_belief, measurement_model, word_covariances
from tests.helpers import FORMULATIONS


def test_counterexample_system_matches_the_paper():
    """The example after Theorem 6.1 (structural_thm_full_CSI_tx_meas): P_bar+ to 4 digits."""
    s = load(FORMULATIONS / "paper-measurement-counterexample.toml").system
    np.testing.assert_allclose(np.round(s.P_prior, 4), [[6.2117, 4.7680], [4.7680, 5.9176]], atol=0)


def test_word_indexing(paper_system):
    """Bit t of the word is the t-th map applied (g -> 0, f -> 1): word 2 = 0b10 of length 2
    is g first, then f."""
    X = word_covariances(paper_system, 2)
    P = paper_system.P_prior
    np.testing.assert_allclose(X[2], paper_system.f(paper_system.g(P)), rtol=1e-13)
    np.testing.assert_allclose(X[1], paper_system.g(paper_system.f(P)), rtol=1e-13)


def test_history_belief_by_hand():
    """L = 1: after waiting (h = 0) the eavesdropper surely has f (word 1); after a
    transmission (h = 1) it has g with probability lambda_e."""
    np.testing.assert_allclose(history_belief(1, 0.3), [[0.0, 1.0], [0.3, 0.7]])
    E = history_belief(4, 0.3)
    np.testing.assert_allclose(E.sum(axis=1), 1.0)


def test_limits(paper_system):
    with pytest.raises(InputError, match="limit is K = 12"):
        measurement_model(paper_system, Channel(0.6, 0.5), 13)
    with pytest.raises(InputError, match="model.horizon"):
        measurement_model(paper_system, Channel(0.6, 0.5), 0)
    with pytest.raises(InputError, match="model.eavesdropper"):
        measurement_model(paper_system, Channel(0.6, 0.5), 3, "x")
    m = measurement_model(
        System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 4, "unknown"
    )
    assert [E.shape for E in m.beliefs] == [(1, 1), (2, 2), (4, 4), (8, 8)]
