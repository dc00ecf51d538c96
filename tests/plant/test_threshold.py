"""Exact metrics of threshold policies without truncation (closed forms, truncated limits)."""

import math

import numpy as np
import pytest

from secopt import Channel, InputError, System, evaluate_policy, known_model, unknown_model
from secopt.plant.threshold import evaluate_threshold
from tests.helpers import geometric_trace, lumped_threshold_reference


def test_always_transmit_closed_form(paper_system):
    """T = 0: both counters geometric; E[tr f^j], j ~ Geom(p), by the Kronecker resolvent
    (test_known's hand derivation); rate 1; information by the truncated chain at N = 200."""
    ev = evaluate_threshold(paper_system, Channel(0.6, 0.7), 0)
    assert ev.metrics["estimation_error"] == pytest.approx(
        geometric_trace(paper_system, 0.6), rel=1e-12
    )
    assert ev.metrics["eavesdropper_error"] == pytest.approx(
        geometric_trace(paper_system, 0.7), rel=1e-12
    )
    assert ev.metrics["transmission_rate"] == 1.0


@pytest.mark.parametrize(
    "lams, T", [((0.6, 0.8), 1), ((0.6, 0.8), 2), ((0.9, 0.5), 1), ((0.9, 0.7), 3), ((0.6, 0.6), 0)]
)
def test_exact_equals_truncated_limit(paper_system, lams, T):
    """Finite cases: the truncated chain's value converges to the exact one as N grows."""
    ch = Channel(*lams)
    ex = evaluate_threshold(paper_system, ch, T).metrics
    errs = []
    for N in (40, 80, 160):
        m = known_model(paper_system, ch, N)
        tv = evaluate_policy(m, (m.layout.coordinate("n") >= T).astype(float)).metrics
        errs.append(max(abs(tv[k] - ex[k]) / abs(ex[k]) for k in ex))
    assert errs[-1] < 1e-6 and errs[-1] <= errs[0]


def test_divergent_case_inf_while_truncation_grows(paper_system):
    """T = 2, lambda = lambda_e = 0.6: the paper's condition holds (t* = 2), E[tr P_e] = inf;
    the truncated values grow without bound with N."""
    ch = Channel(0.6, 0.6)
    ev = evaluate_threshold(paper_system, ch, 2)
    assert (
        math.isinf(ev.metrics["eavesdropper_error"])
        and "diverges" in ev.reasons["eavesdropper_error"]
    )
    assert ev.paper_condition["holds"] and ev.paper_condition["min_T"] == 2
    vals = []
    for N in (20, 40, 80):
        m = known_model(paper_system, ch, N)
        vals.append(
            evaluate_policy(m, (m.layout.coordinate("n") >= 2).astype(float)).metrics[
                "eavesdropper_error"
            ]
        )
    assert vals[0] * 10 < vals[1] and vals[1] * 10 < vals[2]  # x27 per doubling here


def test_unknown_model_gives_same_threshold_metrics(paper_system):
    """The threshold policy ignores the eavesdropper: both truncated models give the same
    metrics at the same N, and the receiver's metric tends to the exact value."""
    ch = Channel(0.7, 0.5)
    mu, mk = unknown_model(paper_system, ch, 12), known_model(paper_system, ch, 12)
    tu = evaluate_policy(mu, (mu.layout.coordinate("n") >= 1).astype(float)).metrics
    tk = evaluate_policy(mk, (mk.layout.coordinate("n") >= 1).astype(float)).metrics
    for k in ("estimation_error", "transmission_rate"):
        assert tu[k] == pytest.approx(tk[k], rel=1e-12)
    ex = evaluate_threshold(paper_system, ch, 1).metrics
    assert tu["estimation_error"] == pytest.approx(ex["estimation_error"], rel=1e-3)


