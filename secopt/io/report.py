"""JSON contract (SPEC.md §5) and the short human report of ``secopt solve``."""

from __future__ import annotations

import math

import numpy as np

from secopt.plant.objective import METRICS
from secopt.solvers.result import SolveResult
from secopt.analysis.structure import check_thresholds

__all__ = ["to_json", "human_report", "jsonable_float"]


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


def to_json(res: SolveResult) -> dict:
    """The contract keys of SPEC.md §5 for a solve result."""
    model = res.model
    N = model.info["N"]
    st = res.solver_stats
    if model.kind == "unknown":
        bs = model.info["beliefs"]
        B = bs.vectors.shape[0]
        grid = res.policy[:, -1].reshape(N + 1, B)
        policy = {
            "transmit_probability": np.round(grid, 15).tolist(),  # [n][belief]
            "beliefs": bs.vectors.tolist(),
            "histories": [bs.history(b) for b in range(B)],
        }
    else:
        grid = res.policy[:, -1].reshape(N + 1, N + 1)
        policy = {"transmit_probability": np.round(grid, 15).tolist()}
    out = {
        "status": res.status,
        "objective": jsonable_float(res.objective),
        "metrics": {m: jsonable_float(res.metrics[m]) for m in METRICS},
        "policy": policy,
        "randomized_states": int(res.randomized_states),
        "truncation": {"N": int(N), "boundary_mass": float(res.boundary_mass)},
        "solver": {
            "name": st.get("name"),
            "status": st.get("status"),
            "setup_time_s": float(st.get("setup_time_s", 0.0)),
            "solve_time_s": float(st.get("solve_time_s", 0.0)),
        },
        "method": res.method,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "notes": list(res.notes),
    }
    cc = res.extra.get("crosscheck")
    if cc is not None:
        out["crosscheck"] = {
            k: jsonable_float(v) if isinstance(v, float) else v for k, v in cc.items()
        }
    if res.extra.get("multipliers"):
        out["constraints"] = [
            {k: jsonable_float(v) if isinstance(v, float) else v for k, v in m.items()}
            for m in res.extra["multipliers"]
        ]
    if "chain" in res.extra:
        out["chain"] = res.extra["chain"]
    for k in ("duality", "basic"):
        if res.extra.get(k) is not None:
            out[k] = {
                a: jsonable_float(b) if isinstance(b, float) else b for a, b in res.extra[k].items()
            }
    for k in ("truncated_objective", "truncated_objective_2N"):
        if k in res.extra:
            out[k] = jsonable_float(res.extra[k])
    return out


def _cell(p: float) -> str:
    if p <= 1e-9:
        return "0"
    if p >= 1 - 1e-9:
        return "1"
    return "p"


def human_report(res: SolveResult, title: str = "", max_grid: int = 30) -> str:
    """A short text report: objective, metrics, policy grid, truncation, cross-check."""
    N = res.model.info["N"]
    lines = []
    if title:
        lines.append(title)
    lines.append(f"status     {res.status}   (method {res.method})")
    lines.append(f"objective  {res.objective:.12g}")
    for m in METRICS:
        lines.append(f"  {m:<20s} {res.metrics[m]:.12g}")
    lines.append(
        f"truncation N={N}, boundary mass {res.boundary_mass:.3g}; "
        f"randomized states {res.randomized_states}"
    )
    if res.model.kind == "unknown":
        lines.extend(_belief_summary(res))
        _tail(res, lines)
        return "\n".join(lines)
    grid = res.policy[:, -1].reshape(N + 1, N + 1)
    visited = (res.distribution > 0).reshape(N + 1, N + 1)
    rep = check_thresholds(grid, visited)
    k = min(N, max_grid)
    lines.append(
        f"policy (rows n = 0..{k}, columns n_e = 0..{k}; 1 transmit, 0 wait, p randomized):"
    )
    for n in range(k + 1):
        lines.append(f"  {n:>3d} " + "".join(_cell(p) for p in grid[n, : k + 1]))
    if k < N:
        lines.append(f"  (grid cut at {k}; --json has all {N + 1}x{N + 1} entries)")
    lines.append(
        "threshold structure (theorem infinite_horizon_thm) on visited states: "
        + ("holds" if rep.ok else f"{len(rep.violations_n) + len(rep.violations_ne)} violation(s)")
    )
    _tail(res, lines)
    return "\n".join(lines)


