"""The human report of every result: ``result.summary()`` (what ``secopt solve`` prints).

This module registers :func:`secopt.solvers.result.render_text` for each result type. It
shows the untruncated values of the returned policy and marks every metric not ``exact``
or ``converged``, with the truncated model's number labelled as such; states are named
through the model's :class:`~secopt.mdp.core.StateLayout`.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.structure import (
    belief_violations,
    check_finite_belief_thresholds,
    check_finite_thresholds,
    check_thresholds,
    measurement_violations,
)
from secopt.base.tolerances import RANDOMIZED_TOL
from secopt.io.contract import chain_of, sense_note
from secopt.io.generic import action_text, policy_lines
from secopt.models.extension import estimation
from secopt.models.measurement_dp import MeasurementResult
from secopt.models.results import EstimationFiniteResult, EstimationResult, as_estimation
from secopt.solvers.result import (
    FiniteResult,
    StationaryResult,
    render_text,
)

__all__: list[str] = []


def _cell(p: float) -> str:
    if p <= RANDOMIZED_TOL:
        return "0"
    if p >= 1 - RANDOMIZED_TOL:
        return "1"
    return "p"


def _legend(model) -> str:
    if model.n_actions > 2:
        return f"0 wait, 1..{model.n_actions - 1} power level, p randomized"
    return "1 transmit, 0 wait, p randomized"


def _cells(model, policy: np.ndarray) -> np.ndarray:
    """Per state, the character shown: ``0``/``1`` (wait/transmit), the level, or ``p``."""
    policy = np.asarray(policy, dtype=float)
    if model.n_actions == 2:
        return np.array([_cell(p) for p in estimation(model).transmit_probability(policy)])
    best = np.argmax(policy, axis=1)
    out = best.astype(str)
    out[policy.max(axis=1) < 1 - RANDOMIZED_TOL] = "p"
    return out


def _mix(model, row: np.ndarray) -> str:
    """How a randomized state mixes: its transmit probability, or each action's."""
    if (est := estimation(model)) is None:
        return action_text(model, row)
    if model.n_actions == 2:
        return f"transmit probability {float(est.transmit_probability(row)):.12g}"
    return ", ".join(f"{a} {p:.12g}" for a, p in zip(model.actions, row, strict=True) if p > 0)


def _slices(layout) -> list[tuple[str, int | None]]:
    """``(label, index)`` of each channel state (one unnamed slice without one)."""
    if "c" not in layout.names:
        return [("", None)]
    return [(layout.value_label("c", c), c) for c in range(layout.shape[-1])]


def _grid_lines(cells: np.ndarray, names: tuple[str, str], k: int, legend: str) -> list[str]:
    lines = [f"policy (rows {names[0]} = 0..{k}, columns {names[1]} = 0..{k}; {legend}):"]
    for n in range(k + 1):
        lines.append(f"  {n:>3d} " + "".join(cells[n, : k + 1]))
    return lines


def _belief_lines(res: EstimationResult) -> list[str]:
    """Per-belief thresholds (Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt's analogue), per
    channel state on a Markov link."""
    lay = res.model.layout
    grid = res.grid()
    M = grid.shape[0] - 1
    mass = lay.grid(res.distribution).reshape(M + 1, -1)  # columns: belief (x channel state)
    flat = grid.reshape(M + 1, -1)
    visited = mass.sum(axis=0) > 0
    transmits = flat >= 0.5
    thr = np.where(transmits.any(axis=0), np.argmax(transmits, axis=0), M + 1)
    what = "beliefs" if grid.ndim == 2 else "(belief, channel state) pairs"
    lines = [
        f"policy: {int(visited.sum())} of {flat.shape[1]} {what} visited; transmit iff "
        "n >= threshold(belief" + ("" if grid.ndim == 2 else ", channel state") + ")"
    ]
    symbols = res.extension.params.beliefs.alphabet
    if symbols.size > 2:  # the histories' symbols are not the decisions
        lines.append(
            "  history symbols: 0 wait"
            + "".join(f", {k} lambda_e = {q:.6g}" for k, q in enumerate(symbols) if k)
        )
    vals, counts = np.unique(thr[visited], return_counts=True)
    lines.append(
        f"  thresholds over visited {what}: "
        + ", ".join(
            f"n*={v if v <= M else 'never'}: {c}" for v, c in zip(vals, counts, strict=True)
        )
    )
    for j in np.argsort(-mass.sum(axis=0))[:8]:
        if mass[:, j].sum() <= 0:
            continue
        b, *c = np.unravel_index(j, grid.shape[1:])
        where = f"  channel {lay.value_label('c', int(c[0]))}" if c else ""
        lines.append(
            f"  belief {lay.value_label('belief', int(b)):>32s}{where}  mass "
            f"{mass[:, j].sum():.3g}  threshold n*={thr[j] if thr[j] <= M else 'never'}"
        )
    viol = belief_violations(flat, mass > 0)
    lines.append(
        "threshold in n for each belief (analogue of Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt): "
        + ("holds" if not viol else f"{len(viol)} violation(s)")
    )
    return lines


