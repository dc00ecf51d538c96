r"""The estimation domain's finisher: the paper's statuses on the core's answers.

A model built by :func:`~secopt.models.known.known_model` or
:func:`~secopt.models.unknown.unknown_model` carries an
:class:`~secopt.models.extension.EstimationExtension`; the outermost solve on it ends
here (:mod:`secopt.solvers.finish`), so ``solve_lp``, ``solve_rvi``, ``solve_pi``,
:func:`secopt.solve` and :meth:`secopt.Problem.solve` give one status:

1. **classify** by the paper's theory (:func:`classify_problem`: eq. (13),
   stability_condition, and Theorem 3.4, infinite_horizon_unbounded_thm, for i.i.d.
   links; :func:`~secopt.models.link_theory.classify_link` for Markov links);
2. a problem with no finite optimum becomes ``diverges`` (objective ``inf``) or
   ``unbounded`` (objective ``-inf``); the truncated values, which move with ``N``, are
   kept in ``artefact`` (the truncated optimum at a larger ``N``, or without budgets the
   witness threshold policy's ``E[tr P_e]`` at ``N`` and ``2N``);
3. the returned policy is also a witness: if, extended beyond ``N``, its objective is
   ``-inf`` while it meets every constraint, the problem is ``unbounded`` whatever the
   theory could show;
4. notes: a bound met on the truncated model but not by the untruncated value (both
   slacks), several recurrent classes, and a boundary mass above
   :data:`~secopt.base.tolerances.BOUNDARY_WARN`, which also raises a
   :class:`~secopt.base.errors.TruncationWarning` unless the answer has converged in N:
   solved again at 2N (:func:`_settled`), the optimum's untruncated objective is the
   same, and the note says so instead.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from secopt.base.errors import SolverError, TruncationWarning, warn
from secopt.base.tolerances import BOUNDARY_WARN, CONVERGED_RTOL
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import Objective
from secopt.models.extension import EstimationExtension
from secopt.models.known import known_model
from secopt.models.link_theory import classify_link, threshold_policy, witness_levels
from secopt.models.results import EstimationResult, estimation_result
from secopt.plant.link import MarkovChannel
from secopt.plant.theory import Classification, classify
from secopt.solvers.average.pi import is_optimal
from secopt.solvers.average.rvi import rvi_result
from secopt.solvers.finish import finish_with
from secopt.solvers.result import Artefact, StationaryResult

__all__ = ["classify_problem", "witness_levels_of"]


#: verdicts kept (a problem is classified before its solve and again when it is finished;
#: with budgets the witness's exact evaluation can take a few hundred ms)
_VERDICTS: collections.OrderedDict = collections.OrderedDict()
_VERDICTS_KEPT = 16


def classify_problem(system, channel, objective: Objective, constraints=()) -> Classification:
    """What the theory says of an infinite-horizon problem (module docstring, step 1)."""
    constraints = tuple(constraints)
    key = (
        id(system),
        id(channel),
        tuple(sorted(objective.weights.items())),
        tuple((c.metric, c.at_most, c.at_least) for c in constraints),
    )
    kept = _VERDICTS.get(key)
    if kept is not None and kept[0] is system and kept[1] is channel:
        return kept[2]
    if isinstance(channel, MarkovChannel):
        verdict = classify_link(system, channel, objective, constraints)
    else:
        verdict = classify(system, channel, objective, constraints)
    _VERDICTS[key] = (system, channel, verdict)  # holds them: their ids stay theirs
    if len(_VERDICTS) > _VERDICTS_KEPT:
        _VERDICTS.popitem(last=False)
    return verdict


def witness_levels_of(channel):
    """Levels of the witness threshold policy: the receiver-stabilising rule (``None`` on
    an i.i.d. link)."""
    if isinstance(channel, MarkovChannel):
        return witness_levels(channel)
    return None


@finish_with.register(EstimationExtension)
def _finish(ext: EstimationExtension, model, res, objective, constraints, notes):
    res = estimation_result(res, ext)  # the truncation and transmissions, read off
    if not isinstance(res, StationaryResult) or ext.truncation is None:
        return res  # finite horizons are ordinary; a model without counters has no theory
    verdict = classify_problem(ext.system, ext.channel, objective, constraints)
    return _annotate(ext, model, res, objective, constraints, verdict, list(notes))


def _annotate(ext, model, res, objective, constraints, verdict, notes) -> EstimationResult:
    N = ext.truncation
    rewarded_inf = [m for m, w in objective.weights.items() if w < 0 and math.isinf(res.metrics[m])]
    if (
        verdict.ordinary
        and res.objective == -math.inf
        and all(c.holds(res.metrics[c.metric], rtol=1e-9) for c in constraints)
    ):
        why = res.metric_reasons.get(rewarded_inf[0], "") if rewarded_inf else ""
        verdict = Classification(
            "unbounded",
            "unbounded below: the returned policy, extended beyond N, meets every constraint "
            f"and has objective -inf ({rewarded_inf[0]}: {why})",
        )
    status, value, artefact, message = res.status, res.objective, None, "optimal"
    if verdict.status == "diverges":
        status, value, message = "diverges", math.inf, verdict.reason
        artefact = Artefact(res.truncated.objective)
        notes.append(verdict.reason + "; the truncated values shown are not the answer")
    elif verdict.status == "unbounded":
        status, value, message = "unbounded", -math.inf, verdict.reason
        artefact = _growth(ext, res, objective, constraints, verdict, N)
        moves = ", ".join(f"{v:.6g} at N={n}" for n, v in artefact.larger.items())
        notes.append(
            f"{verdict.reason}. Truncated optimum {res.truncated.objective:.6g} at N={N}"
            + (f" and {moves}" if moves else "")
            + " is an artefact of N; "
            + (
                "tighten the budgets or bound the rewarded metric"
                if constraints
                else "add a constraint or use the information objective"
            )
        )
        for n, v in artefact.witness.items():
            notes.append(
                f"witness: threshold t={artefact.witness_threshold} has E[tr P_e] = {v:.4g} "
                f"on the model truncated at N={n} (untruncated: inf)"
            )
    elif not math.isfinite(res.objective):
        notes.append(
            f"the returned policy, extended beyond N = {N}, has objective {res.objective}: "
            "the truncated optimum is set by the truncation; increase model.truncation"
        )
    for b in res.bounds:
        met = b.slack(b.truncated_value) >= -1e-9 * max(1.0, abs(b.bound))
        if met and not b.slack() >= -1e-9 * max(1.0, abs(b.bound)):
            notes.append(
                f"constraint {b.metric} {b.sense} {b.bound:g} holds on the truncated model "
                f"(slack {b.slack(b.truncated_value):.6g}) but not by the untruncated value "
                f"{b.value:.10g} (slack {b.slack():.6g}); increase model.truncation"
            )
    if res.recurrent_classes > 1:
        notes.append(
            f"the returned policy's chain has {res.recurrent_classes} recurrent classes "
            "reachable from the start state; metrics are averages weighted by absorption "
            "probabilities"
        )
    if res.boundary_mass > BOUNDARY_WARN and status == "optimal":
        settled = _settled(ext, model, res, objective, constraints)
        if settled:
            N2, again = settled
            notes.append(
                f"boundary mass {res.boundary_mass:.3g} at truncation N={N}, but the answer "
                f"has converged in N as far as doubling it shows: solved again at N={N2}, "
                f"the optimum's untruncated objective is the same ({again:.12g}, a change "
                f"of {abs(again - res.objective):.2g})"
            )
        else:
            msg = (
                f"boundary mass {res.boundary_mass:.3g} exceeds {BOUNDARY_WARN:g} at "
                f"truncation N={N}: the answer depends on N; increase model.truncation"
            )
            notes.append(msg)
            warn(msg, TruncationWarning)
    return res.replace(
        status=status,
        objective=value,
        message=message,
        artefact=artefact,
        notes=tuple(res.notes) + tuple(notes),
    )


#: the convergence check of a boundary-mass answer solves again at 2N on at most this
#: many states (one RVI; the known eavesdropper without budgets)
CONVERGENCE_CHECK_STATES = 100_000


def _settled(ext, model, res, objective, constraints) -> tuple[int, float] | None:
    """``(2N, objective)`` when the optimum at ``2N`` has the same untruncated objective as
    ``res`` (to :data:`~secopt.base.tolerances.CONVERGED_RTOL`): the answer has converged
    in N although the chain reaches the boundary (a stable plant whose optimum stops
    transmitting: ``f^n(P_bar)`` converges, so the costs beyond N barely move).

    First, the certificate: ``res``'s policy extended to ``2N`` (each state takes the
    action of its counters clipped at N, as the untruncated evaluation extends it) is
    optimal there if one Howard step improves no state (:func:`~secopt.solvers.average.pi.is_optimal`:
    the optimality equations hold in every state); it is then the same policy extended,
    with the same untruncated objective, and nothing else is solved. Otherwise RVI solves
    the ``2N`` model. ``None`` when the objective moved, or when the check does not apply:
    budgets (an LP), the unknown eavesdropper (its beliefs grow with N), or more than
    :data:`CONVERGENCE_CHECK_STATES` states at ``2N``."""
    N = ext.truncation
    if constraints or ext.eavesdropper != "known" or not math.isfinite(res.objective):
        return None
    N2 = 2 * N
    if model.n_states * ((N2 + 1) / (N + 1)) ** 2 > CONVERGENCE_CHECK_STATES:
        return None
    big = ext.rebuilt(N2)
    likeliest = model.layout.coordinates(int(np.argmax(res.distribution)))
    reference = big.layout.index(**likeliest)
    extended = res.policy[model.layout.clipped(big.layout)]
    if is_optimal(big, extended, objective, reference=reference):
        return N2, res.objective
    try:
        again = rvi_result(big, objective).objective
    except SolverError:
        return None
    if abs(again - res.objective) <= CONVERGED_RTOL * max(1.0, abs(res.objective)):
        return N2, again
    return None


def _growth(ext, res, objective, constraints, verdict, N) -> Artefact:
    """The truncated optimum at a larger N, or the witness's E[tr P_e] at N and 2N."""
    t = verdict.witness_threshold
    if constraints:
        witness = {}
        for n_trunc in (N, 2 * N):
            # threshold metrics do not depend on the information pattern
            mod = known_model(ext.system, ext.channel, n_trunc)
            pol = threshold_policy(mod, t, witness_levels_of(ext.channel))
            witness[n_trunc] = evaluate_policy(mod, pol).metrics["eavesdropper_error"]
        return Artefact(res.truncated.objective, {}, t, witness)
    N2 = N + 2 if ext.eavesdropper == "unknown" else 2 * N
    try:  # only shows the value moving with N: the fast exact method suffices
        larger = {N2: rvi_result(ext.rebuilt(N2), objective).truncated.objective}
    except SolverError:
        larger = {N2: math.nan}
    return Artefact(res.truncated.objective, larger, t, {})
