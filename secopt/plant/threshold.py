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
from secopt.plant.objective import PAPER_METRICS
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


def evaluate_threshold(system: System, channel: Channel, T: int) -> ThresholdEvaluation:
    """Exact metrics of the threshold policy ``T`` (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> ev = evaluate_threshold(s, Channel(0.6, 0.6), 1)
    >>> round(ev.metrics["transmission_rate"], 6)
    0.625
    """
    T = validate.integer(T, "threshold T", minimum=0)
    lam, lam_e = channel.reception, channel.eavesdrop
    rho2 = system.spectral_radius**2
    X, v = _aug(system)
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
        Xp = [v]
        for _ in range(T):
            Xp.append(X @ Xp[-1])
        head = sum(_trace_of(system, y) for y in Xp)
        d1 = X.shape[0]
        tail_vec = np.linalg.solve(np.eye(d1) - q * X, q * (X @ Xp[-1]))  # sum_{i>=1} q^i X^i f^T
        metrics["estimation_error"] = pi0 * (head + _trace_of(system, tail_vec))

    # eavesdropper: lumped chain Z = 0..T-1, T (= ">= T")
    nz = T + 1
    Pz = np.zeros((nz, nz))
    for z in range(T):
        Pz[z, z + 1] = 1.0
    Pz[T, 0] += lam  # accumulate: for T = 0 both moves stay in the single state
    Pz[T, T] += 1.0 - lam
    piz = np.full(nz, pi0)
    piz[T] = pi0 / lam  # P(n >= T)
    succ = np.zeros(nz)
    succ[T] = lam_e  # eavesdrop success probability in each pre-state
    Pbar = (1.0 - succ)[:, None] * Pz
    a = (piz * succ) @ Pz  # stationary flow into z' with a success
    rho_bar = float(np.max(np.abs(np.linalg.eigvals(Pbar))))
    if rho_bar * rho2 >= 1.0:
        metrics["eavesdropper_error"] = math.inf
        reasons["eavesdropper_error"] = (
            f"rho(P_no-eavesdrop) rho(A)^2 = {rho_bar * rho2:.6g} >= 1: E[tr P_e] diverges"
        )
    else:
        d1 = X.shape[0]
        # vec over z of Y_z (row-stacked); Y_{z'} - sum_z Pbar[z,z'] Y_z X = a[z'] I
        M = np.eye(nz * d1 * d1) - np.kron(Pbar.T, np.kron(np.eye(d1), X.T))
        rhs = np.kron(a, np.eye(d1).reshape(-1))
        Y = np.linalg.solve(M, rhs).reshape(nz, d1, d1)
        G = Y.sum(axis=0)
        metrics["eavesdropper_error"] = _trace_of(system, G @ v)

    # information: pre-decision eaves counter at transmit states
    metrics["information"] = _information(system, Pbar, a, lam_e, T, rho_bar)
    t_star = min_threshold_unbounded(system, channel)
    paper = {
        "holds": bool(t_star is not None and T >= t_star),
        "min_T": t_star,
        "statement": "lambda_e < 1 - 1/(lambda rho(A)^(2(T+1))) implies E[tr P_e] = inf",
    }
    return ThresholdEvaluation(T, {m: metrics[m] for m in PAPER_METRICS}, reasons, paper)


def _information(system, Pbar, a, lam_e, T, rho_bar) -> float:
    """lam_e sum_j P(m_e^- = j, Z = T) (ld f^{j+1} - ld P_bar)/2, summed to 1e-16."""
    # post-decision joint law p_j(z) = (a Pbar^j)_z; pre-decision at the next step equals it
    chunk = 256
    total = 0.0
    p = a.copy()
    j0 = 0
    half = np.zeros(0)
    while True:
        if half.size < j0 + chunk + 2:  # grow the chain by doubling, not once per chunk
            chain = system.chain(max(2 * half.size, j0 + chunk + 1))
            half = 0.5 * (chain.logdet - chain.logdet[0])
        for j in range(j0, j0 + chunk):
            total += p[T] * half[j + 1]
            p = p @ Pbar
        j0 += chunk
        rest = p.sum() / max(1e-300, 1.0 - rho_bar)
        slope = max(float(np.max(np.diff(half[: j0 + 2]))), 0.0)
        bound = rest * (half[j0] + slope * (1.0 / max(1e-300, 1.0 - rho_bar)))
        if bound <= 1e-16 * max(total, 1e-300) or j0 > 200_000:
            return float(lam_e * total)