def _policy_lines(res: StationaryResult, max_grid: int) -> list[str]:
    if not isinstance(res, EstimationResult):  # a user's model (secopt.io.generic)
        label = "gain per state" if res.gain is not None else ""
        return policy_lines(res.model, res.policy, res.distribution, res.gain, label)
    lay = res.model.layout
    if "belief" in lay.names:
        return _belief_lines(res)
    grid, mass = res.grid(), lay.grid(res.distribution)
    cells = lay.grid(_cells(res.model, res.policy))
    N = grid.shape[0] - 1
    slices = _slices(lay)
    k = min(N, max_grid if len(slices) == 1 else min(max_grid, 15))
    lines, verdicts = [], []
    for label, c in slices:
        g, m, ce = (grid, mass, cells) if c is None else (grid[..., c], mass[..., c], cells[..., c])
        if c is not None:
            lines.append(f"channel state {label} (long-run share {m.sum():.4g}):")
        lines += _grid_lines(ce, lay.names[:2], k, _legend(res.model))
        rep = check_thresholds(g, m > 0)
        bad = len(rep.violations_n) + len(rep.violations_ne)
        verdicts.append((label, "holds" if rep.ok else f"{bad} violation(s)"))
        if c is not None:
            lines.append(
                f"  thresholds T(n_e), n_e = 0..{k} (transmit iff n >= T, as in evaluate "
                "--policy threshold:T): "
                + " ".join(str(int(t) + 1) if t < N else "never" for t in rep.n_threshold[: k + 1])
            )
    if k < N:
        lines.append(f"  (grid cut at {k}; the JSON output has all {N + 1}x{N + 1} entries)")
    where = "on visited states" + (" per channel state" if len(verdicts) > 1 else "")
    lines.append(
        f"threshold structure (Theorem 5.7, infinite_horizon_thm) {where}: "
        + "; ".join(f"{lab + ': ' if lab else ''}{v}" for lab, v in verdicts)
    )
    return lines