def _belief_summary(res: SolveResult) -> list[str]:
    """Per-belief thresholds (theorem fixed_Pi_e_thm_partial_CSI_alt's analogue)."""
    N = res.model.info["N"]
    bs = res.model.info["beliefs"]
    B = bs.vectors.shape[0]
    grid = res.policy[:, -1].reshape(N + 1, B)
    mass = res.distribution.reshape(N + 1, B)
    visited_b = mass.sum(axis=0) > 0
    rep = check_thresholds(grid, mass > 0)
    thr = np.array(
        [int(np.argmax(grid[:, b] >= 0.5)) if grid[:, b].max() >= 0.5 else N + 1 for b in range(B)]
    )
    lines = [
        f"policy: {int(visited_b.sum())} of {B} beliefs visited; transmit iff n >= threshold(belief)"
    ]
    vals, counts = np.unique(thr[visited_b], return_counts=True)
    lines.append(
        "  thresholds over visited beliefs: "
        + ", ".join(
            f"n*={v if v <= N else 'never'}: {c}" for v, c in zip(vals, counts, strict=True)
        )
    )
    top = np.argsort(-mass.sum(axis=0))[:8]
    for b in top:
        if mass[:, b].sum() <= 0:
            continue
        lines.append(
            f"  belief {bs.history(b):>14s}  mass {mass[:, b].sum():.3g}  threshold n*={thr[b] if thr[b] <= N else 'never'}"
        )
    lines.append(
        "threshold in n for each belief (analogue of theorem fixed_Pi_e_thm_partial_CSI_alt): "
        + ("holds" if not rep.violations_n else f"{len(rep.violations_n)} violation(s)")
    )
    return lines


def _tail(res: SolveResult, lines: list) -> None:
    N = res.model.info["N"]
    cc = res.extra.get("crosscheck")
    if cc is not None and cc.get("rvi") is not None:
        lines.append(
            f"cross-check: LP {cc['lp']:.15g}  RVI {cc['rvi']:.15g}  "
            f"relative difference {cc['relative_difference']:.2g}; "
            f"policy mismatches {cc['policy_mismatches']} (ties {cc['ties']})"
        )
    for m in res.extra.get("multipliers", []):
        lines.append(
            f"constraint {m['metric']} {m['sense']} {m['bound']:g}: value {m['value']:.10g}, "
            f"multiplier {m['multiplier']:.6g}{' (active)' if m['active'] else ''}"
        )
    if res.extra.get("multipliers"):
        lines.append(
            "  (multiplier = shadow price: relaxing a bound by d improves the objective by ~multiplier*d)"
        )
    basic = res.extra.get("basic")
    if basic:
        where = basic.get("randomized_state")
        if where is not None:
            n, ne = divmod(int(where), N + 1)
            lines.append(
                f"basic solution: randomizes only at (n, n_e) = ({n}, {ne}), transmit "
                f"probability {basic['probability']:.12g}"
            )
        elif basic.get("basic"):
            lines.append("basic solution: deterministic")
    dual = res.extra.get("duality")
    if dual and "gap" in dual:
        lines.append(
            f"duality certificate (RVI on the Lagrangian): dual value {dual['dual_value']:.12g}, "
            f"gap {dual['gap']:.2g}"
        )
    ch = res.extra.get("chain")
    if ch:
        lines.append(
            f"chain of the policy: {ch['reachable']} reachable states, {ch['recurrent_classes']} "
            f"recurrent class(es) of size {ch['class_sizes']} and period {ch['periods']}, "
            f"{ch['transient']} transient"
        )
    st = res.solver_stats
    lines.append(
        f"solver {st.get('name')} ({st.get('status')}): setup {st.get('setup_time_s', 0):.3f} s, "
        f"solve {st.get('solve_time_s', 0):.3f} s"
    )
    for note in res.notes:
        lines.append(f"note: {note}")


