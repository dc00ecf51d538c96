"""Rendering of results: the JSON contract (docs/output.md) and the human report.

Both dispatch on the result type: this module registers implementations of
:func:`secopt.solvers.result.render_dict` and :func:`~secopt.solvers.result.render_text`
for :class:`~secopt.solvers.result.StationaryResult`, :class:`~secopt.solvers.result.FiniteResult`
and :class:`~secopt.solvers.result.MeasurementResult` (``result.to_dict()`` and
``result.summary()`` call them). Every state is named through the model's
:class:`~secopt.mdp.core.StateLayout`; nothing here re-derives state indices.
"""

from __future__ import annotations

import math

import numpy as np

from secopt.analysis.structure import (
    belief_violations,
    check_finite_belief_thresholds,
    check_finite_thresholds,
    check_thresholds,
    measurement_violations,
)
from secopt.base.tolerances import RANDOMIZED_TOL
from secopt.mdp.structure import MAX_CHAIN_STATES, chain_structure
from secopt.solvers.result import (
    FiniteResult,
    MeasurementResult,
    StationaryResult,
    render_dict,
    render_text,
)

__all__ = ["jsonable", "jsonable_float", "state_entry"]


def jsonable_float(v):
    """Finite floats as floats; infinities as ``"inf"`` / ``"-inf"``; NaN as ``None``."""
    if v is None:
        return None
    v = float(v)
    if math.isnan(v):
        return None
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def jsonable(obj):
    """Recursively convert numpy scalars/arrays, tuples and floats for strict JSON."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return jsonable_float(obj)
    return obj


def state_entry(model, s: int, policy=None) -> dict:
    """A state for JSON: index, named coordinates, label (and its action probabilities)."""
    out = {
        "state": int(s),
        "coordinates": model.layout.coordinates(s),
        "label": model.layout.label(s),
    }
    if policy is not None:
        out["action_probabilities"] = {
            a: float(p) for a, p in zip(model.actions, policy[s], strict=True)
        }
    return out


def _layout_json(model) -> dict:
    out = {"coordinates": list(model.layout.names), "shape": list(model.layout.shape)}
    out["actions"] = list(model.actions)
    beliefs = getattr(model.params, "beliefs", None)
    if beliefs is not None:
        out["beliefs"] = beliefs.vectors.tolist()
        out["histories"] = [beliefs.history(b) for b in range(beliefs.vectors.shape[0])]
    return out


def _solver_json(res) -> dict:
    st = res.solver
    return {
        "name": st.name,
        "status": st.status,
        "setup_time_s": float(st.setup_time_s),
        "solve_time_s": float(st.solve_time_s),
    }


def _head(res) -> dict:
    return {
        "status": res.status,
        "success": res.success,
        "message": res.message,
        "objective": jsonable_float(res.objective),
        "metrics": {m: jsonable_float(v) for m, v in res.metrics.items()},
    }


def _chain(res: StationaryResult):
    if res.model.n_states > MAX_CHAIN_STATES:
        return None
    return chain_structure(res.model, res.policy)


@render_dict.register
def _stationary_dict(res: StationaryResult) -> dict:
    model = res.model
    policy = {"transmit_probability": np.round(res.grid(), 15).tolist(), **_layout_json(model)}
    if model.n_actions > 2:
        policy["action_probabilities"] = np.round(model.layout.grid(res.policy), 15).tolist()
    out = _head(res) | {
        "policy": policy,
        "randomized_states": int(res.randomized_states),
        "truncation": {"N": res.truncation.N, "boundary_mass": float(res.truncation.boundary_mass)},
        "solver": _solver_json(res),
        "method": res.method,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "notes": list(res.notes),
    }
    cc = res.crosscheck
    if cc is not None:
        out["crosscheck"] = (
            {"lp": None, "rvi": None, "pi": None, "dp": None}
            | {k: jsonable_float(v) for k, v in cc.objectives.items()}
            | {
                "policy_mismatches": cc.policy_mismatches,
                "ties": cc.ties,
                "relative_difference": jsonable_float(cc.relative_difference),
            }
        )
    if res.bounds:
        out["constraints"] = [jsonable(vars(b)) for b in res.bounds]
    if res.basis is not None:
        out["basic"] = {
            "basic": res.basis.basic,
            "method": res.basis.method,
            "randomized": [state_entry(model, s, res.policy) for s in res.basis.randomized],
            "note": res.basis.note,
        }
    if res.certificate is not None:
        out["duality"] = jsonable(vars(res.certificate))
    chain = _chain(res)
    if chain is not None:
        out["chain"] = jsonable(vars(chain))
    out["recurrent_classes"] = int(res.recurrent_classes)
    if res.artefact is not None:
        a = res.artefact
        out["truncated_objective"] = jsonable_float(a.truncated_objective)
        if a.larger:
            out["truncated_objective_larger_N"] = {
                str(n): jsonable_float(v) for n, v in a.larger.items()
            }
        if a.witness:
            out["witness"] = {
                "threshold": a.witness_threshold,
                "eavesdropper_error": {str(n): jsonable_float(v) for n, v in a.witness.items()},
            }
    return out


def _cell(p: float) -> str:
    if p <= RANDOMIZED_TOL:
        return "0"
    if p >= 1 - RANDOMIZED_TOL:
        return "1"
    return "p"


def _grid_lines(grid: np.ndarray, names: tuple[str, str], k: int) -> list[str]:
    lines = [
        f"policy (rows {names[0]} = 0..{k}, columns {names[1]} = 0..{k}; 1 transmit, 0 wait, "
        "p randomized):"
    ]
    for n in range(k + 1):
        lines.append(f"  {n:>3d} " + "".join(_cell(p) for p in grid[n, : k + 1]))
    return lines


def _belief_lines(res: StationaryResult) -> list[str]:
    """Per-belief thresholds (Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt's analogue)."""
    lay = res.model.layout
    grid = res.grid()
    mass = lay.grid(res.distribution)
    M = grid.shape[0] - 1
    visited_b = mass.sum(axis=0) > 0
    transmits = grid >= 0.5
    thr = np.where(transmits.any(axis=0), np.argmax(transmits, axis=0), M + 1)
    lines = [
        f"policy: {int(visited_b.sum())} of {grid.shape[1]} beliefs visited; transmit iff "
        "n >= threshold(belief)"
    ]
    vals, counts = np.unique(thr[visited_b], return_counts=True)
    lines.append(
        "  thresholds over visited beliefs: "
        + ", ".join(
            f"n*={v if v <= M else 'never'}: {c}" for v, c in zip(vals, counts, strict=True)
        )
    )
    for b in np.argsort(-mass.sum(axis=0))[:8]:
        if mass[:, b].sum() <= 0:
            continue
        lines.append(
            f"  belief {lay.value_label('belief', b):>32s}  mass {mass[:, b].sum():.3g}  "
            f"threshold n*={thr[b] if thr[b] <= M else 'never'}"
        )
    viol = belief_violations(grid, mass > 0)
    lines.append(
        "threshold in n for each belief (analogue of Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt): "
        + ("holds" if not viol else f"{len(viol)} violation(s)")
    )
    return lines


def _policy_lines(res: StationaryResult, max_grid: int) -> list[str]:
    lay = res.model.layout
    if "belief" in lay.names:
        return _belief_lines(res)
    grid, visited = res.grid(), lay.grid(res.distribution) > 0
    N = grid.shape[0] - 1
    k = min(N, max_grid)
    lines = _grid_lines(grid, lay.names[:2], k)
    if k < N:
        lines.append(f"  (grid cut at {k}; the JSON output has all {N + 1}x{N + 1} entries)")
    rep = check_thresholds(grid, visited)
    lines.append(
        "threshold structure (Theorem 5.7, infinite_horizon_thm) on visited states: "
        + ("holds" if rep.ok else f"{len(rep.violations_n) + len(rep.violations_ne)} violation(s)")
    )
    return lines


@render_text.register
def _stationary_text(res: StationaryResult, title: str = "", max_grid: int = 30) -> str:
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method {res.method})")
    lines.append(f"objective  {res.objective:.12g}")
    for m, v in res.metrics.items():
        lines.append(f"  {m:<20s} {v:.12g}")
    lines.append(
        f"truncation N={res.truncation.N}, boundary mass {res.boundary_mass:.3g}; "
        f"randomized states {res.randomized_states}"
    )
    lines += _policy_lines(res, max_grid)
    cc = res.crosscheck
    if cc is not None:
        lines.append(
            "cross-check: "
            + "  ".join(f"{k.upper()} {v:.15g}" for k, v in cc.objectives.items())
            + f"  relative difference {cc.relative_difference:.2g}; "
            f"policy mismatches {cc.policy_mismatches} (ties {cc.ties})"
        )
    for b in res.bounds:
        lines.append(
            f"constraint {b.metric} {b.sense} {b.bound:g}: value {b.value:.10g}, "
            f"multiplier {b.multiplier:.6g}{' (active)' if b.active else ''}"
        )
    if res.bounds:
        lines.append(
            "  (multiplier = shadow price: relaxing a bound by d improves the objective by "
            "~multiplier*d)"
        )
    if res.basis is not None:
        lay = res.model.layout
        if res.basis.randomized:
            where = "; ".join(
                f"{lay.label(s)}, transmit probability {res.transmit_probability[s]:.12g}"
                for s in res.basis.randomized
            )
            lines.append(f"basic solution: randomizes only at {where}")
        elif res.basis.basic:
            lines.append("basic solution: deterministic")
        else:
            lines.append(f"not basic: {res.basis.note or res.basis.method}")
    cert = res.certificate
    if cert is not None and not cert.error:
        lines.append(
            f"duality certificate (RVI on the Lagrangian): dual value {cert.dual_value:.12g}, "
            f"gap {cert.gap:.2g}"
        )
    elif cert is not None:
        lines.append(f"duality certificate failed: {cert.error}")
    ch = _chain(res)
    if ch is not None:
        lines.append(
            f"chain of the policy: {ch.reachable} reachable states, {ch.recurrent_classes} "
            f"recurrent class(es) of size {list(ch.class_sizes)} and period {list(ch.periods)}, "
            f"{ch.transient} transient"
        )
    st = res.solver
    lines.append(
        f"solver {st.name} ({st.status}): setup {st.setup_time_s:.3f} s, solve {st.solve_time_s:.3f} s"
    )
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


