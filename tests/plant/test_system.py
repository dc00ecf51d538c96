"""System model: steady state against the paper, DARE residual, f/g, accurate log-dets."""

import mpmath as mp
import numpy as np
import pytest

from secopt import InputError, System
from tests.conftest import PAPER


def _mp_chain(n_max, dps=250, Q=None):
    """Independent reference: P_bar by iterating the Riccati recursion in 250-digit
    arithmetic (it converges geometrically), then f^n(P_bar) and det in mpmath."""
    mp.mp.dps = dps
    A = mp.matrix([[mp.mpf("1.2"), mp.mpf("0.2")], [mp.mpf("0.3"), mp.mpf("0.8")]])
    C = mp.matrix([[1, 1]])
    Q = mp.eye(2) if Q is None else mp.matrix(Q)
    R = mp.matrix([[1]])
    P = mp.eye(2)
    for _ in range(1500):
        S = C * P * C.T + R
        P = A * P * A.T + Q - A * P * C.T * S**-1 * C * P * A.T
    S = C * P * C.T + R
    X = P - P * C.T * S**-1 * C * P
    out = []
    for _ in range(n_max + 1):
        out.append((X[0, 0] + X[1, 1], mp.log(mp.det(X))))
        X = A * X * A.T + Q
    return out


def test_p_bar_matches_paper(paper_system):
    # Section VII: P_bar = [[1.3411, -0.8244], [-0.8244, 1.0919]]
    np.testing.assert_allclose(
        np.round(paper_system.P_bar, 4), [[1.3411, -0.8244], [-0.8244, 1.0919]], atol=0
    )


def test_dare_residual_and_riccati_fixed_point(paper_system):
    assert paper_system.dare_residual < 1e-13
    # P_prior is the fixed point of the Riccati map g (Section VI)
    np.testing.assert_allclose(
        paper_system.g(paper_system.P_prior), paper_system.P_prior, rtol=1e-12
    )
    # f(P_bar) = A P_bar A' + Q by definition; P_prior = f(P_bar) in steady state
    np.testing.assert_allclose(paper_system.f(paper_system.P_bar), paper_system.P_prior, rtol=1e-12)


def test_logdet_and_trace_against_high_precision(paper_system):
    ref = _mp_chain(300)
    chain = paper_system.chain(300)
    for n, (tr, ld) in enumerate(ref):
        assert abs(chain.logdet[n] - float(ld)) <= 1e-12 * abs(float(ld)), n
        assert abs(chain.trace[n] - float(tr)) <= 1e-12 * float(tr), n


def test_logdet_with_a_singular_process_noise_against_high_precision():
    """Q = [[1, 1], [1, 1]] (rank one, allowed: Q >= 0) has no inverse, which the
    determinant-lemma recursion needs; the square-root propagation with an eigenvalue
    factor of Q takes over. Checked against 250-digit f^n(P_bar) up to n = 200 (it raised
    LinAlgError in solve, evaluate and simulate)."""
    s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1.0, 1.0]], Q=[[1.0, 1.0], [1.0, 1.0]], R=[[1.0]])
    ref = _mp_chain(200, Q=[[1, 1], [1, 1]])
    chain = s.chain(200)
    for n, (tr, ld) in enumerate(ref):
        assert abs(chain.logdet[n] - float(ld)) <= 1e-11 * max(1.0, abs(float(ld))), n
        assert abs(chain.trace[n] - float(tr)) <= 1e-12 * float(tr), n


