r"""From the LP's occupation measure to an exact policy: extraction and Howard crossover.

:math:`\pi(\nu|s) = x(s,\nu)/\sum_\nu x(s,\nu)` is well determined only where the mass
exceeds the solver's resolution (:data:`~secopt.base.tolerances.MASS_TOL`); states far out
carry masses like 1e-80, which no double-precision LP can resolve. Those states start from
the greedy action of the LP's own relative values on the Lagrangian cost
:math:`c + \sum_k \sigma_k \mu_k m_k`, and are completed by Howard policy improvement with
the exact bias of the current policy (:func:`secopt.solvers.average.pi.improve_policy`), keeping the
resolved states fixed when there are constraints (their randomization is the constrained
optimum). Without constraints some deterministic policy is optimal, so each resolved
state first takes the action carrying its mass (an interior point leaves residual
randomization of order its tolerance), and then every state is polished: the returned
policy is deterministic and satisfies the Bellman optimality conditions everywhere.

If the greedy completion makes the chain multichain (an unresolved state's greedy action
can reach a closed set of its own, e.g. a truncation corner where waiting stays put), the
unresolved states steer into the LP's support instead: each takes an action that moves
one step closer to it (:func:`secopt.mdp.structure.attractor`, the least Q-value among
them), so that from every state the support is reached with probability one.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from secopt.base.tolerances import MASS_TOL
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, recurrent_classes
from secopt.mdp.objective import BoundRow, Objective, lagrangian
from secopt.mdp.structure import attractor
from secopt.solvers.average.pi import improve_policy
from secopt.solvers.backends.scaled_lp import LPSolution

__all__ = ["Crossover", "extract_policy", "crossover"]

#: an interior point's action probabilities below this are noise (constrained LP)
IPM_PROBABILITY_NOISE = 1e-7


@dataclasses.dataclass(frozen=True, eq=False)
class Crossover:
    """The exact policy after the crossover, its evaluation and bias, and step counts."""

    policy: np.ndarray
    evaluation: Evaluation
    bias: np.ndarray
    resolved: np.ndarray
    iterations: int
    changed_states: int
    time_s: float


def extract_policy(
    model: MDP,
    sol: LPSolution,
    rows: Sequence[BoundRow],
    cost: np.ndarray,
    mass_tol: float = MASS_TOL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Policy on the resolved states, greedy elsewhere.

    Returns ``(policy, resolved, lagrangian_cost)`` where the Lagrangian pair cost is
    ``cost + Σ_k sign_k mu_k m_k`` at the LP's multipliers.
    """
    S, A = model.n_states, model.n_actions
    X = np.zeros((S, A))
    X[model.state_of, model.action_of] = sol.x
    mass = X.sum(axis=1)
    resolved = mass > mass_tol
    pol = np.zeros((S, A))
    pol[resolved] = X[resolved] / mass[resolved, None]
    if rows:
        pol[pol < IPM_PROBABILITY_NOISE] = 0.0
        pol[resolved] /= pol[resolved].sum(axis=1, keepdims=True)
    else:
        top = np.argmax(pol, axis=1)
        pol[resolved] = 0.0
        pol[resolved, top[resolved]] = 1.0
    lag = np.array(cost, dtype=float)
    for row, mu_k in zip(rows, sol.mu, strict=True):
        lag += row.sign * mu_k * model.metrics[row.metric]
    q = lag + model.expected(sol.h)
    Qs = np.full((S, A), np.inf)
    Qs[model.state_of, model.action_of] = q
    greedy = np.argmin(Qs, axis=1)
    pol[~resolved] = 0.0
    pol[~resolved, greedy[~resolved]] = 1.0
    if len(recurrent_classes(model.policy_matrix(pol), model.start)) > 1:
        _, toward = attractor(model, resolved, q)  # steer into the LP's support
        steer = np.flatnonzero(toward >= 0)
        pol[steer] = 0.0
        pol[steer, toward[steer]] = 1.0
    return pol, resolved, lag


def crossover(
    model: MDP,
    objective: Objective,
    rows: Sequence[BoundRow],
    sol: LPSolution,
    mass_tol: float = MASS_TOL,
) -> Crossover:
    """Extract the LP's policy and complete it by Howard steps (module docstring)."""
    pol, resolved, cost = extract_policy(model, sol, rows, model.cost(objective), mass_tol)
    lag_obj = lagrangian(objective, rows, sol.mu)
    t0 = time.perf_counter()
    pol, ev, h, it, changed = improve_policy(
        model, pol, cost, lag_obj, frozen=resolved if rows else None
    )
    return Crossover(pol, ev, h, resolved, it, int(changed.sum()), time.perf_counter() - t0)
