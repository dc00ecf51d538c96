r"""The covariances :math:`f^n(\bar P)` without a packet, with accurate traces and
log-determinants (:meth:`secopt.plant.system.System.chain` builds and keeps them).

Accuracy of :math:`\log\det f^n(\bar P)`
----------------------------------------
For an unstable :math:`A` the matrix :math:`f^n(\bar P)` becomes nearly rank one (its
condition number grows like :math:`\rho(A)^{2n}`), and ``numpy.linalg.slogdet`` loses all
digits around :math:`n = 60` on the paper's example. With :math:`X_m = f^m(\bar P)`,
:math:`Y_m = X_m^{-1}` and :math:`G = A^T Q^{-1} A`, the matrix determinant lemma gives
the increments

.. math::  \delta_m = \log\det X_{m+1} - \log\det X_m = \log\det Q + \log\det (Y_m + G),

and the Woodbury identity propagates the information matrix

.. math::  Y_{m+1} = Q^{-1} - Q^{-1} A (Y_m + G)^{-1} A^T Q^{-1}.

:math:`Y_m + G \geq G > 0` stays well conditioned when :math:`A` is invertible, so each
increment is accurate to a few ulps and :math:`\log\det f^n(\bar P) = \log\det\bar P +
\sum_{m<n}\delta_m` is a sum of positive terms (:math:`f^n(\bar P)` increases in the
Loewner order). The recursion needs :math:`Q^{-1}` and loses about :math:`\mathrm{cond}(Q)`
ulps per increment, so beyond ``WOODBURY_MAX_COND_Q`` = 100, and for a singular or
ill-conditioned :math:`A` or a singular :math:`Q`, a square-root (QR) propagation of a
Cholesky factor takes over: :math:`[A L_m,\ Q^{1/2}]^T = Q_m R_m` gives
:math:`L_{m+1} = R_m^T` and :math:`\log\det X_{m+1} = 2\sum \log|\mathrm{diag}\,R_m|`, no
inverse of :math:`Q`, accurate to about 100 ulps per increment against 60-digit arithmetic
for any :math:`\mathrm{cond}(Q)` (1e-12 included) and :math:`n \le 200`.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import scipy.linalg as sla

from secopt.base.tolerances import SPD_RTOL

__all__ = ["CovarianceChain"]


def _sqrt_psd(M: np.ndarray) -> np.ndarray:
    """A square root ``S`` with ``S S^T = M`` of a positive semidefinite ``M``."""
    w, V = np.linalg.eigh(M)
    return V * np.sqrt(np.clip(w, 0.0, None))


@dataclasses.dataclass(frozen=True, eq=False)
class CovarianceChain:
    """Covariances :math:`f^n(\\bar P)`, ``n = 0..N``, with accurate summaries.

    Attributes
    ----------
    matrices : (N+1, nx, nx) ndarray
        ``matrices[n] = f^n(P_bar)``.
    trace : (N+1,) ndarray
        ``tr f^n(P_bar)``.
    logdet : (N+1,) ndarray
        ``log det f^n(P_bar)`` (natural log), accurate to ~1e-14 relative.
    logdet_increment : (N,) ndarray
        ``logdet[n+1] - logdet[n]`` computed directly (no cancellation).
    """

    matrices: np.ndarray
    trace: np.ndarray
    logdet: np.ndarray
    logdet_increment: np.ndarray

    @classmethod
    def build(cls, A: np.ndarray, Q: np.ndarray, P_bar: np.ndarray, N: int) -> CovarianceChain:
        """``f^n(P_bar)``, ``n = 0..N``, for the plant ``(A, Q)``."""
        nx = A.shape[0]
        X = np.empty((N + 1, nx, nx))
        X[0] = P_bar
        with np.errstate(over="ignore", invalid="ignore"):  # f^n overflows near n = 1300
            for n in range(N):
                Xn = A @ X[n] @ A.T + Q
                X[n + 1] = (Xn + Xn.T) / 2
            trace = np.einsum("nii->n", X)
        inc = _logdet_increments(A, Q, X)
        logdet = np.empty(N + 1)
        logdet[0] = np.linalg.slogdet(P_bar)[1]
        logdet[1:] = logdet[0] + np.cumsum(inc)
        for arr in (X, trace, logdet, inc):
            arr.setflags(write=False)
        return cls(X, trace, logdet, inc)

    @property
    def N(self) -> int:
        return self.matrices.shape[0] - 1


#: the Woodbury recursion (with Q^-1) is used up to this condition number of Q; its
#: increments lose about cond(Q) ulps (1e-12 relative at 1e4, 2e-8 at 1e8 on the paper's
#: A), the square-root propagation about 100 ulps whatever cond(Q) (tests/plant/test_system.py)
WOODBURY_MAX_COND_Q = 1e2


def _logdet_increments(A: np.ndarray, Q: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``log det X[m+1] - log det X[m]`` for ``m = 0..N-1`` (see module docstring)."""
    N = X.shape[0] - 1
    inc = np.empty(N)
    if N == 0:
        return inc
    w = np.linalg.eigvalsh(Q)
    singular_Q = w.min() <= SPD_RTOL * w.max()
    if not singular_Q and w.max() > WOODBURY_MAX_COND_Q * w.min():
        return _sqrt_increments(A, Q, X)  # Q^-1 would cost cond(Q) ulps in every increment
    if not singular_Q:
        Qi = np.linalg.inv(Q)
        Qi = (Qi + Qi.T) / 2
        G = A.T @ Qi @ A
        G = (G + G.T) / 2
    if not singular_Q and np.linalg.cond(G) < 1e8:
        ldQ = np.linalg.slogdet(Q)[1]
        Y = np.linalg.inv(X[0])
        QiA = Qi @ A
        for m in range(N):
            M = Y + G
            Lm = np.linalg.cholesky((M + M.T) / 2)
            inc[m] = ldQ + 2.0 * np.sum(np.log(np.diag(Lm)))
            Z = sla.cho_solve((Lm, True), QiA.T)
            Y = Qi - QiA @ Z
            Y = (Y + Y.T) / 2
        return inc
    if not singular_Q:
        msg = "A^T Q^-1 A is ill-conditioned (A nearly singular): log det f^n(P_bar) falls "
        msg += "back to a square-root propagation and may lose accuracy for large n"
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
    return _sqrt_increments(A, Q, X)


def _sqrt_increments(A: np.ndarray, Q: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The increments by the square-root (QR) propagation of a Cholesky factor of
    ``X[m]``: ``[A L_m, Q^(1/2)]^T = Q_m R_m`` gives ``L_{m+1} = R_m^T`` (module docstring)."""
    N = X.shape[0] - 1
    inc = np.empty(N)
    Lq = _sqrt_psd(Q)  # any Lq Lq^T = Q: a singular Q needs no inverse
    L = np.linalg.cholesky(X[0])
    prev = 2.0 * np.sum(np.log(np.abs(np.diag(L))))
    for m in range(N):
        R_ = np.linalg.qr(np.hstack([A @ L, Lq]).T, mode="r")
        L = R_.T
        cur = 2.0 * np.sum(np.log(np.abs(np.diag(R_))))
        inc[m] = cur - prev
        prev = cur
    return inc
