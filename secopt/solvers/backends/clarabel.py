r"""Adapter: the scaled dual LP (:mod:`secopt.solvers.backends.scaled_lp`) handed to Clarabel
directly, with Clarabel's status table.

Clarabel solves :math:`\min q^T x` subject to :math:`A x + s = b`, :math:`s \in \mathcal K`.
The scaled dual, :math:`\max g - \beta^T \mu` over :math:`z = (u, g, \mu)` subject to
:math:`A_{\text{pairs}} z \le r` and :math:`\mu \ge 0`, is that form with
:math:`q = (0, -1, \beta)`, the rows :math:`[A_{\text{pairs}}; -I_\mu]`, :math:`b = (r, 0)`
and one non-negative cone; the occupation measure is read from the first rows' dual
variables and the value is :math:`-q^T x`. This is the problem cvxpy builds from the same
LP (:mod:`secopt.solvers.backends.cvxpy_lp`), without its canonicalisation: the stacked matrix is
kept on the :class:`~secopt.solvers.backends.scaled_lp.ScaledDual`, and each solve only sets
:math:`q` and :math:`b`. On a small model cvxpy's parameter update and solution retrieval
cost more than Clarabel's solve (``benchmarks/fixed_cost.py``).

``settings`` are Clarabel's own (:class:`clarabel.DefaultSettings` attributes), as cvxpy
passes them; ``verbose`` is off unless set.

Status table
------------
:data:`CLARABEL_STATUS` maps Clarabel's statuses to cvxpy's words (as cvxpy's own Clarabel
interface does), which :data:`~secopt.solvers.backends.scaled_lp.LP_STATUS` maps to the problem.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from secopt.base.errors import InputError, SolverError
from secopt.solvers.backends.scaled_lp import RawLP, ScaledDual

__all__ = ["CLARABEL_STATUS", "solve"]

#: Clarabel's status -> cvxpy's status of the dual
CLARABEL_STATUS = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "CallbackTerminated": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
}


def _stacked(dual: ScaledDual) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    """``(P, A)`` of Clarabel's form: a zero quadratic term and the rows ``[A; -I_mu]``."""
    data = dual.compiled.get("clarabel")
    if data is None:
        m, n = dual.A.shape
        A = dual.A
        if dual.K:
            cols = dual.nu + 1 + np.arange(dual.K)
            neg = sp.csr_array((-np.ones(dual.K), (np.arange(dual.K), cols)), shape=(dual.K, n))
            A = sp.vstack([A, neg], format="csr")
        data = (sp.csc_matrix((n, n)), sp.csc_matrix(A))
        dual.compiled["clarabel"] = data
    return data


def _settings(settings: dict):
    import clarabel

    out = clarabel.DefaultSettings()
    out.verbose = False
    for key, value in settings.items():
        if not hasattr(out, key):
            raise InputError(f"settings for CLARABEL: unrecognized setting {key!r}")
        try:
            setattr(out, key, value)
        except (TypeError, ValueError) as exc:
            raise InputError(f"settings for CLARABEL: {key} = {value!r}: {exc}") from None
    return out


def solve(dual: ScaledDual, rhs: np.ndarray, bvec: np.ndarray, settings: dict) -> RawLP:
    """Solve ``dual`` with Clarabel and its ``settings`` (module docstring).

    Raises
    ------
    SolverError
        If Clarabel is not installed or fails.
    InputError
        If Clarabel refuses a setting.
    """
    try:
        import clarabel
    except ImportError as exc:  # pragma: no cover - a dependency
        raise SolverError(f"LP solver CLARABEL is not installed: {exc}") from None
    P, A = _stacked(dual)
    m, n = A.shape
    q = np.zeros(n)
    q[dual.nu] = -1.0
    q[dual.nu + 1 :] = bvec
    b = np.concatenate([rhs, np.zeros(dual.K)])
    opts = _settings(settings)
    try:
        solution = clarabel.DefaultSolver(P, q, A, b, [clarabel.NonnegativeConeT(m)], opts).solve()
    except Exception as exc:  # Clarabel raises its own (panic) errors
        raise SolverError(f"LP solver CLARABEL failed: {exc}") from None
    status = CLARABEL_STATUS.get(str(solution.status), "solver_error")
    if status != "optimal":
        return RawLP(status, None, None, float("nan"), solution.solve_time, solution.iterations)
    z = np.asarray(solution.x, dtype=float)
    y = np.asarray(solution.z, dtype=float)[: dual.A.shape[0]]
    return RawLP(status, z, y, -float(solution.obj_val), solution.solve_time, solution.iterations)