@render_text.register
def _stationary_text(res: StationaryResult, title: str = "", max_grid: int = 30) -> str:
    res = as_estimation(res) or res  # a counter model's truncation and transmissions
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method {res.method}{sense_note(res)})")
    N = res.truncation.N if isinstance(res, EstimationResult) else None
    lines.append(
        f"objective  {res.objective:.12g}"
        + (
            ""
            if res.objective == res.truncated.objective
            else f"   [truncated model N={N}: {res.truncated.objective:.12g}]"
        )
    )
    for m, v in res.metrics.items():
        st = res.metric_status.get(m, "exact")
        mark = ""
        if st not in ("exact", "converged"):
            why = res.metric_reasons.get(m, "")
            mark = f"   [{st}{': ' + why if why else ''}; truncated model N={N}: {res.truncated.metrics[m]:.12g}]"
        elif st == "converged":
            mark = "   (converged)"
        lines.append(f"  {m:<20s} {v:.12g}{mark}")
    if N is not None and res.extension.tails:
        lines.append(
            "(objective and metrics: the policy extended beyond N by its boundary action, "
            "evaluated without truncation)"
        )
    if N is not None:
        lines.append(
            f"truncation N={N}, boundary mass {res.boundary_mass:.3g}; "
            f"randomized states {res.randomized_states}"
        )
    else:
        lines.append(f"randomized states {res.randomized_states}")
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
        untr = (
            ""
            if b.truncated_value is None or b.value == b.truncated_value
            else (f" (untruncated {b.value:.10g}, slack {b.slack():.6g})")
        )
        shown = b.value if b.truncated_value is None else b.truncated_value
        lines.append(
            f"constraint {b.metric} {b.sense} {b.bound:g}: value {shown:.10g}{untr}, "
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
                f"{lay.label(s)}, {_mix(res.model, res.policy[s])}" for s in res.basis.randomized
            )
            lines.append(f"basic solution: randomizes only at {where}")
        elif res.basis.basic:
            lines.append("basic solution: deterministic")
        else:
            lines.append(f"not basic: {res.basis.note or res.basis.method}")
    cert = res.certificate
    if cert is not None and not cert.error:
        lines.append(
            f"duality certificate (policy iteration on the Lagrangian): dual value "
            f"{cert.dual_value:.12g}, "
            f"gap {cert.gap:.2g}"
        )
    elif cert is not None:
        lines.append(f"duality certificate failed: {cert.error}")
    ch = chain_of(res)
    if ch is not None:
        lines.append(
            f"chain of the policy: {ch.reachable} reachable states, {ch.recurrent_classes} "
            f"recurrent class(es) of size {list(ch.class_sizes)} and period {list(ch.periods)}, "
            f"{ch.transient} transient"
        )
    st = res.solver
    line = f"solver {st.name} ({st.status}): setup {st.setup_time_s:.3f} s, solve {st.solve_time_s:.3f} s"
    lines += [line] + ([f"route: {st.route}"] if st.route else [])
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


@render_text.register
def _finite_text(res: FiniteResult, title: str = "", stage: int | None = None) -> str:
    res = as_estimation(res) or res
    K = res.horizon
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method {res.method}, horizon K={K}{sense_note(res)})")
    lines.append(f"objective  {res.objective:.12g}   (sum over k = 1..K)")
    for m, v in res.metrics.items():
        lines.append(f"  {m:<20s} {v:.12g}   (time average)")
    k = stage or max(1, min(K, 4))
    lay = res.model.layout
    if not isinstance(res, EstimationFiniteResult):  # a user's model (secopt.io.generic)
        lines += policy_lines(
            res.model,
            res.policy[k - 1],
            res.distribution[k - 1],
            res.values[k - 1],
            f"stage k={k}, optimal value to go",
            "(not reachable at this stage)",
        )
        lines.append(f"solver dp: {res.solver.solve_time_s:.4f} s")
        lines += [f"note: {n}" for n in res.notes]
        return "\n".join(lines)
    grid = res.stage_grid(k)
    if "belief" in lay.names:
        shape = grid.shape[1:]
        grid = grid.reshape(grid.shape[0], -1)
        mass = lay.grid(res.distribution[k - 1]).reshape(grid.shape)
        visited = np.flatnonzero(mass.sum(axis=0) > 0)
        lines.append(f"policy at stage k={k}: transmit iff n >= threshold, per reachable belief:")
        for j in visited[:16]:
            b, *c = np.unravel_index(j, shape)
            col = grid[:, j]
            t = int(np.argmax(col >= 0.5)) if col.max() >= 0.5 else None
            where = f"  channel {lay.value_label('c', int(c[0]))}" if c else ""
            lines.append(
                f"  belief {lay.value_label('belief', int(b)):>32s}{where}  mass "
                f"{mass[:, j].sum():.3g}  n* = {t if t is not None else 'never'}"
            )
        if visited.size > 16:
            lines.append(
                f"  ({visited.size - 16} more beliefs; the JSON output has the full policy)"
            )
        bad = [i + 1 for i, v in enumerate(check_finite_belief_thresholds(res)) if v]
        lines.append(
            "threshold in n per belief (Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt): "
            + ("holds at every stage" if not bad else f"violated at stages {bad}")
        )
    else:
        cells = lay.grid(_cells(res.model, res.policy[k - 1]))
        for label, c in _slices(lay):
            ce = cells if c is None else cells[..., c]
            lines.append(
                f"policy at stage k={k}"
                + (f", channel state {label}" if c is not None else "")
                + f" (rows n = 0..{k - 1}, columns n_e = 0..{k - 1}; reachable states; "
                f"{_legend(res.model)}):"
            )
            for n in range(k):
                lines.append(f"  {n:>3d} " + "".join(ce[n, :k]))
            reps = check_finite_thresholds(res, channel_state=c)
            bad = [i + 1 for i, r in enumerate(reps) if not r.ok]
            lines.append(
                "threshold structure (Theorems 3.3 structural_thm_full_CSI_alt / 5.1 "
                "structural_thm_full_CSI)"
                + (f" in channel state {label}" if c is not None else "")
                + ": "
                + ("holds at every stage" if not bad else f"violated at stages {bad}")
            )
            lines.append("  thresholds T_k(n_e) per stage (transmit iff n >= T):")
            for i, r in enumerate(reps):
                lines.append(
                    f"    k={i + 1:>2d}: "
                    + " ".join(str(int(t) + 1) for t in r.n_threshold[: i + 1])
                )
    lines.append(f"solver dp: {res.solver.solve_time_s:.4f} s")
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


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
    lines += _violating_pairs(v, res.eavesdropper)
    if res.link is not None:
        lines += _link_decisions(res)
    lines.append(f"solver dp: {res.solver.solve_time_s:.4f} s")
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


