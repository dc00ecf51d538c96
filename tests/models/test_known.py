"""Known-eavesdropper truncated MDP: structure and closed forms under "always transmit"."""

import mpmath as mp
import numpy as np
import pytest

from secopt import Channel, InputError, evaluate_policy, known_model
from secopt.models.extension import estimation
from tests.helpers import geometric_trace


def test_rows_stochastic_and_shapes(paper_system, channel):
    m = known_model(paper_system, channel, N=7)
    assert m.n_states == 64 and m.n_pairs == 128
    np.testing.assert_allclose(m.P.sum(axis=1), 1.0, atol=1e-15)
    assert estimation(m).boundary.sum() == 2 * 8 - 1
    assert m.layout.names == ("n", "n_e") and m.layout.shape == (8, 8)
    assert m.actions == ("wait", "transmit") and estimation(m).truncation == 7
    assert m.layout.coordinates(2 * 8 + 5) == {"n": 2, "n_e": 5}


def test_transitions_follow_bellman_equation(paper_system):
    """Spot-check one transmit row against eq. Bellman_eqn for (n, n_e) = (2, 5), N = 7."""
    lam, lam_e = 0.6, 0.3
    m = known_model(paper_system, Channel(lam, lam_e), N=7)
    s = 2 * 8 + 5
    row = m.P[[2 * s + 1]].toarray().ravel()
    expect = np.zeros(64)
    expect[0] += lam * lam_e  # (0, 0)
    expect[0 * 8 + 6] += lam * (1 - lam_e)  # (0, n_e + 1)
    expect[3 * 8 + 0] += (1 - lam) * lam_e  # (n + 1, 0)
    expect[3 * 8 + 6] += (1 - lam) * (1 - lam_e)  # (n + 1, n_e + 1)
    np.testing.assert_allclose(row, expect, atol=1e-16)
    wait = m.P[[2 * s]].toarray().ravel()
    assert wait[3 * 8 + 6] == 1.0


def test_always_transmit_metrics_closed_form(paper_system):
    lam, lam_e = 0.6, 0.7
    m = known_model(paper_system, Channel(lam, lam_e), N=200)
    ev = evaluate_policy(m, np.ones(m.n_states))
    # tail mass (1-lam)^200 times tr f^200 ~ 1e-33: the truncated value is the closed form
    assert ev.metrics["estimation_error"] == pytest.approx(
        geometric_trace(paper_system, lam), rel=1e-12
    )
    assert ev.metrics["eavesdropper_error"] == pytest.approx(
        geometric_trace(paper_system, lam_e), rel=1e-12
    )
    assert ev.metrics["transmission_rate"] == pytest.approx(1.0, abs=1e-14)


def test_always_transmit_information_by_hand(paper_system):
    """Under always-transmit the pre-decision n_e is geometric, P(n_e = j) = lam_e (1-lam_e)^j
    (truncated at N, mass (1-lam_e)^N at N), and E[I] = lam_e sum_j P(j) (ld f^{j+1} - ld P)/2
    with the clipped index (docs/conventions.md). Log-dets from 60-digit mpmath."""
    lam_e, N = 0.6, 25
    m = known_model(paper_system, Channel(0.6, lam_e), N=N)
    ev = evaluate_policy(m, np.ones(m.n_states))
    mp.mp.dps = 60
    A = mp.matrix(paper_system.A.tolist())
    X = mp.matrix(paper_system.P_bar.tolist())
    ld = []
    for _ in range(N + 1):
        ld.append(mp.log(mp.det(X)))
        X = A * X * A.T + mp.eye(2)
    probs = [lam_e * (1 - lam_e) ** j for j in range(N)] + [(1 - lam_e) ** N]
    expect = sum(p * lam_e * (ld[min(j + 1, N)] - ld[0]) / 2 for j, p in enumerate(probs))
    assert ev.metrics["information"] == pytest.approx(float(expect), rel=1e-13)


def test_large_model_builds(paper_system, channel):
    assert known_model(paper_system, channel, N=300).n_states == 90_601


@pytest.mark.parametrize("N", [0, -3, 2.5, True, "10"])
def test_bad_truncation(paper_system, channel, N):
    with pytest.raises(InputError, match="model.truncation"):
        known_model(paper_system, channel, N)


def test_numpy_integer_truncation_and_bad_arguments(paper_system, channel):
    assert known_model(paper_system, channel, np.int64(4)).n_states == 25
    with pytest.raises(InputError, match="system must be a System"):
        known_model("sys", channel, 5)
    with pytest.raises(InputError, match="channel must be a Channel"):
        known_model(paper_system, (0.6, 0.6), 5)
