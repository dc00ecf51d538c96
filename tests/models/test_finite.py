"""Exact finite-horizon state spaces (and the truncated belief update Phi^N)."""

import pytest

from secopt import InputError, finite_model
from secopt.models.extension import estimation


def test_known_pattern_is_the_known_model_at_N_equal_K(paper_system, channel):
    m = finite_model(paper_system, channel, 6)
    assert estimation(m).family == "known" and estimation(m).truncation == 6 and m.n_states == 49


def test_truncated_belief_update_sizes(paper_system, channel):
    """truncation N < K gives (K+1)(2^(N+1)-1) states (Remark 4.1, belief_discret_remark),
    with the receiver's counter still reaching K; N >= K is the exact update."""
    K = 8
    m = finite_model(paper_system, channel, K, "unknown", truncation=4)
    assert (
        m.n_states == (K + 1) * (2**5 - 1)
        and estimation(m).params.M == K
        and estimation(m).params.N == 4
    )
    exact = finite_model(paper_system, channel, K, "unknown", truncation=12)
    assert exact.n_states == (K + 1) * (2 ** (K + 1) - 1)


def test_size_limit_suggests_the_truncated_update(paper_system, channel):
    with pytest.raises(InputError, match="Phi\\^N"):
        finite_model(paper_system, channel, 17, "unknown")
    finite_model(paper_system, channel, 17, "unknown", truncation=10)  # the suggested fix works


@pytest.mark.parametrize("K", [0, -1, 2.5, True])
def test_bad_horizon(paper_system, channel, K):
    with pytest.raises(InputError, match="model.horizon"):
        finite_model(paper_system, channel, K)


def test_bad_pattern(paper_system, channel):
    with pytest.raises(InputError, match="model.eavesdropper"):
        finite_model(paper_system, channel, 5, "x")
