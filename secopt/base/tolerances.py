"""Every numerical tolerance (and iteration budget) of secopt, defined once.

Each constant is what the code uses; the docstring of the module that applies it says why
the value is right there. Tests refer to these names rather than repeating the numbers.

================================  =======  =====================================================
name                              value    meaning
================================  =======  =====================================================
``ROW_SUM_ATOL``                  1e-12    a transition row sums to one within this
``POLICY_ATOL``                   1e-9     a policy row sums to one within this (user input)
``RANDOMIZED_TOL``                1e-9     a state randomizes iff its likeliest action has
                                           probability below ``1 - RANDOMIZED_TOL``
``TIE_RTOL``                      1e-9     two actions are tied iff their Q-values differ by at
                                           most this, relative to ``max(1, |Q|)``
``ACTIVE_RTOL``                   1e-9     a bound is met with equality iff ``|m - b|`` is at
                                           most this, relative to ``max(1, |b|)``
``MULTIPLIER_NOISE``              1e-6     a multiplier whose share ``mu max(1, |b|)`` of the
                                           Lagrangian is below this, relative to
                                           ``max(1, |objective|)``, is interior-point noise
``MASS_TOL``                      1e-9     the LP determines the action only at states whose
                                           occupation exceeds this
``IMPROVE_RTOL``                  1e-10    Howard improvement switches an action only if it is
                                           better by more than this (relative): termination
``GAIN_RTOL``                     1e-9     multichain policy iteration switches an action for its
                                           gain only if ``P g`` improves by more than this,
                                           relative to ``max |g|`` (at least the costs'
                                           rounding in it); actions within it are gain-optimal
``RVI_TOL``                       1e-11    relative span of the RVI stopping rule
``PI_MAX_ITER``                   1000     the Howard steps policy iteration takes at most (the
                                           service-rate queue with a buffer of 250 takes 55
                                           from the greedy start; exact steps never cycle)
``ROUNDING_KAPPA``                64       a sum of non-negative terms of size ``t`` is known
                                           to ``ROUNDING_KAPPA * UNIT_ROUNDOFF * t``
``UNIT_ROUNDOFF``                 1.1e-16  the unit roundoff of double precision, ``eps / 2``
``CROSSCHECK_RTOL``               1e-8     independent methods must agree to this (relative)
``FORWARD_RTOL``                  1e-10    a DP value must equal the forward evaluation of its
                                           own policy to this (relative)
``DUALITY_GAP_TOL``               1e-6     largest accepted relative duality gap of a
                                           constrained optimum
``BOUNDARY_WARN``                 1e-6     boundary mass above which a TruncationWarning fires
``TRUNCATION_RTOL``               1e-6     a frontier vertex whose untruncated value differs from
                                           the truncated one by more than this (relative) is
                                           flagged as driven by the truncation
``CONVERGED_RTOL``                1e-9     an answer with boundary mass has converged in N when
                                           the optimum solved again at 2N has the same
                                           untruncated objective to this (relative)
``CANONICAL_RTOL``                1e-12    a canonical vertex replaces the solver's only if
                                           its objective is within this of it and it meets
                                           every bound to this (relative)
``LAW_CHECK_RTOL``                1e-8     the one-factorisation stationary law is kept only if
                                           the reference's own equation gives ``y(r) = 1`` to
                                           this (else the two-solve path runs)
``SPD_RTOL``                       1e-13   a positive definite covariance (R) has its smallest
                                           eigenvalue above this times its largest
================================  =======  =====================================================
"""

from __future__ import annotations

__all__ = [
    "SPD_RTOL",
    "ROW_SUM_ATOL",
    "POLICY_ATOL",
    "RANDOMIZED_TOL",
    "TIE_RTOL",
    "ACTIVE_RTOL",
    "MULTIPLIER_NOISE",
    "MASS_TOL",
    "IMPROVE_RTOL",
    "GAIN_RTOL",
    "RVI_TOL",
    "PI_MAX_ITER",
    "ROUNDING_KAPPA",
    "UNIT_ROUNDOFF",
    "CROSSCHECK_RTOL",
    "FORWARD_RTOL",
    "DUALITY_GAP_TOL",
    "BOUNDARY_WARN",
    "TRUNCATION_RTOL",
    "CONVERGED_RTOL",
    "CANONICAL_RTOL",
    "LAW_CHECK_RTOL",
]

ROW_SUM_ATOL: float = 1e-12
POLICY_ATOL: float = 1e-9
RANDOMIZED_TOL: float = 1e-9
TIE_RTOL: float = 1e-9
ACTIVE_RTOL: float = 1e-9
MULTIPLIER_NOISE: float = 1e-6
MASS_TOL: float = 1e-9
IMPROVE_RTOL: float = 1e-10
GAIN_RTOL: float = 1e-9
RVI_TOL: float = 1e-11
PI_MAX_ITER: int = 1000
ROUNDING_KAPPA: float = 64.0
UNIT_ROUNDOFF: float = 2.0**-53
CROSSCHECK_RTOL: float = 1e-8
FORWARD_RTOL: float = 1e-10
DUALITY_GAP_TOL: float = 1e-6
BOUNDARY_WARN: float = 1e-6
TRUNCATION_RTOL: float = 1e-6
SPD_RTOL: float = 1e-13
CONVERGED_RTOL: float = 1e-9
CANONICAL_RTOL: float = 1e-12
LAW_CHECK_RTOL: float = 1e-8