def _finite_head(res) -> dict:
    return _head(res) | {
        "stage_metrics": {m: [float(v) for v in s] for m, s in res.stage_metrics.items()},
        "randomized_states": 0,
        "horizon": res.horizon,
        "solver": _solver_json(res),
        "method": res.method,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "notes": list(res.notes),
    }


@render_dict.register
def _finite_dict(res: FiniteResult) -> dict:
    lay = res.model.layout
    tp = np.stack([lay.grid(d) for d in res.transmit_decisions()])
    return _finite_head(res) | {
        "policy": {"transmit_probability": tp.tolist(), **_layout_json(res.model)}
    }


@render_text.register
def _finite_text(res: FiniteResult, title: str = "", stage: int | None = None) -> str:
    K = res.horizon
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method {res.method}, horizon K={K})")
    lines.append(f"objective  {res.objective:.12g}   (sum over k = 1..K)")
    for m, v in res.metrics.items():
        lines.append(f"  {m:<20s} {v:.12g}   (time average)")
    k = stage or max(1, min(K, 4))
    grid = res.stage_grid(k)
    lay = res.model.layout
    if "belief" in lay.names:
        mass = lay.grid(res.distribution[k - 1])
        visited = np.flatnonzero(mass.sum(axis=0) > 0)
        lines.append(f"policy at stage k={k}: transmit iff n >= threshold, per reachable belief:")
        for b in visited[:16]:
            col = grid[:, b]
            t = int(np.argmax(col >= 0.5)) if col.max() >= 0.5 else None
            lines.append(
                f"  belief {lay.value_label('belief', b):>32s}  mass {mass[:, b].sum():.3g}  "
                f"n* = {t if t is not None else 'never'}"
            )
        if visited.size > 16:
            lines.append(f"  ({visited.size - 16} more beliefs; the JSON output has the full policy)")
        bad = [i + 1 for i, v in enumerate(check_finite_belief_thresholds(res)) if v]
        lines.append(
            "threshold in n per belief (Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt): "
            + ("holds at every stage" if not bad else f"violated at stages {bad}")
        )
    else:
        lines.append(
            f"policy at stage k={k} (rows n = 0..{k - 1}, columns n_e = 0..{k - 1}; reachable states):"
        )
        for n in range(k):
            lines.append(f"  {n:>3d} " + "".join(_cell(p) for p in grid[n, :k]))
        reps = check_finite_thresholds(res)
        bad = [i + 1 for i, r in enumerate(reps) if not r.ok]
        lines.append(
            "threshold structure (Theorems 3.3 structural_thm_full_CSI_alt / 5.1 "
            "structural_thm_full_CSI): "
            + ("holds at every stage" if not bad else f"violated at stages {bad}")
        )
        lines.append("  thresholds T_k(n_e) (largest waiting n) per stage:")
        for i, r in enumerate(reps):
            lines.append(
                f"    k={i + 1:>2d}: " + " ".join(str(int(t)) for t in r.n_threshold[: i + 1])
            )
    lines.append(f"solver dp: {res.solver.solve_time_s:.4f} s")
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


