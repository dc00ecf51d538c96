r"""Successive truncations: the occupation LP on a coarse model, Howard steps on the full one.

On a model with a decaying mass the LP decides the action only where the optimal
stationary law exceeds the solver's resolution (:data:`~secopt.base.tolerances.MASS_TOL`);
the crossover's Howard steps (:func:`secopt.solvers.average.pi.improve_policy`) decide every other
state. A model's extension may therefore offer a *coarsening* (:meth:`MDP.hint
<secopt.mdp.core.MDP.hint>` ``"coarsen"``): a smaller model :math:`\tilde M` of the same
problem with a map :math:`\kappa` from the states :math:`s` of the full model :math:`M`
to the states of :math:`\tilde M` that stand for them, and the set :math:`X` of states
:math:`\tilde M` represents exactly (the same costs and transitions; the others are
lumped). The hint is a callable ``coarsen(level, mass_tol, previous)`` returning a
:class:`Coarsening` or ``None`` (no smaller model at that level); ``previous`` is
``(coarsening, law)`` when the last coarse model was rejected by its own stationary law
``law`` (its lumped states carry mass), so that the next one can be sized from how that
law decays, else ``None``. Without metric constraints, :func:`solve_successive`

1. solves the LP on :math:`\tilde M` (its own value checked against the exact value of
   its policy, as every LP solve is, :mod:`secopt.solvers.average.lp`; only the coarse policy and
   law are used, so its tails beyond the coarse truncation are not evaluated) and extends
   its policy, :math:`\pi_0(s) = \tilde\pi(\kappa(s))`;
2. runs Howard's multichain steps from :math:`\pi_0` on :math:`M` until no state
   improves: the policy then satisfies the optimality equations of :math:`M` in every
   state (Puterman Theorem 9.2.3; :mod:`secopt.solvers.average.pi`), which is the certificate of
   optimality, whatever :math:`\tilde M` was;
3. accepts the answer as the LP's only if the coarse model decided it: the lumped states
   carry at most ``mass_tol``, :math:`\sum_{s \notin X} p(s) \le` ``mass_tol``, under
   the coarse LP's law (checked before step 2, which is skipped if it fails) and under
   the final law :math:`p`, and no state with :math:`p(s) >` ``mass_tol`` changed its
   action in step 2. Otherwise the next, larger coarsening is
   tried, and when none is left :func:`solve_successive` returns ``None``: the caller
   solves the full LP (:func:`secopt.solvers.average.lp.solve_lp`), with the reason in
   ``solver.stats["successive_fallback"]``.

With metric constraints the LP's interior point only warm-starts the exact dual ascent of
:func:`secopt.solvers.average.cmdp.certify.certify` (its multipliers), so :func:`coarse_warm_start`
solves the constrained LP on the first coarse model instead of the full one; its
answer is certified on the full model as every design is, and a coarse LP that fails or
calls the bounds infeasible gives way to the full one.

Step 3 is what makes the answer the full LP's: on the states that carry mass both take
the LP's decisions, and both finish with the same Howard steps elsewhere. It also keeps
the LP a check independent of policy iteration (``method = "all"``): the actions where
the mass is were chosen by the LP, not by the Howard steps the two share. A coarsening
that is too small is caught there (its lumped states carry mass, or the Howard steps
have to move the recurrent actions), a wrong coarse policy likewise.

Aggregations
    A coarsening may lump states whose dynamics agree exactly while their costs do not
    (``Coarsening.aggregated``: every transition of :math:`M` maps by :math:`\kappa` onto
    one of :math:`\tilde M` with the same probability; the costs differ by terms the
    coarse model approximates). Then no state is lumped in the sense of step 3 (the mass
    test does not apply), and the coarse model decided the answer when the Howard steps
    change no action of a state with :math:`p(s) >` ``mass_tol``: on the states that carry
    mass the actions are the coarse LP's, and step 2 proves them optimal for :math:`M`.

The estimation domain offers a coarsening of its counter models (the truncation chosen
from the counters' decay rates, :func:`secopt.models.known.coarsen_known`) and an
aggregation of its belief models (the beliefs of a shorter symbol window,
:func:`secopt.models.unknown.coarsen_unknown`); a model without one is solved by the full
LP.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from secopt.base.errors import SolverError
from secopt.mdp.core import MDP
from secopt.mdp.objective import Objective
from secopt.solvers.average.pi import improve_policy
from secopt.solvers.result import StationaryResult, stationary_result

__all__ = ["Coarsening", "solve_successive", "coarse_warm_start", "MAX_COARSENINGS"]

#: the most coarse models tried before the full LP
MAX_COARSENINGS = 4


@dataclasses.dataclass(frozen=True, eq=False)
class Coarsening:
    """A smaller model of the same problem (module docstring).

    Attributes
    ----------
    model : MDP
        The coarse model :math:`\\tilde M`, with the same actions and metrics.
    to_coarse : (S,) int ndarray
        For every state of the full model, the coarse state standing for it.
    exact : (S,) bool ndarray
        The full model's states that the coarse model represents exactly.
    aggregated : bool
        The full model's transitions lump exactly onto the coarse model's,
        :math:`\\sum_{s' \\in \\kappa^{-1}(t)} P(s' \\mid s, a) =
        \\tilde P(t \\mid \\kappa(s), a)`, and only costs differ off ``exact``: an
        aggregation, decided by the Howard steps alone (module docstring, "Aggregations").
    """

    model: MDP
    to_coarse: np.ndarray
    exact: np.ndarray
    aggregated: bool = False


def solve_successive(
    model: MDP,
    objective: Objective,
    solve_coarse: Callable[[MDP], StationaryResult],
    mass_tol: float,
) -> tuple[StationaryResult | None, str]:
    """The answer by successive truncations, or ``(None, reason)`` (module docstring).

    ``solve_coarse(coarse_model)`` is the unconstrained LP solve with its crossover.
    """
    coarsen = model.hint("coarsen")
    if coarsen is None:
        return None, "the model offers no coarsening"
    cost = model.cost(objective)
    t0 = time.perf_counter()
    reason = "no coarse model is smaller than the full one"
    previous = None
    for level in range(MAX_COARSENINGS):
        c = coarsen(level, mass_tol, previous)
        if c is None:
            break
        try:  # only its policy and law are used (the coarsening asks no values beyond it)
            coarse = solve_coarse(c.model)
        except SolverError as exc:
            return None, f"the LP on {c.model.n_states:,} coarse states failed: {exc}"
        coarse_lumped = 0.0  # an aggregation lumps no state (module docstring)
        if not c.aggregated:
            coarse_lumped = float(coarse.distribution[np.unique(c.to_coarse[~c.exact])].sum())
        if coarse_lumped > mass_tol:  # too small already by its own law: the next one
            reason = (
                f"{c.model.n_states:,} coarse states: mass {coarse_lumped:.2g} on lumped states"
            )
            previous = (c, coarse.distribution)
            continue
        t1 = time.perf_counter()
        start = coarse.policy[c.to_coarse]
        try:
            pol, ev, h, steps, changed = improve_policy(model, start, cost, objective)
        except SolverError as exc:
            return None, f"Howard steps from the coarse policy: {exc}"
        lumped = 0.0 if c.aggregated else float(ev.distribution[~c.exact].sum())
        moved = int(np.count_nonzero(changed & (ev.distribution > mass_tol)))
        previous = None
        if lumped > mass_tol:  # the full law, gathered on the coarse states
            law = np.bincount(c.to_coarse, weights=ev.distribution, minlength=c.model.n_states)
            previous = (c, law)
        if lumped > mass_tol or moved:
            mass = "" if c.aggregated else f"mass {lumped:.2g} on lumped states, "
            reason = (
                f"{c.model.n_states:,} coarse states: {mass}"
                f"{moved} recurrent state(s) changed by the Howard steps"
            )
            continue
        info = coarse.solver.with_stats(
            coarse_states=c.model.n_states,
            coarse_level=level,
            full_howard_steps=steps,
            full_changed_states=int(changed.sum()),
            full_howard_time_s=time.perf_counter() - t1,
            total_time_s=time.perf_counter() - t0,
        )
        res = stationary_result(
            model=model,
            policy=pol,
            evaluation=ev,
            objective=objective,
            method="lp",
            solver=info,
            converged=True,
            iterations=coarse.iterations,
            values=h,
        )
        return res, ""
    return None, reason


def coarse_warm_start(
    model: MDP, solve_coarse: Callable[[MDP], StationaryResult], mass_tol: float
) -> StationaryResult | None:
    """The constrained LP's interior point on the first coarse model (its multipliers warm
    the dual ascent of :func:`secopt.solvers.average.cmdp.certify.certify`), or ``None`` if the model
    offers no coarsening; a failing coarse LP raises as the full one would."""
    coarsen = model.hint("coarsen")
    c = None if coarsen is None else coarsen(0, mass_tol, None)
    if c is None:
        return None
    t0 = time.perf_counter()
    raw = solve_coarse(c.model)
    info = raw.solver.with_stats(
        coarse_states=c.model.n_states, total_time_s=time.perf_counter() - t0
    )
    return raw.replace(occupation=None, solver=info)
