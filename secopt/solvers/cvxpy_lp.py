r"""Adapter: the scaled average-cost LP (:mod:`secopt.solvers.scaled_lp`) through cvxpy
(Clarabel by default), with its status table.

The LP is compiled once per model (and set of bounded metrics) as a :class:`cvxpy.Problem`
whose right-hand side (the scaled costs) and bounds are :class:`cvxpy.Parameter` values,
so a new objective or budget on the same model is solved without compiling it again.

Status table
------------
cvxpy reports the status of the *dual*; :data:`LP_STATUS` maps it to the original
problem (a dual unbounded above means infeasible constraints). Anything but ``optimal``
is returned to the caller, which raises.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
import weakref
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from secopt.base.errors import InputError, SolverError
from secopt.mdp.core import MDP
from secopt.mdp.objective import BoundRow
from secopt.solvers.scaled_lp import DROP_TOL, LPSolution, drop_negligible, stationary_support

__all__ = ["LP_STATUS", "solve_scaled_dual"]

#: cvxpy status of the *dual* LP -> meaning for the original problem
LP_STATUS = {
    "optimal": "optimal",
    "unbounded": "infeasible",  # dual unbounded <=> primal (constraints) infeasible
    "infeasible": "unbounded",  # cannot happen for a finite MDP
    "optimal_inaccurate": "inaccurate",
    "unbounded_inaccurate": "infeasible_inaccurate",
    "infeasible_inaccurate": "unbounded_inaccurate",
    "user_limit": "iteration limit",
    "solver_error": "solver error",
}


@dataclasses.dataclass(eq=False)
class _CompiledLP:
    """The scaled dual of one model, weight and metric rows as a parametrised cvxpy problem:
    the costs (right-hand side) and the bounds (objective) are parameters, so a new
    objective or budget on the same model reuses cvxpy's canonicalisation."""

    problem: object
    z: object
    cons: list
    rhs: object
    bvec: object
    support: np.ndarray
    pair_ok: np.ndarray
    ws: np.ndarray
    keep: np.ndarray
    nu: int
    n_dropped: int


#: compiled LPs per model (dropped with the model), at most :data:`COMPILED_PER_MODEL` each
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
COMPILED_PER_MODEL = 4


def _compiled(model: MDP, rows: Sequence[BoundRow], weight: np.ndarray, drop_tol: float):
    import cvxpy as cp

    key = (
        tuple((r.metric, r.sign) for r in rows),
        weight.tobytes(),
        float(drop_tol),
    )
    per_model = _COMPILED.setdefault(model, {})
    if key in per_model:
        return per_model[key]
    S, L = model.n_states, model.n_pairs
    support = stationary_support(model)
    ref = model.start if support[model.start] else int(np.flatnonzero(support)[0])
    pair_ok = support[model.state_of]
    ws_all = weight[model.state_of]
    E = sp.csr_array((np.ones(L), (np.arange(L), model.state_of)), shape=(L, S))
    G = sp.diags_array(1.0 / ws_all) @ (E - model.P) @ sp.diags_array(weight)
    keep = support & (np.arange(S) != ref)
    G = sp.csc_array(sp.csr_array(G)[pair_ok])[:, keep]
    ws = ws_all[pair_ok]
    nu = int(keep.sum())
    K = len(rows)
    # one matrix [G, 1/w, -M] for the unknowns z = (u, g, mu)
    blocks = [G, sp.csc_array((1.0 / ws)[:, None])]
    if K:
        Mk = np.column_stack([r.sign * model.metrics[r.metric][pair_ok] / ws for r in rows])
        blocks.append(sp.csc_array(-Mk))
    Afull, n_dropped = drop_negligible(sp.csr_array(sp.hstack(blocks)), drop_tol)
    z = cp.Variable(nu + 1 + K)
    rhs = cp.Parameter(int(pair_ok.sum()))
    cons = [Afull @ z <= rhs]
    obj = z[nu]
    bvec = None
    if K:
        bvec = cp.Parameter(K)
        cons.append(z[nu + 1 :] >= 0)
        obj = z[nu] - bvec @ z[nu + 1 :]
    prob = cp.Problem(cp.Maximize(obj), cons)
    lp = _CompiledLP(prob, z, cons, rhs, bvec, support, pair_ok, ws, keep, nu, n_dropped)
    if len(per_model) >= COMPILED_PER_MODEL:
        per_model.pop(next(iter(per_model)))
    per_model[key] = lp
    return lp


def solve_scaled_dual(
    model: MDP,
    cost: np.ndarray,
    rows: Sequence[BoundRow],
    weight: np.ndarray,
    solver: str,
    settings: dict,
    drop_tol: float = DROP_TOL,
) -> LPSolution:
    """Build and solve the scaled dual LP (module docstring); never raises on a bad status.

    Raises
    ------
    SolverError
        If cvxpy itself fails (the solver crashed or is not installed).
    """
    import cvxpy as cp  # heavy: imported when an LP is actually solved

    S, L = model.n_states, model.n_pairs
    lp = _compiled(model, rows, weight, drop_tol)
    pair_ok, ws, keep, nu, K = lp.pair_ok, lp.ws, lp.keep, lp.nu, len(rows)
    cs = cost[pair_ok] / ws
    cscale = max(float(np.max(np.abs(cs))), 1e-300)
    lp.rhs.value = cs / cscale
    if K:
        lp.bvec.value = np.array([r.sign * r.bound for r in rows])
    prob, z, cons, support, n_dropped = lp.problem, lp.z, lp.cons, lp.support, lp.n_dropped
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy's "may be inaccurate": we raise
        try:
            prob.solve(solver=solver, **settings)
        except cp.error.SolverError as exc:
            raise SolverError(f"LP solver {solver} failed: {exc}") from None
        except (TypeError, ValueError) as exc:  # the solver refused a setting
            raise InputError(f"settings for {solver}: {exc}") from None
    wall = time.perf_counter() - t0
    st = prob.solver_stats
    solve_time = float(st.solve_time) if st.solve_time is not None else wall
    stats = {
        "name": solver,
        "status": prob.status,
        "solve_time_s": solve_time,
        "setup_time_s": max(wall - solve_time, 0.0),
        "solver_iterations": int(st.num_iters or 0),
        "lp_states": int(support.sum()),
        "dropped_coefficients": n_dropped,
        "settings": dict(settings),
        "drop_tol": drop_tol,
    }
    if prob.status != "optimal":
        return LPSolution(prob.status, None, None, float("nan"), np.zeros(K), stats)
    x = np.zeros(L)
    x[pair_ok] = np.clip(np.asarray(cons[0].dual_value, dtype=float), 0.0, None) / ws
    h = np.zeros(S)
    zv = np.asarray(z.value, dtype=float)
    h[keep] = weight[keep] * zv[:nu] * cscale
    mu = np.maximum(zv[nu + 1 :], 0.0) * cscale if K else np.zeros(0)  # mu >= 0 up to noise
    return LPSolution(prob.status, x, h, float(prob.value) * cscale, mu, stats)