def finite_to_json(res) -> dict:
    """SPEC.md §5 keys for a finite-horizon result; policy is ``[k-1][n][n_e]``."""
    model, K = res.model, res.horizon
    S = model.n_states
    if model.kind == "known":
        tp = res.policy.reshape(K, K + 1, K + 1)
        policy = {"transmit_probability": tp.tolist()}
    else:
        bs = model.info["beliefs"]
        B = bs.vectors.shape[0]
        policy = {
            "transmit_probability": res.policy.reshape(K, S // B, B).tolist(),  # [k-1][n][belief]
            "beliefs": bs.vectors.tolist(),
            "histories": [bs.history(b) for b in range(B)],
        }
    return _finite_common(res, policy)


def _finite_common(res, policy: dict) -> dict:
    """Keys shared by every finite-horizon JSON object (SPEC.md §5)."""
    st = res.solver_stats
    return {
        "status": res.status,
        "objective": jsonable_float(res.objective),
        "metrics": {m: jsonable_float(res.metrics[m]) for m in METRICS},
        "stage_metrics": {m: [float(v) for v in res.stage_metrics[m]] for m in METRICS},
        "policy": policy,
        "randomized_states": 0,
        "horizon": res.horizon,
        "solver": {k: st.get(k) for k in ("name", "status", "setup_time_s", "solve_time_s")},
        "method": res.method,
        "notes": list(res.notes),
    }


def finite_report(res, title: str = "", stage: int | None = None) -> str:
    """Text report of a finite-horizon result with the policy grid of one stage."""
    from secopt.analysis.structure import check_finite_thresholds

    K = res.horizon
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method dp, horizon K={K})")
    lines.append(f"objective  {res.objective:.12g}   (sum over k = 1..K)")
    for m in METRICS:
        lines.append(f"  {m:<20s} {res.metrics[m]:.12g}   (time average)")
    if res.model.kind == "known":
        k = stage or max(1, min(K, 4))
        grid = res.stage_grid(k)
        lines.append(
            f"policy at stage k={k} (rows n = 0..{k - 1}, columns n_e = 0..{k - 1}; reachable states):"
        )
        for n in range(k):
            lines.append(f"  {n:>3d} " + "".join(_cell(p) for p in grid[n, :k]))
        reps = check_finite_thresholds(res)
        bad = [i + 1 for i, r in enumerate(reps) if not r.ok]
        lines.append(
            "threshold structure (theorems structural_thm_full_CSI_alt / structural_thm_full_CSI): "
            + ("holds at every stage" if not bad else f"violated at stages {bad}")
        )
        lines.append("  thresholds T_k(n_e) (largest waiting n) per stage:")
        for i, r in enumerate(reps[: min(K, 10)]):
            lines.append(
                f"    k={i + 1:>2d}: " + " ".join(str(int(t)) for t in r.n_threshold[: i + 1])
            )
    st = res.solver_stats
    lines.append(f"solver dp: {st['solve_time_s']:.4f} s")
    return "\n".join(lines)


def plot_stage(res, k: int, path: str, title: str = "") -> None:
    """Heat map of nu*_k over (n, n_e) (the paper's Figs. threshold_plot / threshold_plot2)."""
    from secopt.io.plotting import pyplot

    plt = pyplot()
    if getattr(res, "horizon", None) is not None:
        grid = res.stage_grid(k)[:k, :k]
        label = f"k = {k}"
    else:
        N = res.model.info["N"]
        grid = res.policy[:, -1].reshape(N + 1, N + 1)
        label = "stationary"
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    im = ax.imshow(grid, origin="lower", cmap="Greys", vmin=0, vmax=1, aspect="equal")
    ax.set_xlabel("$n_e$  ($P_{e,k-1|k-1} = f^{n_e}(\\bar P)$)")
    ax.set_ylabel("$n$  ($P_{k-1|k-1} = f^{n}(\\bar P)$)")
    ax.set_title(title or f"$\\nu^*$ ({label}); black = transmit", fontsize=9)
    ax.set_xticks(range(grid.shape[1]))
    ax.set_yticks(range(grid.shape[0]))
    fig.colorbar(im, ax=ax, ticks=[0, 1], fraction=0.046)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def measurement_to_json(res) -> dict:
    """JSON for sends = 'measurement': policy[k-1][i][j] over covariance words."""
    from secopt.models.measurement import measurement_violations

    policy = {
        "transmit_probability": [p.tolist() for p in res.policy],
        "indexing": "stage k: rows = receiver word i of F_{k-1}^i(P_bar+), columns = "
        + ("eavesdropper word j" if res.eavesdropper == "known" else "decision history h")
        + "; bit t = t-th map applied, g -> 0, f -> 1",
    }
    out = _finite_common(res, policy)
    out["structure_violations"] = measurement_violations(res)
    return out


def measurement_report(res, title: str = "") -> str:
    from secopt.models.measurement import measurement_violations

    lines = [title] if title else []
    lines.append(
        f"status     {res.status}   (method dp, sends measurement, {res.eavesdropper} "
        f"eavesdropper, horizon K={res.horizon})"
    )
    lines.append(f"objective  {res.objective:.12g}   (sum over k = 1..K)")
    for m in METRICS:
        lines.append(f"  {m:<20s} {res.metrics[m]:.12g}   (time average)")
    v = measurement_violations(res)
    lines.append(
        "threshold structure in the Loewner order (theorem "
        + (
            "structural_thm_full_CSI_tx_meas"
            if res.eavesdropper == "known"
            else "fixed_Pi_e_thm_partial_CSI_tx_meas"
        )
        + f"): part (i) violations per stage {v['i']}"
        + (f", part (ii) {v['ii']}" if v["ii"] else "")
    )
    lines.append(f"solver dp: {res.solver_stats['solve_time_s']:.4f} s")
    return "\n".join(lines)