def test_rate_closed_form(paper_system, channel):
    """Receiver renewal: a cycle is T waits then a geometric number of transmissions with
    mean 1/lambda, so the rate is (1/lambda) / (T + 1/lambda) = 1/(1 + lambda T)."""
    for T in (0, 1, 4):
        ev = evaluate_threshold(paper_system, channel, T)
        assert ev.metrics["transmission_rate"] == pytest.approx(
            1 / (1 + channel.reception * T), rel=1e-15
        )


def test_paper_table_estimation_error_within_monte_carlo(paper_system):
    """Table Pk_Pek_table_infinite_horizon, lambda = 0.6: the paper's Monte Carlo values are
    within a few percent of the exact ones (MC of an infinite-variance quantity)."""
    paper = {1: 5.59, 2: 7.53, 3: 10.76, 4: 15.36, 5: 23.57, 6: 35.07}
    for T, v in paper.items():
        ex = evaluate_threshold(paper_system, Channel(0.6, 0.6), T).metrics["estimation_error"]
        assert abs(ex - v) / ex < 0.03, T


STABLE = dict(A=[[0.9, 0.2], [0.0, 0.5]], C=[[1.0, 0.0]], Q=np.eye(2), R=[[1.0]])


NILPOTENT = dict(A=[[0.0, 1.0], [0.0, 0.0]], C=[[1.0, 0.0]], Q=np.eye(2), R=[[1.0]])


@pytest.mark.parametrize(
    "system_kw", [None, STABLE, NILPOTENT, dict(A=[[1.0]], C=[[1.0]], Q=[[1.0]], R=[[1.0]])]
)
@pytest.mark.parametrize("lams", [(0.6, 0.6), (0.6, 0.8), (0.9, 0.3), (0.3, 0.9)])
@pytest.mark.filterwarnings("ignore:A.T Q.-1 A is ill-conditioned:RuntimeWarning")  # nilpotent A
def test_closed_forms_in_t_equal_the_lumped_chain(paper_system, system_kw, lams):
    """The closed forms in T (repeated squaring, the two-cycle generating function, the
    occupation recurrence with its affine tail) against the lumped chain Z = 0..T-1, >=T
    solved as a (T+1) d^2 linear system (tests/helpers.py), for T = 0..8, on the paper's
    unstable system, a stable one, a nilpotent one (rho(A) = 0) and a marginal one (rho(A) = 1, where log det grows like
    a logarithm and the series is summed term by term)."""
    system = paper_system if system_kw is None else System(**system_kw)
    ch = Channel(*lams)
    for T in range(9):
        exact = evaluate_threshold(system, ch, T).metrics
        ref = lumped_threshold_reference(system, ch, T)
        for m, v in ref.items():
            if math.isinf(v):
                assert math.isinf(exact[m]), (T, m)
            else:
                assert exact[m] == pytest.approx(v, rel=1e-12, abs=1e-300), (T, m)


def test_cost_does_not_grow_with_t():
    """T = 10^11 on a stable system: the policy (almost) never transmits, so E[tr P] is the
    trace of the open-loop fixed point P = A P A^T + Q (solved here by scipy's Lyapunov
    solver) up to the O(1/T) share of the transmitting cycle; the rate is 1/(1 + lam T)."""
    from scipy.linalg import solve_discrete_lyapunov

    system = System(**STABLE)
    ev = evaluate_threshold(system, Channel(0.6, 0.5), 99_999_999_999)
    P_open = solve_discrete_lyapunov(system.A, system.Q)
    assert ev.metrics["estimation_error"] == pytest.approx(np.trace(P_open), rel=1e-9)
    assert ev.metrics["transmission_rate"] == pytest.approx(1 / (1 + 0.6 * 99_999_999_999))
    assert 0 < ev.metrics["information"] < 1e-10


def test_threshold_beyond_the_representable_counter_is_refused(paper_system):
    """tr f^T(P_bar) grows like 1.31^(2T) on the paper's system; beyond T = 1255 it passes
    1e300 (System.largest_counter), so the threshold is refused by name, before any work."""
    with pytest.raises(InputError, match="threshold T = 1,256 exceeds 1,255"):
        evaluate_threshold(paper_system, Channel(0.6, 0.6), 1256)
