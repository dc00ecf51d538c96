r"""Cost sequences of a counter: :math:`\varphi(m)` for the covariance :math:`f^m(\bar P)`.

A metric that depends on a counter does so through one of two sequences:

Trace, :math:`\varphi(m) = \mathrm{tr}\, f^m(\bar P)` (``estimation_error``, ``eavesdropper_error``)
    A linear recurrence: with the augmented Kronecker matrix
    :math:`X = \begin{bmatrix} A\otimes A & \mathrm{vec}\,Q \\ 0 & 1\end{bmatrix}` and
    :math:`v_m = [\mathrm{vec}\, f^m(\bar P);\, 1]`, :math:`v_{m+1} = X v_m` and
    :math:`\varphi(m) = r^T v_m` with :math:`r = [\mathrm{vec}\, I;\, 0]`. It grows like
    :math:`\max(1, \rho(A)^2)^m`; for a stable :math:`A` it tends to :math:`\mathrm{tr}\,P_\infty`,
    :math:`P_\infty = A P_\infty A^T + Q`.

Information, :math:`\varphi(m) = \tfrac12(\log\det f^m(\bar P) - \log\det\bar P)` (``information``)
    Its increments :math:`\tfrac12\delta_m = \tfrac12(\log\det f^{m+1} - \log\det f^m)` are
    computed without cancellation (:mod:`secopt.plant.system`). Since
    :math:`\delta_m = \log\det Q + \log\det(f^m(\bar P)^{-1} + A^T Q^{-1} A)` and
    :math:`f^m(\bar P)` increases in the Loewner order, the increments are non-increasing and
    converge to :math:`\delta_\infty = 2\sum_{|\mu_i| > 1} \log|\mu_i|` (0 for a stable
    :math:`A`): :math:`\varphi` grows at most linearly.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from secopt.plant.covariance import CovarianceChain
from secopt.plant.system import System

__all__ = ["TraceSequence", "InformationSequence"]


class _Chain:
    """The covariance chain of ``system``, extended on demand by doubling."""

    def __init__(self, system: System, chain: CovarianceChain | None = None):
        self.system = system
        self._chain = chain if chain is not None else system.chain(16)

    def upto(self, m: int) -> CovarianceChain:
        if m > self._chain.N:
            self._chain = self.system.chain(max(m, 2 * self._chain.N))
        return self._chain


class TraceSequence:
    """:math:`\\varphi(m) = \\mathrm{tr}\\, f^m(\\bar P)` (module docstring).

    Examples
    --------
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> seq = TraceSequence(s)
    >>> bool(np.isclose(seq.readout @ np.linalg.matrix_power(seq.X, 3) @ seq.state(2), seq.value(5)))
    True
    """

    linear = True

    def __init__(self, system: System, chain: CovarianceChain | None = None):
        self.system = system
        self._chain = _Chain(system, chain)
        A, Q = system.A, system.Q
        d = A.size
        X = np.zeros((d + 1, d + 1))
        X[:d, :d] = np.kron(A, A)
        X[:d, d] = Q.reshape(-1)
        X[d, d] = 1.0
        self.X = X
        self.readout = np.r_[np.eye(system.nx).reshape(-1), 0.0]
        self.growth = max(1.0, system.spectral_radius**2)

    def value(self, m: int) -> float:
        return float(self._chain.upto(m).trace[m])

    def state(self, m: int) -> np.ndarray:
        """:math:`v_m = [\\mathrm{vec}\\, f^m(\\bar P);\\, 1]`."""
        return np.r_[self._chain.upto(m).matrices[m].reshape(-1), 1.0]

    @property
    def limit(self) -> float:
        """:math:`\\lim_m \\varphi(m)`: ``inf`` unless ``A`` is stable."""
        if self.system.spectral_radius >= 1.0:
            return math.inf
        return float(np.trace(sla.solve_discrete_lyapunov(self.system.A, self.system.Q)))


class InformationSequence:
    """:math:`\\varphi(m) = \\tfrac12(\\log\\det f^m(\\bar P) - \\log\\det\\bar P)` (module docstring).

    Examples
    --------
    >>> s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    >>> seq = InformationSequence(s)
    >>> inc = [seq.increment(m) for m in range(40)]
    >>> bool(all(a >= b for a, b in zip(inc, inc[1:])))         # non-increasing increments
    True
    >>> bool(np.isclose(seq.increment_limit, np.log(1 + np.sqrt(0.1))))  # log of the unstable eigenvalue
    True
    """

    linear = False

    def __init__(self, system: System, chain: CovarianceChain | None = None):
        self.system = system
        self._chain = _Chain(system, chain)
        mu = np.abs(np.linalg.eigvals(system.A))
        self.increment_limit = float(np.sum(np.log(mu[mu > 1.0])))

    def value(self, m: int) -> float:
        c = self._chain.upto(m)
        return float(0.5 * (c.logdet[m] - c.logdet[0]))

    def increment(self, m: int) -> float:
        """:math:`\\varphi(m+1) - \\varphi(m)`, non-increasing in ``m``."""
        return float(0.5 * self._chain.upto(m + 1).logdet_increment[m])

    @property
    def limit(self) -> float:
        if self.system.spectral_radius >= 1.0:
            return math.inf
        P = sla.solve_discrete_lyapunov(self.system.A, self.system.Q)
        return float(0.5 * (np.linalg.slogdet(P)[1] - np.linalg.slogdet(self.system.P_bar)[1]))
