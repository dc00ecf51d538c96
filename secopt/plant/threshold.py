r"""Exact long-run metrics of threshold policies, without truncation.

The policy "transmit iff :math:`n \ge T`" (proof of Theorem 3.4 (infinite_horizon_unbounded_thm); :math:`T = 0` is "always transmit") ignores the
eavesdropper, so its metrics are the same for the known and the unknown eavesdropper.

Receiver
    With the post-decision counter :math:`m` (:math:`P_{k|k} = f^m(\bar P)`), the
    stationary law is :math:`\pi(j) = \pi_0` for :math:`j \le T` and
    :math:`\pi_0 (1-\lambda)^{j-T}` beyond, with :math:`\pi_0 = \lambda/(1 + \lambda T)`; the
    transmission rate is :math:`1/(1+\lambda T)`.

Eavesdropper
    Transmissions are driven by the lumped receiver chain :math:`Z \in \{0, \dots, T-1,
    {\ge}T\}` (transmit in :math:`{\ge}T`). With :math:`\bar P(z, z')` the probability
    of moving :math:`z \to z'` *without* a successful eavesdrop and :math:`a(z')` the
    stationary flow into :math:`z'` *with* one, the matrix generating function
    :math:`Y_z = \sum_j P(Z = z, m_e = j)\, X^j` solves

    .. math:: Y_{z'} = a(z')\, I + \sum_z \bar P(z, z')\, Y_z X.

    Here :math:`X` is the augmented Kronecker matrix
    :math:`\begin{bmatrix} A\otimes A & \mathrm{vec}\,Q \\ 0 & 1\end{bmatrix}`, whose powers
    carry :math:`f^j(\bar P) = A^j \bar P A^{jT} + \sum_{m<j} A^m Q A^{mT}`. The same
    function of the receiver's counter gives ``estimation_error``, a check against the
    closed form above. The series converges iff :math:`\rho(\bar P)\,\rho(A)^2 < 1`;
    otherwise the expectation is infinite and is reported as ``inf`` with that reason.
    The paper's sufficient condition for divergence, eq. (14) (lambda_e_condition_infinite_horizon)
    :math:`\lambda_e < 1 - 1/(\lambda \rho(A)^{2(T+1)})`, is reported beside it.

Information
    :math:`E[I] = \lambda_e \sum_j P(m_e^- = j, Z = {\ge}T)\, \tfrac12(\log\det f^{j+1}(\bar P) -
    \log\det\bar P)` with the pre-decision eavesdropper counter :math:`m_e^-`. The
    probabilities decay like :math:`\rho(\bar P)^j` and the log-det grows linearly
    (Lemma 5.3 (infinite_horizon_upper_bound_lemma)), so the series always converges. It is
    summed until the remaining mass times the largest possible term is below 1e-16 of
    the sum.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from secopt.base import validate
from secopt.plant.channel import Channel
from secopt.plant.metrics import PAPER_METRICS
from secopt.plant.system import System

__all__ = ["ThresholdEvaluation", "evaluate_threshold", "min_threshold_unbounded"]


@dataclasses.dataclass(frozen=True)
class ThresholdEvaluation:
    """Exact metrics of "transmit iff n >= T" (``math.inf`` where infinite).

    Attributes
    ----------
    metrics : dict
    reasons : dict
        For each infinite metric, the condition that fails.
    paper_condition : dict
        Eq. (14) (lambda_e_condition_infinite_horizon) at this T: whether it holds (it is
        sufficient for ``eavesdropper_error = inf``) and the smallest T for which it does.
    """

    T: int
    metrics: dict
    reasons: dict
    paper_condition: dict


def min_threshold_unbounded(system: System, channel: Channel, t_max: int = 10_000) -> int | None:
    """Smallest ``t`` with ``lambda_e < 1 - 1/(lambda rho(A)^(2(t+1)))``, eq. (14)
    (lambda_e_condition_infinite_horizon): from that ``t`` on, "transmit iff n >= t" has
    ``E[tr P_e] = inf`` (proof of Theorem 3.4, infinite_horizon_unbounded_thm). ``None`` for
    a stable ``A`` or beyond ``t_max``.

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> min_threshold_unbounded(s, Channel(0.6, 0.6))
    2
    """
    rho = system.spectral_radius
    if rho <= 1.0:
        return None
    lam, lam_e = channel.reception, channel.eavesdrop
    # log form avoids overflow: need (t+1) * 2 log rho > -log(lam (1 - lam_e))
    need = -math.log(lam * (1.0 - lam_e)) / (2.0 * math.log(rho))
    t = max(0, math.floor(need))  # smallest integer with t + 1 > need
    while t + 1 <= need:
        t += 1
    return t if t <= t_max else None


def _aug(system: System) -> tuple[np.ndarray, np.ndarray]:
    A, Q = system.A, system.Q
    d = A.size
    X = np.zeros((d + 1, d + 1))
    X[:d, :d] = np.kron(A, A)
    X[:d, d] = Q.reshape(-1)
    X[d, d] = 1.0
    v = np.r_[system.P_bar.reshape(-1), 1.0]
    return X, v


def _trace_of(system: System, y: np.ndarray) -> float:
    nx = system.nx
    return float(np.trace(y[: nx * nx].reshape(nx, nx)))


def _power_and_sum(X: np.ndarray, T: int) -> tuple[np.ndarray, np.ndarray]:
    """``(X^T, sum_{z<T} X^z)`` by repeated squaring of ``[[X, I], [0, I]]`` (whose T-th
    power is ``[[X^T, S_T], [0, I]]``): ``O(log T)`` products, for any T."""
    d = X.shape[0]
    B = np.block([[X, np.eye(d)], [np.zeros((d, d)), np.eye(d)]])
    R = np.eye(2 * d)
    while T:
        if T & 1:
            R = R @ B
        T >>= 1
        if T:
            B = B @ B
    return R[:d, :d], R[:d, d:]


def _no_eavesdrop_radius(lam: float, lam_e: float, T: int) -> float:
    """Spectral radius r of the lumped chain without an eavesdrop, ``Pbar``: its cycles
    through ``>=T`` are the self-loop (weight c = (1-lam_e)(1-lam), length 1) and the
    reset loop (b = (1-lam_e) lam, length T+1), so r is the root in (0, 1) of
    ``c/r + b/r^(T+1) = 1`` (bisection in log form; T = 0: r = 1 - lam_e)."""
    c, b = (1.0 - lam_e) * (1.0 - lam), (1.0 - lam_e) * lam
    if T == 0:
        return c + b
    lo, hi = c, 1.0
    for _ in range(200):
        r = 0.5 * (lo + hi)
        excess = c / r + math.exp(min(math.log(b) - (T + 1) * math.log(r), 700.0)) - 1.0
        lo, hi = (r, hi) if excess > 0 else (lo, r)
        if hi - lo <= 1e-16:
            break
    return 0.5 * (lo + hi)


def evaluate_threshold(system: System, channel: Channel, T: int) -> ThresholdEvaluation:
    """Exact metrics of the threshold policy ``T`` (module docstring); the cost does not
    grow with T (repeated squaring and closed forms in T).

    Raises
    ------
    InputError
        If ``T`` exceeds :attr:`System.largest_counter` (``tr f^T(P_bar)`` would overflow).

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> ev = evaluate_threshold(s, Channel(0.6, 0.6), 1)
    >>> round(ev.metrics["transmission_rate"], 6)
    0.625
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", Channel)
    T = validate.integer(T, "threshold T", minimum=0)
    system.check_counter(T, "threshold T")
    lam, lam_e = channel.reception, channel.eavesdrop
    rho2 = system.spectral_radius**2
    X, v = _aug(system)
    d1 = X.shape[0]
    XT, ST = _power_and_sum(X, T)
    metrics, reasons = {}, {}
    metrics["transmission_rate"] = 1.0 / (1.0 + lam * T)

    # receiver: pi0 [sum_{j<=T} f^j + sum_{i>=1} q^i f^{T+i}], q = 1 - lam
    q = 1.0 - lam
    pi0 = lam / (1.0 + lam * T)
    if q * rho2 >= 1.0:
        metrics["estimation_error"] = math.inf
        reasons["estimation_error"] = (
            f"(1 - reception) rho(A)^2 = {q * rho2:.6g} >= 1 (eq. (13) (stability_condition) fails)"
        )
    else:
        head = ST @ v + XT @ v  # sum_{j<=T} X^j v
        tail_vec = np.linalg.solve(np.eye(d1) - q * X, q * (X @ (XT @ v)))
        metrics["estimation_error"] = pi0 * (_trace_of(system, head) + _trace_of(system, tail_vec))

    # eavesdropper: generating function of the lumped chain Z = 0..T-1, >=T. With
    # c = P(stay in >=T, no eavesdrop), b = P(>=T -> 0, no eavesdrop) and the flows a_T, a_0
    # into >=T and 0 with an eavesdrop: Y_z = Y_0 X^z (z < T), Y_0 = a_0 I + b Y_T X and
    # Y_T (I - c X - b X^(T+1)) = a_T I + a_0 X^T (all are functions of X, so they commute).
    c, b = (1.0 - lam_e) * (1.0 - lam), (1.0 - lam_e) * lam
    p_transmit = pi0 / lam  # P(n >= T)
    a_T, a_0 = p_transmit * lam_e * (1.0 - lam), p_transmit * lam_e * lam
    # finite iff r rho(A)^2 < 1, r the root of c/r + b/r^(T+1) = 1: iff c rho^2 + b rho^(2(T+1)) < 1
    log_reset = math.log(b) + (T + 1) * math.log(rho2) if rho2 > 0 else -math.inf
    growth = c * rho2 + math.exp(min(log_reset, 700.0))
    rho_bar = _no_eavesdrop_radius(lam, lam_e, T)
    if growth >= 1.0:
        metrics["eavesdropper_error"] = math.inf
        reasons["eavesdropper_error"] = (
            f"rho(P_no-eavesdrop) rho(A)^2 = {rho_bar * rho2:.6g} >= 1: E[tr P_e] diverges"
        )
    else:
        D = np.eye(d1) - c * X - b * (X @ XT)
        Y_T = np.linalg.solve(D, a_T * np.eye(d1) + a_0 * XT)
        Y_0 = a_0 * np.eye(d1) + b * (Y_T @ X)
        G = Y_0 @ ST + Y_T
        metrics["eavesdropper_error"] = _trace_of(system, G @ v)

    # information: pre-decision eaves counter at transmit states
    metrics["information"] = _information(system, c, b, a_T, a_0, lam_e, T, rho_bar)
    t_star = min_threshold_unbounded(system, channel)
    paper = {
        "holds": bool(t_star is not None and T >= t_star),
        "min_T": t_star,
        "statement": "lambda_e < 1 - 1/(lambda rho(A)^(2(T+1))) implies E[tr P_e] = inf",
    }
    return ThresholdEvaluation(T, {m: metrics[m] for m in PAPER_METRICS}, reasons, paper)


