r"""A canonical vertex of a degenerate constrained optimum: lexicographic tie-breaking.

A constrained design's optimal set can be a face holding many basic optima: a metric that
neither the objective nor the bounds see (the eavesdropper's counter under an energy
budget on the own error, say) leaves the decisions free along it. Which vertex a simplex
or a cutting-plane method returns is then an accident of the solver and its version, and
so are the metrics the optimum does not determine. :func:`canonical_vertex` makes the
choice a rule.

The face
    With the multipliers :math:`\mu^*` (exact, from the dual ascent) and the relative
    values :math:`h` of the returned optimum for the Lagrangian cost
    :math:`L = f + \sum_k \sigma_k \mu^*_k m_k`, let
    :math:`A^*(s) = \{a : Q_L(s, a) \le \min_b Q_L(s, b) + \epsilon\}` with
    :math:`\epsilon` the :data:`~secopt.base.tolerances.TIE_RTOL` tie rule. When the
    Lagrangian gain is the same in every state, every policy using only actions of
    :math:`A^*` has Lagrangian average :math:`D(\mu^*)` (it selects minimisers of the
    average-cost optimality equation), hence objective
    :math:`f = D(\mu^*) - \sum_k \sigma_k \mu^*_k (m_k - b_k)`: it is optimal exactly when
    it meets the bounds with :math:`\mu^*_k > 0` with equality and the others as before
    (complementary slackness). That set is the face.

The rule
    Minimise the tie-break objectives :math:`t_1, t_2, \dots` in turn over the face: each
    step is the constrained design :math:`\min t_i` on the model restricted to
    :math:`A^*`, the binding bounds as equalities (:func:`secopt.solvers.average.cmdp.certify.certify`),
    whose own face gives the next step. A step on a metric the face fixes (an active
    bound's, or the objective's when it has one metric) is skipped, and the chain stops as
    soon as the face is one basic optimum: no state the chain visits has more
    Lagrangian-optimal actions than there are randomizing states. A domain states its
    order (the estimation domain: :data:`secopt.models.extension.TIE_BREAK`); a model
    without one keeps the vertex its solver found. The canonical vertex replaces the
    solver's only if, on the exact evaluation, its objective is no worse and it meets
    every bound, both to :data:`~secopt.base.tolerances.CANONICAL_RTOL` (1e-12); otherwise
    (a face whose vertices mix with a nearly absorbing corner, where the restricted
    solve is less exact than the first one) the solver's vertex stays, with a note.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from secopt.base.errors import InfeasibleError, SolverError
from secopt.base.tolerances import CANONICAL_RTOL, GAIN_RTOL, RANDOMIZED_TOL, TIE_RTOL
from secopt.mdp.bias import gain_and_bias
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, evaluate_policy
from secopt.mdp.objective import BoundRow, Constraint, Objective, lagrangian

__all__ = ["canonical_vertex", "lagrangian_actions", "restrict_actions"]


def lagrangian_actions(
    model: MDP, objective: Objective, policy: np.ndarray, evaluation: Evaluation | None = None
) -> np.ndarray | None:
    """The state-action pairs within the tie rule of the best action of their state, for
    the cost ``objective`` and the relative values of ``policy`` (an optimum of it); ``None``
    when that policy's gain differs between states (the rule needs a constant gain).

    Examples
    --------
    Two states, two actions each with the same cost: every pair ties.

    >>> import numpy as np
    >>> m = MDP.from_arrays([np.eye(2), np.eye(2)[::-1]], {"c": [[1.0, 1.0], [1.0, 1.0]]})
    >>> lagrangian_actions(m, Objective({"c": 1.0}), m.deterministic([0, 0])).tolist()
    [True, True, True, True]
    """
    cost, weight = model.cost(objective), model.magnitude(objective)
    gain, h = gain_and_bias(model, policy, cost, weight, evaluation)
    if np.ptp(gain) > GAIN_RTOL * max(1.0, float(np.max(np.abs(gain)))):
        return None
    q = cost + model.expected(h)
    low = model.state_min(q)[model.state_of]
    return q - low <= TIE_RTOL * np.maximum(1.0, np.abs(low))


def restrict_actions(model: MDP, keep: np.ndarray) -> MDP:
    """``model`` with only the state-action pairs ``keep`` (every state keeps one at least);
    its policies are ``model``'s policies that use those pairs."""
    pairs = np.flatnonzero(keep)
    return MDP(
        n_states=model.n_states,
        state_of=model.state_of[pairs],
        action_of=model.action_of[pairs],
        P=model.P[pairs],
        metrics={m: v[pairs] for m, v in model.metrics.items()},
        start=model.start,
        actions=model.actions,
        initial=model.initial,
    )


def _fixed_metrics(objective: Objective, rows: Sequence[BoundRow], mu: np.ndarray) -> set:
    fixed = {r.metric for r, m in zip(rows, mu, strict=True) if m > 0}
    if len(objective.weights) == 1:
        fixed |= set(objective.weights)
    return fixed


def canonical_vertex(
    model: MDP,
    objective: Objective,
    rows: Sequence[BoundRow],
    mu: np.ndarray,
    policy: np.ndarray,
    evaluation: Evaluation,
    tie_break: Sequence[Objective],
    solve: Callable,
) -> tuple[np.ndarray, Evaluation, str | None]:
    """The canonical vertex of the optimal face (module docstring): ``(policy, evaluation,
    note)``, the input unchanged when the face is one vertex or the rule does not apply;
    ``note`` says why a step failed (else ``None``). ``solve`` is
    :func:`secopt.solvers.average.cmdp.certify.certify` (passed in: it calls this function back).
    """
    mu = np.asarray(mu, dtype=float)
    steps = [
        t
        for t in tie_break
        if set(t.weights) <= set(model.metrics)
        and not set(t.weights) <= _fixed_metrics(objective, rows, mu)
    ]
    if not steps:
        return policy, evaluation, None
    keep = lagrangian_actions(model, lagrangian(objective, rows, mu), policy, evaluation)
    if keep is None:
        return policy, evaluation, None
    choices = np.bincount(model.state_of[keep], minlength=model.n_states)
    randomizing = int(np.sum(policy.max(axis=1) < 1.0 - RANDOMIZED_TOL))
    if int(np.sum((choices > 1) & (evaluation.distribution > 0))) <= randomizing:
        return policy, evaluation, None  # one basic optimum: nothing to choose
    bounds = [
        Constraint(r.metric, at_most=r.bound, at_least=r.bound)
        if m > 0
        else Constraint(r.metric, **{"at_most" if r.sign > 0 else "at_least": r.bound})
        for r, m in zip(rows, mu, strict=True)
    ]
    try:
        found = solve(restrict_actions(model, keep), steps[0], bounds, tie_break=steps[1:])
    except (SolverError, InfeasibleError) as exc:
        return (
            policy,
            evaluation,
            f"the canonical tie-break failed ({exc}); the vertex is the solver's",
        )
    canonical = evaluate_policy(model, found.policy)
    f0, f1 = objective.value(evaluation.metrics), objective.value(canonical.metrics)
    met = all(r.holds(canonical.metrics[r.metric], CANONICAL_RTOL) for r in rows)
    if not met or f1 - f0 > CANONICAL_RTOL * max(1.0, abs(f0)):
        return (
            policy,
            evaluation,
            (
                f"the canonical tie-break moved the optimum ({f0:.15g} -> {f1:.15g}) or a bound; "
                "the vertex is the solver's"
            ),
        )
    return found.policy, canonical, None