@render_dict.register
def _measurement_dict(res: MeasurementResult) -> dict:
    policy = {
        "transmit_probability": [p.tolist() for p in res.decisions],
        "indexing": "stage k: rows = receiver word i of F_{k-1}^i(P_bar+), columns = "
        + ("eavesdropper word j" if res.eavesdropper == "known" else "decision history h")
        + "; bit t = t-th map applied, g -> 0, f -> 1",
    }
    return _finite_head(res) | {
        "policy": policy,
        "structure_violations": measurement_violations(res),
    }


@render_text.register
def _measurement_text(res: MeasurementResult, title: str = "", stage: int | None = None) -> str:
    lines = [title] if title else []
    lines.append(
        f"status     {res.status}   (method {res.method}, sends measurement, {res.eavesdropper} "
        f"eavesdropper, horizon K={res.horizon})"
    )
    lines.append(f"objective  {res.objective:.12g}   (sum over k = 1..K)")
    for m, v in res.metrics.items():
        lines.append(f"  {m:<20s} {v:.12g}   (time average)")
    v = measurement_violations(res)
    thm = (
        "Theorem 6.1, structural_thm_full_CSI_tx_meas"
        if res.eavesdropper == "known"
        else "Theorem 6.3, fixed_Pi_e_thm_partial_CSI_tx_meas"
    )
    lines.append(
        f"threshold structure in the Loewner order ({thm}): part (i) violations per stage {v['i']}"
        + (f", part (ii) {v['ii']}" if v["ii"] else "")
    )
    lines.append(f"solver dp: {res.solver.solve_time_s:.4f} s")
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)
