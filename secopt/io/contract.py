"""The JSON contract of every result (docs/output.md): ``result.to_dict()`` / ``to_json()``.

This module registers :func:`secopt.solvers.result.render_dict` for each result type.
Infinite values become the strings ``"inf"`` / ``"-inf"``; every state is named through the
model's :class:`~secopt.mdp.core.StateLayout`.
"""

from __future__ import annotations

import json
import math
import sys
import weakref

import numpy as np

from secopt.analysis.structure import measurement_violations
from secopt.mdp.structure import MAX_CHAIN_STATES, chain_structure
from secopt.models.beliefs import eavesdrop_alphabet
from secopt.models.extension import estimation
from secopt.models.measurement_dp import MeasurementResult
from secopt.models.results import as_estimation
from secopt.solvers.result import (
    FiniteResult,
    StationaryResult,
    render_dict,
)

__all__ = ["jsonable", "jsonable_float", "state_entry", "chain_of"]


def print_json(obj, allow_nan: bool = False) -> None:
    """``obj`` as one line of JSON on stdout (the ``--json`` output of every command); an
    infinite number is the string ``"inf"`` (``"-inf"``), NaN ``null`` (docs/output.md),
    wherever it is in ``obj``."""
    json.dump(obj if allow_nan else jsonable(obj), sys.stdout, allow_nan=allow_nan)
    sys.stdout.write("\n")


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


def policy_json(model, policy: np.ndarray) -> dict:
    """The policy for JSON: action probabilities on the layout's grid, and the names."""
    return {
        "action_probabilities": np.round(model.layout.grid(policy), 15).tolist(),
        "coordinates": list(model.layout.names),
        "shape": list(model.layout.shape),
        "actions": list(model.actions),
    }


def _layout_json(model) -> dict:
    out = {"coordinates": list(model.layout.names), "shape": list(model.layout.shape)}
    out["actions"] = list(model.actions)
    if "c" in model.layout.names:
        out["channel_states"] = [
            model.layout.value_label("c", c) for c in range(model.layout.shape[-1])
        ]
    params = getattr(estimation(model), "params", None)
    link = getattr(params, "link", None)
    if link is not None and link.has_energy:
        out["powers"] = list(link.power)
    beliefs = getattr(params, "beliefs", None)
    if beliefs is not None:
        out["beliefs"] = beliefs.vectors.tolist()
        out["histories"] = [beliefs.history(b) for b in range(beliefs.vectors.shape[0])]
        out["belief_symbols"] = beliefs.alphabet.tolist()
    return out


def _solver_json(res) -> dict:
    st = res.solver
    return {
        "name": st.name,
        "status": st.status,
        "setup_time_s": float(st.setup_time_s),
        "solve_time_s": float(st.solve_time_s),
        "route": st.route,
    }


def sense_note(res) -> str:
    """``", maximised"`` for a maximisation's report (the objective is a maximum)."""
    return ", maximised" if res.sense == "max" else ""


def _head(res) -> dict:
    return {
        "status": res.status,
        "success": res.success,
        "message": res.message,
        "sense": res.sense,
        "objective": jsonable_float(res.objective),
        "metrics": {m: jsonable_float(v) for m, v in res.metrics.items()},
    }


#: each result's chain structure, computed once for its report and its JSON
_CHAINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def chain_of(res: StationaryResult):
    """The chain structure of the result's policy (``None`` above MAX_CHAIN_STATES),
    computed once per result."""
    if res.model.n_states > MAX_CHAIN_STATES:
        return None
    if res not in _CHAINS:
        _CHAINS[res] = chain_structure(res.model, res.policy)
    return _CHAINS[res]


@render_dict.register
def _stationary_dict(res: StationaryResult) -> dict:
    model, est = res.model, as_estimation(res)
    if est is None:  # a user's model: actions by name (secopt.io.generic)
        policy = policy_json(model, res.policy)
    else:
        policy = {"transmit_probability": np.round(est.grid(), 15).tolist(), **_layout_json(model)}
    if est is not None and model.n_actions > 2:
        policy["action_probabilities"] = np.round(model.layout.grid(res.policy), 15).tolist()
    out = _head(res) | {
        "metric_status": dict(res.metric_status),
        "metric_reasons": dict(res.metric_reasons),
        "truncated": {
            "objective": jsonable_float(res.truncated.objective),
            "metrics": {m: jsonable_float(v) for m, v in res.truncated.metrics.items()},
        },
        "policy": policy,
        "randomized_states": int(res.randomized_states),
        "solver": _solver_json(res),
        "method": res.method,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "notes": list(res.notes),
    }
    if est is not None:
        out["truncation"] = {"N": est.truncation.N, "boundary_mass": float(est.boundary_mass)}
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
    chain = chain_of(res)
    if chain is not None:
        out["chain"] = jsonable(vars(chain))
    out["recurrent_classes"] = int(res.recurrent_classes)
    if res.gain is not None:
        out["gain"] = [jsonable_float(v) for v in res.gain]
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
    lay, est = res.model.layout, as_estimation(res)
    if est is None:  # a user's model: [k-1][state...][action]
        policy = policy_json(res.model, res.policy[0])
        policy["action_probabilities"] = [lay.grid(p).tolist() for p in res.policy]
        values = [[jsonable_float(v) for v in row] for row in res.values]
        return _finite_head(res) | {"policy": policy, "values": values}
    tp = np.stack([lay.grid(d) for d in est.transmit_decisions()])
    return _finite_head(res) | {
        "policy": {"transmit_probability": tp.tolist(), **_layout_json(res.model)}
    }


@render_dict.register
def _measurement_dict(res: MeasurementResult) -> dict:
    if res.link is None:
        policy = {
            "transmit_probability": [p.tolist() for p in res.decisions],
            "indexing": "stage k: rows = receiver word i of F_{k-1}^i(P_bar+), columns = "
            + ("eavesdropper word j" if res.eavesdropper == "known" else "decision history h")
            + "; bit t = t-th map applied, g -> 0, f -> 1",
        }
    else:  # a Markov link or power levels: action indices, the channel state last
        column = (
            "eavesdropper word j (bit t = t-th map, g -> 0, f -> 1)"
            if res.eavesdropper == "known"
            else "symbol history h (digit t in base Q = step t's symbol, belief_symbols)"
        )
        policy = {
            "transmit_probability": [(p > 0).astype(float).tolist() for p in res.decisions],
            "actions": [p.tolist() for p in res.decisions],
            "action_names": list(res.link.action_names),
            "channel_states": list(res.link.states),
            "indexing": "stage k: [receiver word i of F_{k-1}^i(P_bar+)]["
            + column
            + "][observed channel state]; actions: 0 waits, l transmits at level l",
        }
        if res.eavesdropper == "unknown":
            policy["belief_symbols"] = eavesdrop_alphabet(res.link)[0].tolist()
    return _finite_head(res) | {
        "policy": policy,
        "structure_violations": measurement_violations(res),
    }
