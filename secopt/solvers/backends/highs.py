r"""Adapter: the scaled dual LP (:mod:`secopt.solvers.backends.scaled_lp`) handed to HiGHS
through :func:`scipy.optimize.linprog`, with HiGHS's status table.

linprog solves :math:`\min q^T z` subject to :math:`A_{ub} z \le b_{ub}` and bounds. The
scaled dual, :math:`\max g - \beta^T \mu` over :math:`z = (u, g, \mu)` subject to
:math:`A_{\text{pairs}} z \le r` and :math:`\mu \ge 0`, is that form with
:math:`q = (0, -1, \beta)`, :math:`A_{ub} = A_{\text{pairs}}`, :math:`b_{ub} = r`, ``u`` and
``g`` free and :math:`\mu \ge 0`. HiGHS's marginals of the rows are the sensitivities of
the minimum, :math:`\le 0` for :math:`\le` rows: the occupation measure (in the scaled
units, the multipliers of the pair rows) is their negation, and the value is
:math:`-q^T z`. No factorisation is shared between solves; the matrix is the one the
:class:`~secopt.solvers.backends.scaled_lp.ScaledDual` keeps.

HiGHS's simplex returns a *vertex*, and its interior point a crossed-over one: a basic
solution, which the crossover (:mod:`secopt.solvers.average.crossover`) then only checks.
``settings`` are HiGHS's options as :func:`scipy.optimize.linprog` takes them
(``method``, default ``"highs"``, which picks dual simplex or IPM; ``time_limit``,
``primal_feasibility_tolerance`` ...).

Status table
------------
:data:`HIGHS_STATUS` maps linprog's integer status to cvxpy's words, which
:data:`~secopt.solvers.backends.scaled_lp.LP_STATUS` maps to the problem.
"""

from __future__ import annotations

import time

import numpy as np

from secopt.base.errors import InputError, SolverError
from secopt.solvers.backends.scaled_lp import RawLP, ScaledDual

__all__ = ["HIGHS_STATUS", "solve", "DEFAULT_SETTINGS"]

#: linprog's status -> cvxpy's status of the dual
HIGHS_STATUS = {
    0: "optimal",
    1: "user_limit",  # iteration or time limit
    2: "infeasible",
    3: "unbounded",
    4: "solver_error",  # numerical difficulties
}

#: HiGHS at tight feasibility tolerances (the crossover evaluates the vertex exactly)
DEFAULT_SETTINGS = {
    "primal_feasibility_tolerance": 1e-10,
    "dual_feasibility_tolerance": 1e-10,
}


def solve(dual: ScaledDual, rhs: np.ndarray, bvec: np.ndarray, settings: dict) -> RawLP:
    """Solve ``dual`` with HiGHS (module docstring).

    Raises
    ------
    SolverError
        If HiGHS fails outright.
    InputError
        If HiGHS refuses a setting.
    """
    from scipy.optimize import linprog  # HiGHS; imported when the LP runs

    opts = {**DEFAULT_SETTINGS, **settings}
    method = opts.pop("method", "highs")
    if method not in ("highs", "highs-ds", "highs-ipm"):
        raise InputError(
            f"settings for HIGHS: method must be 'highs', 'highs-ds' or 'highs-ipm', "
            f"found {method!r}"
        )
    n = dual.A.shape[1]
    q = np.zeros(n)
    q[dual.nu] = -1.0
    q[dual.nu + 1 :] = bvec
    bounds = [(None, None)] * (dual.nu + 1) + [(0.0, None)] * dual.K
    t0 = time.process_time()
    try:
        res = linprog(q, A_ub=dual.A, b_ub=rhs, bounds=bounds, method=method, options=opts)
    except (TypeError, ValueError) as exc:
        raise InputError(f"settings for HIGHS: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - HiGHS's own failures
        raise SolverError(f"LP solver HIGHS failed: {exc}") from None
    elapsed = time.process_time() - t0
    status = HIGHS_STATUS.get(int(res.status), "solver_error")
    iterations = int(getattr(res, "nit", 0) or 0)
    if status != "optimal":
        return RawLP(status, None, None, float("nan"), elapsed, iterations)
    y = -np.asarray(res.ineqlin.marginals, dtype=float)
    return RawLP(status, np.asarray(res.x, dtype=float), y, -float(res.fun), elapsed, iterations)