def _link_decisions(res: MeasurementResult) -> list[str]:
    """Per stage and channel state, how the reachable states act (a Markov link or power
    levels: the decision arrays have a channel axis and hold action indices)."""
    names = res.link.action_names
    lines = ["decisions on the reachable states (per stage k, then per channel state):"]
    for k in range(1, res.horizon + 1):
        parts = []
        for c, state in enumerate(res.link.states):
            reach = res.reachable[k - 1][..., c]
            if not reach.any():
                continue
            counts = np.bincount(res.decisions[k - 1][..., c][reach], minlength=len(names))
            what = ", ".join(f"{n} {int(m)}" for n, m in zip(names, counts, strict=True) if m)
            parts.append(f"{state}: {what}")
        lines.append(f"  k={k}: " + "; ".join(parts))
    return lines


#: violating pairs a report lists (``--json`` lists up to ``MAX_LISTED_PAIRS``)
REPORT_PAIRS = 10


def _violating_pairs(v: dict, eavesdropper: str) -> list[str]:
    """The first :data:`REPORT_PAIRS` violating pairs, one line each, and how many more."""
    if not v["pairs"]:
        return []
    column = "eavesdropper word" if eavesdropper == "known" else "decision history"
    lines = [
        "violating pairs (words: the maps applied to P_bar+, in order; (i) the smaller P "
        f"transmits and the larger waits at the same {column}"
        + (
            "; (ii) the smaller P_e waits and the larger transmits at the same receiver word)"
            if eavesdropper == "known"
            else ")"
        )
    ]
    for p in v["pairs"][:REPORT_PAIRS]:
        X, at = ("P", column) if p["part"] == "i" else ("P_e", "receiver word")
        more = f" (and {p['shared_count'] - 1} more)" if p["shared_count"] > 1 else ""
        lines.append(
            f"  k = {p['stage']} ({p['part']}): {X}[{p['smaller']}] <= {X}[{p['larger']}]"
            f" at {at} {p['shared']}{more}"
        )
    rest = len(v["pairs"]) - REPORT_PAIRS
    if rest > 0 or not v["listed_all"]:
        lines.append(
            f"  ... {max(rest, 0):,} more pairs listed"
            + ("" if v["listed_all"] else ", and more beyond the listing limit")
            + " in --json (structure_violations.pairs)"
        )
    return lines
