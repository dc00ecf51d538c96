r"""Adapter: the scaled dual LP (:mod:`secopt.solvers.backends.scaled_lp`) through cvxpy, for the
solvers other than Clarabel (HiGHS, ECOS, ... as installed).

The LP is compiled once per :class:`~secopt.solvers.backends.scaled_lp.ScaledDual` as a
:class:`cvxpy.Problem` whose right-hand side (the scaled costs) and bounds are
:class:`cvxpy.Parameter` values, so a new objective or budget on the same model is solved
without compiling it again. cvxpy reports the status of the *dual* in its own words,
which are those of :data:`~secopt.solvers.backends.scaled_lp.LP_STATUS`.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from secopt.base.errors import InputError, SolverError
from secopt.solvers.backends.scaled_lp import RawLP, ScaledDual

__all__ = ["solve"]


@dataclasses.dataclass(frozen=True, eq=False)
class _CompiledLP:
    """The scaled dual as a parametrised cvxpy problem."""

    problem: object
    z: object
    cons: list
    rhs: object
    bvec: object


def _compiled(dual: ScaledDual) -> _CompiledLP:
    import cvxpy as cp

    lp = dual.compiled.get("cvxpy")
    if lp is None:
        nu, K = dual.nu, dual.K
        z = cp.Variable(nu + 1 + K)
        rhs = cp.Parameter(dual.A.shape[0])
        cons = [dual.A @ z <= rhs]
        obj, bvec = z[nu], None
        if K:
            bvec = cp.Parameter(K)
            cons.append(z[nu + 1 :] >= 0)
            obj = z[nu] - bvec @ z[nu + 1 :]
        lp = _CompiledLP(cp.Problem(cp.Maximize(obj), cons), z, cons, rhs, bvec)
        dual.compiled["cvxpy"] = lp
    return lp


def solve(
    dual: ScaledDual, rhs: np.ndarray, bvec: np.ndarray, solver: str, settings: dict
) -> RawLP:
    """Solve ``dual`` with the cvxpy solver ``solver`` and its ``settings``.

    Raises
    ------
    SolverError
        If cvxpy or the solver fails (crashed, not installed).
    InputError
        If the solver refuses a setting.
    """
    import cvxpy as cp  # heavy: imported when an LP is actually solved

    lp = _compiled(dual)
    lp.rhs.value = rhs
    if dual.K:
        lp.bvec.value = bvec
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy's "may be inaccurate": we raise
        try:
            lp.problem.solve(solver=solver, **settings)
        except cp.error.SolverError as exc:
            raise SolverError(f"LP solver {solver} failed: {exc}") from None
        except (TypeError, ValueError) as exc:  # the solver refused a setting
            raise InputError(f"settings for {solver}: {exc}") from None
    st, status = lp.problem.solver_stats, lp.problem.status
    if status != "optimal":
        return RawLP(status, None, None, float("nan"), st.solve_time, st.num_iters or 0)
    z = np.asarray(lp.z.value, dtype=float)
    y = np.asarray(lp.cons[0].dual_value, dtype=float)
    return RawLP(status, z, y, float(lp.problem.value), st.solve_time, st.num_iters or 0)