@pytest.mark.parametrize("eps", [1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12])
def test_logdet_increments_keep_their_digits_whatever_cond_q(eps):
    """Q = V diag(1, eps) V^T (V a rotation by 0.5 rad) on the paper's A, C, R: every
    increment log det f^(n+1)(P_bar) - log det f^n(P_bar), n < 120, against 60-digit
    arithmetic started from the same double P_bar. The Q^-1 recursion lost cond(Q) ulps
    (1.9e-8 relative at eps = 1e-8), and blamed a singular A for it below 1e-8."""
    import warnings

    from secopt.plant.covariance import _logdet_increments

    V = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    Q = V @ np.diag([1.0, eps]) @ V.T
    Q = (Q + Q.T) / 2
    s = System(A=PAPER["A"], C=PAPER["C"], Q=Q, R=PAPER["R"])
    X = [s.P_bar]
    for _ in range(120):
        Xn = s.A @ X[-1] @ s.A.T + s.Q
        X.append((Xn + Xn.T) / 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        inc = _logdet_increments(s.A, s.Q, np.array(X))
    mp.mp.dps = 60
    A, Qm, Xm = mp.matrix(s.A.tolist()), mp.matrix(s.Q.tolist()), mp.matrix(s.P_bar.tolist())
    before = mp.log(mp.det(Xm))
    for n in range(120):
        Xm = A * Xm * A.T + Qm
        after = mp.log(mp.det(Xm))
        ref = float(after - before)
        assert abs(inc[n] - ref) <= 2e-13 * abs(ref), (n, inc[n], ref)
        before = after


def test_plain_slogdet_is_not_enough(paper_system):
    """The reason for the increment recursion: slogdet loses digits by n = 60."""
    ref = _mp_chain(60)
    X = paper_system.chain(60).matrices[60]
    assert abs(np.linalg.slogdet(X)[1] - float(ref[60][1])) > 1e-6


def test_spectral_radius_and_stability_condition(paper_system):
    # eigenvalues of A: 1 +- sqrt(0.1)
    assert paper_system.spectral_radius == pytest.approx(1 + np.sqrt(0.1), rel=1e-14)
    assert paper_system.critical_reception() == pytest.approx(1 - 1 / (1 + np.sqrt(0.1)) ** 2)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(A=[[1.0, 2.0, 3.0]]), "system.A must be square, found shape (1, 3)"),
        (dict(C=[[1.0, 1.0, 1.0]]), "system.C must have 2 columns"),
        (dict(Q=[[1.0, 0.5], [0.0, 1.0]]), "system.Q must be symmetric"),
        (dict(Q=[[1.0, 2.0], [2.0, 1.0]]), "system.Q must be positive semidefinite"),
        (dict(Q=np.eye(3)), "system.Q must have shape (2, 2)"),
        (dict(R=[[-1.0]]), "system.R must be positive definite"),
        (dict(R=np.eye(2)), "system.R must have shape (1, 1)"),
        (dict(A=[[0.8, 0.0], [0.0, 1.2]], C=[[1.0, 0.0]]), "must be detectable"),
        (dict(A=[[np.nan, 0], [0, 1]]), "system.A must have finite entries"),
        (dict(A="abc"), "system.A must be a real matrix"),
    ],
)
def test_bad_matrices_name_the_argument(change, message):
    with pytest.raises(InputError) as exc:
        System(**{**PAPER, **change})
    assert message in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_stable_unobservable_mode_is_detectable():
    System(A=[[1.2, 0.0], [0.0, 0.8]], C=[[1.0, 0.0]], Q=np.eye(2), R=[[1.0]])


def test_checks_do_not_depend_on_units():
    """Scaling Q and R by alpha scales every covariance by alpha (the DARE is homogeneous),
    so E[tr P] / alpha and the information (a log-det ratio) of a threshold policy are the
    same at alpha = 1e-15, 1 and 1e12; A = [[1e40]] is detectable with C = [[1]] (the PBH
    test scales each block)."""
    from secopt import Channel, evaluate_threshold

    A = [[1.2, 0.2], [0.3, 0.8]]
    values = []
    for alpha in (1e-15, 1.0, 1e12):
        s = System(A=A, C=[[1.0, 1.0]], Q=alpha * np.eye(2), R=[[alpha]])
        m = evaluate_threshold(s, Channel(0.6, 0.6), 1).metrics
        values.append((m["estimation_error"] / alpha, m["information"]))
    for v in values[1:]:
        assert v == pytest.approx(values[0], rel=1e-12)
    assert System(A=[[1e40]], C=[[1.0]], Q=[[1.0]], R=[[1.0]]).spectral_radius == 1e40


