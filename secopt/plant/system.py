r"""Linear Gaussian plant, the sensor's steady-state Kalman filter and the maps f, g.

The plant and sensor are (paper, eqs. (1) (state_eqn) and (2) (measurement_eqn))

.. math::  x_{k+1} = A x_k + w_k, \qquad y_k = C x_k + v_k,

with :math:`w_k \sim N(0, Q)`, :math:`v_k \sim N(0, R)`, :math:`Q > 0`, :math:`R > 0`,
:math:`(A, C)` detectable and :math:`(A, Q^{1/2})` stabilizable. The prior steady-state
covariance :math:`\bar P^+` solves the filtering DARE

.. math::  \bar P^+ = A \bar P^+ A^T + Q - A \bar P^+ C^T (C \bar P^+ C^T + R)^{-1} C \bar P^+ A^T,

and the filtered steady state is
:math:`\bar P = \bar P^+ - \bar P^+ C^T (C \bar P^+ C^T + R)^{-1} C \bar P^+`.
Without a received packet the remote covariance evolves by eq. (5) (f_defn),
:math:`f(X) = A X A^T + Q`; Section VI also uses the Riccati map
:math:`g(X) = f(X) - A X C^T (C X C^T + R)^{-1} C X A^T`.

The covariances :math:`f^n(\bar P)` and their accurate log-determinants are
:mod:`secopt.plant.covariance`.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from secopt.base import validate
from secopt.base.errors import InputError, SolverError
from secopt.plant.covariance import CovarianceChain, _sqrt_psd

__all__ = ["System", "CovarianceChain"]  # CovarianceChain: secopt.plant.covariance

#: relative residual accepted for the DARE solution
DARE_RTOL = 1e-9
#: largest trace of f^n(P_bar) a model may hold (sums of a few such costs stay finite)
TRACE_CEILING = 1e300
#: covariance chains kept per system
CHAIN_MEMO = 4


#: largest magnitude of a matrix entry (a product of two stays finite in double precision)
MAX_ENTRY = 1e150


def _pbh_rank_deficient(A: np.ndarray, B: np.ndarray, observe: bool) -> list[complex]:
    """Eigenvalues of A with |mu| >= 1 that fail the PBH rank test. Each block is scaled by
    its own norm first (rank does not change), so the test does not depend on units."""
    n = A.shape[0]
    bad = []
    a_scale = max(float(np.linalg.norm(A, 2)), 1e-300)
    Bn = B / max(float(np.linalg.norm(B, 2)), 1e-300)
    for mu in np.linalg.eigvals(A):
        if abs(mu) < 1.0 - 1e-12:
            continue
        An = (A - mu * np.eye(n)) / max(a_scale, abs(mu))
        M = np.vstack([An, Bn]) if observe else np.hstack([An, Bn])
        s = np.linalg.svd(M, compute_uv=False)
        if np.sum(s > 1e-9) < n:
            bad.append(complex(mu))
    return bad


@dataclasses.dataclass(frozen=True, eq=False)
class System:
    """Plant ``x+ = A x + w`` with sensor ``y = C x + v``, validated at construction.

    Parameters
    ----------
    A : (nx, nx) array_like
        State matrix.
    C : (ny, nx) array_like
        Output matrix.
    Q : (nx, nx) array_like
        Process-noise covariance, symmetric positive semidefinite with
        ``(A, Q^{1/2})`` stabilizable (a singular Q is a normal model).
    R : (ny, ny) array_like
        Measurement-noise covariance, symmetric positive definite.

    Raises
    ------
    InputError
        Naming the matrix: wrong shape, an entry beyond :data:`MAX_ENTRY`, not
        symmetric, Q not positive semidefinite or R not positive definite (relative to
        their own scale), ``(A, C)`` not detectable or ``(A, Q^{1/2})`` not stabilizable.

    Examples
    --------
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> np.round(s.P_bar, 4).tolist()
    [[1.3411, -0.8244], [-0.8244, 1.0919]]
    """

    A: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    R: np.ndarray

    def __post_init__(self):
        A = validate.matrix(self.A, "system.A", square=True)
        nx = A.shape[0]
        C = validate.matrix(self.C, "system.C")
        if C.shape[1] != nx:
            raise InputError(
                f"system.C must have {nx} columns to match system.A, found shape {C.shape}"
            )
        ny = C.shape[0]
        Q = validate.matrix(self.Q, "system.Q", square=True)
        if Q.shape != (nx, nx):
            raise InputError(f"system.Q must have shape ({nx}, {nx}), found shape {Q.shape}")
        R = validate.matrix(self.R, "system.R", square=True)
        if R.shape != (ny, ny):
            raise InputError(f"system.R must have shape ({ny}, {ny}), found shape {R.shape}")
        for name, M in (("system.A", A), ("system.C", C), ("system.Q", Q), ("system.R", R)):
            big = float(np.max(np.abs(M)))
            if big > MAX_ENTRY:
                raise InputError(
                    f"{name} entries must be at most {MAX_ENTRY:g} in magnitude (their products "
                    f"must stay finite), found {big:.3g}"
                )
        Q = validate.covariance(Q, "system.Q", definite=False)
        R = validate.covariance(R, "system.R", definite=True)
        bad = _pbh_rank_deficient(A, C, observe=True)
        if bad:
            raise InputError(
                "(system.A, system.C) must be detectable, found unobservable eigenvalue(s) "
                + ", ".join(f"{mu:.6g}" for mu in bad)
            )
        bad = _pbh_rank_deficient(A, _sqrt_psd(Q), observe=False)
        if bad:
            raise InputError(
                "(system.A, system.Q^(1/2)) must be stabilizable, found uncontrollable "
                "eigenvalue(s) " + ", ".join(f"{mu:.6g}" for mu in bad)
            )
        for name, val in (("A", A), ("C", C), ("Q", Q), ("R", R)):
            val.setflags(write=False)
            object.__setattr__(self, name, val)

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        """State dimension."""
        return self.A.shape[0]

    @property
    def ny(self) -> int:
        """Measurement dimension."""
        return self.C.shape[0]

    @cached_property
    def spectral_radius(self) -> float:
        """:math:`\\rho(A)`, largest eigenvalue magnitude of ``A``."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    @property
    def is_unstable(self) -> bool:
        """``True`` if :math:`\\rho(A) \\geq 1`."""
        return self.spectral_radius >= 1.0

    def critical_reception(self) -> float:
        """Smallest reception probability of eq. (13) (stability_condition).

        ``E[P_{k|k}]`` under "always transmit" is bounded iff
        ``reception > 1 - 1/rho(A)**2``; returns ``1 - 1/rho(A)**2`` (``<= 0``
        for stable ``A``; ``-inf`` for a nilpotent or zero ``A``, or one whose spectral
        radius squared underflows, e.g. ``1e-300 I``: every reception is stabilising).
        """
        rho2 = float(self.spectral_radius) ** 2
        return -math.inf if rho2 == 0.0 else 1.0 - 1.0 / rho2

    # ---------------------------------------------------------- steady state
    @cached_property
    def P_prior(self) -> np.ndarray:
        """:math:`\\bar P^+`, stabilizing solution of the filtering DARE."""
        A, C, Q, R = self.A, self.C, self.Q, self.R
        # the DARE is homogeneous in (Q, R, P): solve it at unit scale, so that 1e-15 I and
        # I are equally accurate
        # (by a power of two, so the scaling itself is exact; only far from unit scale, so
        # ordinary systems keep their bits)
        exponent = round(math.log2(max(float(np.linalg.norm(Q)), float(np.linalg.norm(R)))))
        unit = 2.0**exponent if abs(exponent) > 20 else 1.0
        try:
            P = unit * sla.solve_discrete_are(A.T, C.T, Q / unit, R / unit)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError(
                "system: the filtering Riccati equation has no finite stabilizing solution in "
                f"double precision ({exc}); rescale system.A, system.Q or system.R"
            ) from None
        P = (P + P.T) / 2
        S = C @ P @ C.T + R
        res = A @ P @ A.T + Q - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) - P
        rel = np.linalg.norm(res) / max(np.linalg.norm(P), np.linalg.norm(Q), 1e-300)
        if not rel <= DARE_RTOL:
            raise SolverError(f"DARE solution has relative residual {rel:.3g} > {DARE_RTOL}")
        P.setflags(write=False)
        return P

    @cached_property
    def P_bar(self) -> np.ndarray:
        """:math:`\\bar P`, the sensor's filtered steady-state covariance."""
        P, C = self.P_prior, self.C
        S = C @ P @ C.T + self.R
        Pb = P - P @ C.T @ np.linalg.solve(S, C @ P)
        Pb = (Pb + Pb.T) / 2
        eig = np.linalg.eigvalsh(Pb)
        if eig[0] <= 0.0:
            raise InputError(
                "system: the steady-state covariance P_bar is singular in double precision "
                f"(eigenvalues {eig[0]:.3g} .. {eig[-1]:.3g}): a stable mode of system.A gets "
                "no noise from system.Q, or system.R is negligible against it; the metrics "
                "need P_bar positive definite"
            )
        Pb.setflags(write=False)
        return Pb

    @cached_property
    def dare_residual(self) -> float:
        """Relative Frobenius residual of the DARE at :attr:`P_prior`."""
        A, C, Q, R, P = self.A, self.C, self.Q, self.R, self.P_prior
        S = C @ P @ C.T + R
        res = A @ P @ A.T + Q - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) - P
        return float(np.linalg.norm(res) / max(np.linalg.norm(P), 1.0))

    # ------------------------------------------------------------------ maps
    def f(self, X) -> np.ndarray:
        """Open-loop prediction, eq. (5) (f_defn): :math:`f(X) = A X A^T + Q`."""
        X = np.asarray(X, dtype=float)
        return self.A @ X @ self.A.T + self.Q

    def g(self, X) -> np.ndarray:
        """Riccati map of Section VI: :math:`g(X) = f(X) - A X C^T (C X C^T + R)^{-1} C X A^T`."""
        X = np.asarray(X, dtype=float)
        A, C = self.A, self.C
        S = C @ X @ C.T + self.R
        out = self.f(X) - A @ X @ C.T @ np.linalg.solve(S, C @ X @ A.T)
        return (out + out.T) / 2

    @cached_property
    def largest_counter(self) -> int | None:
        r"""Largest ``n`` with :math:`f^n(\bar P)` finite and its trace at most
        :data:`TRACE_CEILING` in double precision (``None``: no limit, :math:`\rho(A) \le 1`).

        :math:`\mathrm{tr} f^n` grows like :math:`\rho(A)^{2n}`; beyond this ``n`` the
        model's costs overflow, so the model builders refuse larger truncations.

        Computed without stepping through every ``n``: :math:`f^n(X) = A^n X A^{nT} + S_n`,
        :math:`S_n = \sum_{k<n} A^k Q A^{kT}`, and two such affine maps compose as
        :math:`(A^a, S_a) \circ (A^b, S_b) = (A^{a+b}, A^a S_b A^{aT} + S_a)`, so repeated
        squaring gives :math:`f^n(\bar P)` in :math:`O(\log n)` products of
        :math:`d \times d` matrices (the Kronecker form on :math:`d^2` unknowns would cost
        :math:`d^6` per product: hours at :math:`d = 100`). :math:`\mathrm{tr} f^n(\bar P)`
        is non-decreasing in ``n`` (:math:`f(\bar P) \ge \bar P` and ``f`` is monotone),
        so an exponential then a binary search over ``n`` finds the last one below the
        ceiling: about 40 evaluations instead of ``n`` steps (1,255 on the paper's example,
        about 10^5 at :math:`\rho(A) = 1.001`).

        Examples
        --------
        >>> System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]]).largest_counter
        1255
        """
        if self.spectral_radius <= 1.0:
            return None
        A, Q = self.A, self.Q
        P_bar = np.asarray(self.P_bar, dtype=float)

        def fits(n: int) -> bool:
            with np.errstate(over="ignore", invalid="ignore"):
                power, total = np.eye(A.shape[0]), np.zeros_like(Q)  # the identity map
                base_power, base_total = A, Q  # f itself
                while n:
                    if n & 1:
                        power, total = (
                            base_power @ power,
                            base_power @ total @ base_power.T + base_total,
                        )
                    n >>= 1
                    if n:
                        base_total = base_power @ base_total @ base_power.T + base_total
                        base_power = base_power @ base_power
                X = power @ P_bar @ power.T + total
            return bool(np.all(np.isfinite(X)) and np.trace(X) <= TRACE_CEILING)

        hi = 1
        while fits(hi):
            hi *= 2
        lo = hi // 2  # fits(lo) (lo = 0: f^0 = P_bar fits) and not fits(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        return lo

    def check_counter(self, N: int, name: str) -> int:
        r"""``N`` if :math:`f^N(\bar P)` is representable (:attr:`largest_counter`), else an
        :class:`InputError` naming ``name`` and the largest usable value."""
        top = self.largest_counter
        if top is not None and N > top:
            raise InputError(
                f"{name} = {N:,} exceeds {top:,}, the largest n for which tr f^n(P_bar) stays "
                f"below {TRACE_CEILING:g} in double precision for this system (it grows like "
                f"rho(A)^(2n), rho(A)^2 = {self.spectral_radius**2:.6g}); use {name} <= {top:,}"
            )
        return N

    def chain(self, N: int) -> CovarianceChain:
        """The set :math:`S^N = \\{f^n(\\bar P)\\}_{n=0}^{N}` with traces and log-dets.

        Parameters
        ----------
        N : int
            Largest power, ``N >= 0``.

        Examples
        --------
        >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
        >>> c = s.chain(3)
        >>> bool(np.all(np.diff(c.trace) > 0))
        True

        Chains are read-only and kept per system (the last few sizes asked for), so models
        built again on the same system reuse them.
        """
        N = validate.integer(N, "N", minimum=0)
        memo = self._chains
        if N not in memo:
            if len(memo) >= CHAIN_MEMO:
                memo.pop(next(iter(memo)))
            memo[N] = CovarianceChain.build(self.A, self.Q, self.P_bar, N)
        return memo[N]

    @cached_property
    def _chains(self) -> dict:
        return {}