def _information(system, c, b, a_T, a_0, lam_e, T, rho_bar) -> float:
    """``lam_e sum_j u_j h(j+1)`` with ``h(j) = (ld f^j - ld P_bar)/2`` and ``u_j`` the
    probability of being in ``>=T`` with the eavesdropper's counter at j (post-decision).

    ``u`` follows the recurrence ``u_j = c u_(j-1) + b u_(j-T-1) + a_T [j=0] + a_0 [j=T]``
    (generating function ``(a_T + a_0 x^T)/(1 - c x - b x^(T+1))``, so ``sum u_j`` and
    ``sum (j+1) u_j`` are closed forms). The terms are summed while the covariance chain is
    representable; beyond, ``h`` is affine to double precision on every system whose chain
    settles (its last half is checked), and the rest of the series is that affine function
    against the closed-form moments. Otherwise (a marginally stable ``A``, where ``h`` grows
    like a logarithm) the series is summed until the remaining mass times the largest
    possible term is below 1e-16 of the sum, as before."""
    top = system.largest_counter
    length = min(top, 4000) if top is not None else 4000
    chain = system.chain(length)
    half = 0.5 * (chain.logdet - chain.logdet[0])
    J = half.size - 1  # terms j = 0 .. J-1 use h(1) .. h(J)
    u = _occupation(c, b, a_T, a_0, T, J)
    total = float(u @ half[1:])
    mass, moment = float(u.sum()), float(u @ np.arange(1, J + 1))
    # closed-form moments of u: U(1) and U'(1) + U(1)
    denom = 1.0 - c - b  # = lam_e
    all_mass = (a_T + a_0) / denom
    all_moment = all_mass + (a_0 * T * denom + (a_T + a_0) * (c + b * (T + 1))) / denom**2
    rest_mass = max(all_mass - mass, 0.0)
    rest_moment = max(all_moment - moment, 0.0)
    k = np.arange(J // 2, J + 1)
    slope = float(half[J] - half[J - 1])
    offset = float(half[J] - slope * J)
    misfit = float(np.max(np.abs(half[k] - (slope * k + offset))))
    if rest_mass == 0.0 or rest_mass * misfit <= 1e-15 * max(abs(total), 1e-300):
        return float(lam_e * (total + slope * rest_moment + offset * rest_mass))
    # h not affine (a marginally stable A): sum on, the chain extended, until the remaining
    # mass times the largest possible term is below 1e-16 of the sum
    while J < 2_000_000:
        J *= 2
        half = 0.5 * (system.chain(J).logdet - chain.logdet[0])
        u = _occupation(c, b, a_T, a_0, T, J)
        total = float(u @ half[1:])
        rest = max(all_mass - float(u.sum()), 0.0)
        growth = max(float(half[J] - half[J - 1]), 0.0)
        if rest * (half[J] + growth / max(1e-300, 1.0 - rho_bar)) <= 1e-16 * max(total, 1e-300):
            break
    return float(lam_e * total)


def _occupation(c, b, a_T, a_0, T, J) -> np.ndarray:
    """``u_0 .. u_(J-1)`` of the recurrence in :func:`_information` (vectorised in blocks of
    T + 1 terms, within which the reset term only reaches back a whole block)."""
    u = np.zeros(J)
    if J == 0:
        return u
    lag = T + 1
    powers = c ** np.arange(min(lag, J))
    carry = 0.0  # u_(start-1)
    for start in range(0, J, lag):
        stop = min(start + lag, J)
        n = stop - start
        src = np.zeros(n)
        if start >= lag:
            src += b * u[start - lag : stop - lag]
        if start == 0:
            src[0] += a_T
        if start <= T < stop:
            src[T - start] += a_0
        # u_i = c u_(i-1) + src_i within the block: a discounted cumulative sum
        block = np.convolve(src, powers[:n])[:n] if n > 1 else src.copy()
        block += carry * c ** np.arange(1, n + 1)
        u[start:stop] = block
        carry = block[-1]
    return u