def test_singular_process_noise_is_a_model_when_stabilizable():
    """Q = diag(1, 0): noise enters the first state only. With A = [[1.2, 0.2], [0.3, 0.8]]
    the second state is driven through A[1, 0] = 0.3, so (A, Q^(1/2)) is stabilizable (and
    even controllable) and P_bar is positive definite. With A = diag(1.2, 0.8) and noise on
    the second state only, the unstable mode 1.2 gets none: not stabilizable."""
    s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1.0, 1.0]], Q=[[1.0, 0.0], [0.0, 0.0]], R=[[1.0]])
    assert np.all(np.linalg.eigvalsh(s.P_bar) > 0)
    with pytest.raises(InputError, match=r"stabilizable, found uncontrollable eigenvalue\(s\) 1.2"):
        System(A=[[1.2, 0.0], [0.0, 0.8]], C=[[1.0, 1.0]], Q=[[0.0, 0.0], [0.0, 1.0]], R=[[1.0]])
    # stable mode 0.5 without noise: P_bar is singular and the metrics need it definite
    quiet = System(
        A=[[1.2, 0.0], [0.0, 0.5]], C=[[1.0, 1.0]], Q=[[1.0, 0.0], [0.0, 0.0]], R=[[1.0]]
    )
    with pytest.raises(InputError, match="P_bar is singular"):
        _ = quiet.P_bar


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(Q=[[1e308, 0.0], [0.0, 1e308]]), "system.Q entries must be at most 1e\\+150"),
        (dict(A=[[1e200, 0.0], [0.0, 1.0]]), "system.A entries must be at most"),
        (dict(Q=[[0.0, 0.0], [0.0, 0.0]]), "system.Q must be positive semidefinite and not zero"),
        (dict(R=[[1e-20]]), "P_bar is singular in double precision"),
        (dict(Q=1e-15 * np.eye(2)), None),
    ],
)
def test_extreme_magnitudes(change, message):
    """Entries whose products overflow are refused by name; a tiny Q is a model (its P_bar
    has eigenvalues 1.9e-15 and O(1): the unstable mode needs the measurement whatever Q);
    R = 1e-20 against Q = I makes P_bar singular in double precision (the measured
    direction is known to 1e-20), which is said, not computed with."""
    kw = dict(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1.0, 1.0]], Q=np.eye(2), R=[[1.0]]) | change
    if message is None:
        assert np.all(np.linalg.eigvalsh(System(**kw).P_bar) > 0)
    else:
        with pytest.raises(InputError, match=message):
            _ = System(**kw).P_bar


def test_riccati_without_a_finite_solution_is_an_input_error():
    with pytest.raises(InputError, match="Riccati equation has no finite stabilizing solution"):
        _ = System(A=[[1e100]], C=[[1.0]], Q=[[1.0]], R=[[1.0]]).P_prior


@pytest.mark.parametrize("A", [[[0.0]], [[1e-300]]], ids=["zero", "1e-300"])
def test_a_zero_or_vanishing_A_is_a_model(A):
    """A = 0 (or a spectral radius whose square underflows) raised ZeroDivisionError in the
    stability condition 1 - 1/rho(A)^2: every reception stabilises (-inf). Hand derivation
    with C = Q = R = 1: P_bar = Q - Q (Q + R)^-1 Q = 1/2, and f^n(P_bar) = Q = 1 for n >= 1,
    so always transmitting at reception 0.6 gives E[tr P] = 0.6 * 1/2 + 0.4 * 1 = 0.7."""
    from secopt import Channel, evaluate_threshold

    s = System(A=A, C=[[1.0]], Q=[[1.0]], R=[[1.0]])
    assert s.critical_reception() == -np.inf
    with pytest.warns(RuntimeWarning, match="square-root propagation"):
        ev = evaluate_threshold(s, Channel(0.6, 0.5), 0)
    assert ev.metrics["estimation_error"] == pytest.approx(0.7, rel=1e-14)


def test_a_nilpotent_A_is_a_model():
    """A = [[0, 1], [0, 0]] (rho = 0): the stability condition holds for every reception."""
    s = System(A=[[0.0, 1.0], [0.0, 0.0]], C=[[1.0, 0.0]], Q=np.eye(2), R=[[1.0]])
    assert s.critical_reception() == -np.inf and not s.is_unstable


def _largest_counter_by_steps(system: System) -> int:
    """The definition, one step at a time: the last n whose f^n(P_bar) is finite with its
    trace at most 1e300, iterating X -> A X A^T + Q (symmetrised) from P_bar."""
    from secopt.plant.system import TRACE_CEILING

    X, n = np.array(system.P_bar), 0
    with np.errstate(over="ignore", invalid="ignore"):
        while True:
            Xn = system.A @ X @ system.A.T + system.Q
            if not (np.all(np.isfinite(Xn)) and np.trace(Xn) <= TRACE_CEILING):
                return n
            X, n = (Xn + Xn.T) / 2, n + 1


@pytest.mark.parametrize("seed", range(12))
def test_largest_counter_equals_stepping_through_every_n(seed):
    """The closed form (repeated squaring of the augmented Kronecker matrix, a binary
    search over n) gives the same n as the step-by-step definition, on random unstable
    systems of dimension 1 to 3 with spectral radius between 1.02 and 3."""
    rng = np.random.default_rng(seed)
    d = 1 + seed % 3
    A = rng.normal(size=(d, d))
    A *= rng.uniform(1.02, 3.0) / max(abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(d, d))
    system = System(A=A, C=rng.normal(size=(1, d)), Q=B @ B.T + 0.1 * np.eye(d), R=[[1.0]])
    assert system.largest_counter == _largest_counter_by_steps(system)


def test_largest_counter_none_for_a_stable_plant():
    assert (
        System(A=[[0.5, 0.1], [0.0, 0.9]], C=[[1, 0]], Q=np.eye(2), R=[[1]]).largest_counter is None
    )
