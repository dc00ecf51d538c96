r"""The scaled dual LP (:mod:`secopt.solvers.backends.scaled_lp`) solved by the adapter of the chosen
solver: Clarabel directly (:mod:`secopt.solvers.backends.clarabel`), HiGHS through scipy
(:mod:`secopt.solvers.backends.highs`), any other through cvxpy
(:mod:`secopt.solvers.backends.cvxpy_lp`), and the answer read back in the model's units.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.mdp.objective import BoundRow
from secopt.solvers.backends import clarabel as clarabel_lp
from secopt.solvers.backends import cvxpy_lp
from secopt.solvers.backends import highs as highs_lp
from secopt.solvers.backends.scaled_lp import DROP_TOL, LPSolution, scaled_dual

__all__ = ["solve_scaled_dual", "checked_solver"]


def checked_solver(value, name: str) -> str:
    """An LP solver cvxpy has installed (Clarabel, the default, always is): checked here,
    so that a misspelt name is an input error, not a solver failure."""
    solver = validate.instance(value, name, str).upper()
    if solver in ("CLARABEL", "HIGHS"):  # the direct adapters (HiGHS: scipy's)
        return solver
    import cvxpy  # only when another solver is named

    installed = cvxpy.installed_solvers()
    if solver not in installed:
        raise InputError(
            f"{name} must be an LP solver installed for cvxpy ({', '.join(installed)}), "
            f"found {value!r}"
        )
    return solver


def solve_scaled_dual(
    model: MDP,
    cost: np.ndarray,
    rows: Sequence[BoundRow],
    weight: np.ndarray,
    solver: str,
    settings: dict,
    drop_tol: float = DROP_TOL,
) -> LPSolution:
    """Solve the scaled dual LP (:mod:`secopt.solvers.backends.scaled_lp`, "Adapters") with the
    adapter of ``solver``; never raises on a bad status.

    Raises
    ------
    SolverError
        If the solver itself fails (it crashed or is not installed).
    InputError
        If the solver refuses a setting.
    """
    S, L = model.n_states, model.n_pairs
    dual = scaled_dual(model, rows, weight, drop_tol)
    cs = cost[dual.pair_ok] / dual.ws
    cscale = max(float(np.max(np.abs(cs))), 1e-300)
    rhs = cs / cscale
    bvec = np.array([r.sign * r.bound for r in rows])
    t0 = time.perf_counter()
    if solver == "CLARABEL":
        raw = clarabel_lp.solve(dual, rhs, bvec, settings)
    elif solver == "HIGHS":
        raw = highs_lp.solve(dual, rhs, bvec, settings)
    else:
        raw = cvxpy_lp.solve(dual, rhs, bvec, solver, settings)
    wall = time.perf_counter() - t0
    solve_time = float(raw.solve_time) if raw.solve_time is not None else wall
    stats = {
        "name": solver,
        "status": raw.status,
        "solve_time_s": solve_time,
        "setup_time_s": max(wall - solve_time, 0.0),
        "solver_iterations": int(raw.iterations or 0),
        "lp_states": int(dual.support.sum()),
        "dropped_coefficients": dual.n_dropped,
        "settings": dict(settings),
        "drop_tol": drop_tol,
    }
    K, nu = dual.K, dual.nu
    if raw.status != "optimal":
        return LPSolution(raw.status, None, None, float("nan"), np.zeros(K), stats)
    x = np.zeros(L)
    x[dual.pair_ok] = np.clip(raw.y, 0.0, None) / dual.ws
    h = np.zeros(S)
    h[dual.keep] = weight[dual.keep] * raw.z[:nu] * cscale
    mu = np.maximum(raw.z[nu + 1 :], 0.0) * cscale if K else np.zeros(0)  # mu >= 0 up to noise
    return LPSolution(raw.status, x, h, raw.value * cscale, mu, stats)
