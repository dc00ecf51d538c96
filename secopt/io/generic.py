"""Reports and JSON for any model: a user's states, actions and metrics, no paper concepts.

:mod:`secopt.io.report` calls :func:`policy_lines` (and :mod:`secopt.io.contract` its
``policy_json``) for a model without the estimation extension (a user's model),
and this module registers the renderers of :class:`~secopt.solvers.valued.DiscountedResult`,
:class:`~secopt.solvers.valued.TotalResult` and :class:`~secopt.solvers.result.InfeasibleResult`.
Every state is named through the model's :class:`~secopt.mdp.layout.StateLayout` (any
number of coordinates) and every action by its name.
"""

from __future__ import annotations

import numpy as np

from secopt.base.tolerances import RANDOMIZED_TOL
from secopt.io.contract import jsonable, jsonable_float, policy_json, sense_note, state_entry
from secopt.solvers.result import InfeasibleResult, render_dict, render_text
from secopt.solvers.valued import DiscountedResult, TotalResult

__all__ = ["policy_lines", "action_text", "bound_lines"]

#: a policy with at most this many states is listed state by state
MAX_LISTED = 40


def action_text(model, row: np.ndarray) -> str:
    """``"repair"``, or ``"keep 0.3, repair 0.7"`` for a randomized state."""
    row = np.asarray(row, dtype=float)
    if row.max() >= 1.0 - RANDOMIZED_TOL:
        return model.actions[int(np.argmax(row))]
    return ", ".join(f"{a} {p:.12g}" for a, p in zip(model.actions, row, strict=True) if p > 0)


def policy_lines(
    model, policy: np.ndarray, weight, values=None, label="", unweighted="(no long-run mass)"
) -> list[str]:
    """The policy state by state (up to :data:`MAX_LISTED` states), else per-action counts.

    ``weight`` (long-run mass or discounted frequency) marks the states without any with
    ``unweighted``; ``values`` (gain or value per state) are shown beside each state.
    """
    S = model.n_states
    lines = []
    if S <= MAX_LISTED:
        lines.append(f"policy ({S} states{'; ' + label if label else ''}):")
        labels = [model.layout.label(s) for s in range(S)]
        acts = [action_text(model, policy[s]) for s in range(S)]
        wl, wa = max(map(len, labels)), max(map(len, acts))
        for s in range(S):
            extra = "" if values is None else f"   {values[s]:.12g}"
            seen = "" if weight is None or weight[s] > 0 else f"   {unweighted}"
            lines.append(f"  {labels[s]:<{wl}s}   {acts[s]:<{wa}s}{extra}{seen}".rstrip())
        return lines
    best = np.argmax(policy, axis=1)
    counts = np.bincount(best, minlength=model.n_actions)
    lines.append(
        f"policy over {S} states (action: number of states where it is the likeliest): "
        + ", ".join(f"{a}: {int(k)}" for a, k in zip(model.actions, counts, strict=True) if k)
        + f"; randomized in {int(np.sum(policy.max(axis=1) < 1 - RANDOMIZED_TOL))}"
    )
    if weight is not None:
        lines.append(f"  states with positive weight: {int(np.sum(weight > 0))} of {S}")
    return lines


def bound_lines(bounds) -> list[str]:
    lines = [
        f"constraint {b.metric} {b.sense} {b.bound:g}: value {b.value:.12g}, "
        f"multiplier {b.multiplier:.6g}{' (active)' if b.active else ''}"
        for b in bounds
    ]
    if bounds:
        lines.append(
            "  (multiplier = shadow price: relaxing a bound by d improves the objective by "
            "~multiplier*d)"
        )
    return lines


@render_text.register
def _discounted_text(res: DiscountedResult, title: str = "") -> str:
    return _policy_report(
        res, title, f"discount {res.discount:g}", "discounted total from the start",
        "(never reached from the start)",
    )  # fmt: skip


@render_text.register
def _total_text(res: TotalResult, title: str = "") -> str:
    return _policy_report(
        res, title, f"until {int(res.target.sum())} target state(s)",
        "expected total until the target, from the start", "(not visited from the start)",
    )  # fmt: skip


def _policy_report(res, title: str, criterion: str, reading: str, unvisited: str) -> str:
    lines = [title] if title else []
    lines.append(f"status     {res.status}   (method {res.method}, {criterion}{sense_note(res)})")
    lines.append(f"objective  {res.objective:.12g}   ({reading})")
    lines += [f"  {m:<20s} {v:.12g}" for m, v in res.metrics.items()]
    mass = None
    if res.occupation is not None:
        mass = np.bincount(res.model.state_of, res.occupation, res.model.n_states)
    lines += policy_lines(res.model, res.policy, mass, res.values, "value per state", unvisited)
    lines += bound_lines(res.bounds)
    cert = res.certificate
    if cert is not None:
        lines.append(
            f"duality certificate (policy iteration on the Lagrangian): dual value "
            f"{cert.dual_value:.12g}, gap {cert.gap:.2g}"
        )
    st = res.solver
    lines.append(f"solver {st.name} ({st.status}): solve {st.solve_time_s:.3f} s")
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


@render_dict.register
def _discounted_dict(res: DiscountedResult) -> dict:
    return _policy_dict(res, {"criterion": "discounted", "discount": res.discount})


@render_dict.register
def _total_dict(res: TotalResult) -> dict:
    return _policy_dict(
        res,
        {
            "criterion": "total",
            "target": [int(s) for s in np.flatnonzero(res.target)],
            "infinite_states": [int(s) for s in res.infinite_states],
        },
    )


def _policy_dict(res, criterion: dict) -> dict:
    model = res.model
    out = {
        "status": res.status,
        "success": res.success,
        "message": res.message,
        **criterion,
        "objective": jsonable_float(res.objective),
        "metrics": {m: jsonable_float(v) for m, v in res.metrics.items()},
        "values": [jsonable_float(v) for v in res.values],
        "policy": policy_json(model, res.policy),
        "randomized_states": res.randomized_states,
        "method": res.method,
        "iterations": int(res.iterations),
        "notes": list(res.notes),
    }
    if res.bounds:
        out["constraints"] = [jsonable(vars(b)) for b in res.bounds]
        out["randomized"] = [
            state_entry(model, s, res.policy)
            for s in np.flatnonzero(res.policy.max(axis=1) < 1 - RANDOMIZED_TOL)
        ]
    if res.certificate is not None:
        out["duality"] = jsonable(vars(res.certificate))
    return out


@render_text.register
def _infeasible_text(res: InfeasibleResult, title: str = "") -> str:
    lines = [title] if title else []
    lines.append(f"status     infeasible   (method {res.method})")
    lines.append(f"  {res.message}")
    lines += [
        f"  {m:<20s} achievable in [{lo:.12g}, {hi:.12g}]" for m, (lo, hi) in res.ranges.items()
    ]
    return "\n".join(lines)


@render_dict.register
def _infeasible_dict(res: InfeasibleResult) -> dict:
    """The shape of the CLI's infeasible JSON (docs/output.md, "Exit codes")."""
    return {
        "status": "infeasible",
        "success": False,
        "message": res.message,
        "method": res.method,
        "ranges": {
            m: [jsonable_float(lo), jsonable_float(hi)] for m, (lo, hi) in res.ranges.items()
        },
        "conflict": res.conflict,
        "least": jsonable_float(res.least),
    }
