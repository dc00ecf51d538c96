r"""One bound, two Lagrangian optima: the exact one-state mixture (Beutler and Ross 1985).

With one binding bound :math:`m \le b` (or :math:`\ge`) the constrained optimum mixes two
deterministic policies :math:`\pi_0` (meets the bound) and :math:`\pi_1` (violates it),
both optimal for the Lagrangian at the optimal multiplier. Switch the states where they
differ from :math:`\pi_0`'s action to :math:`\pi_1`'s one at a time, in a fixed order:
the hybrids :math:`\pi^{(k)}` stay Lagrangian-optimal (they are greedy for the same
relative values), and by bisection two consecutive ones lie on either side of the bound.
They differ in one state :math:`s`; randomizing there with probability :math:`q` of
:math:`\pi^{(k+1)}`'s action, the chain regenerates at :math:`s`, so for any metric

.. math:: m(q) = \frac{(1-q) R_0 + q R_1}{(1-q)\,\tau_0 + q\,\tau_1},

with :math:`\tau_a` the expected return time to :math:`s` after action :math:`a` and
:math:`R_a` the metric accumulated until then (:mod:`secopt.solvers.average.cmdp.smdp`). The bound
holds with equality at odds :math:`q/(1-q) = -f_0/f_1`, :math:`f_a = \sigma (R_a -
b\,\tau_a)`: a closed form that keeps full relative precision when either probability is
tiny (a corner that absorbs almost all the mass, left with probability 1e-8, say), where
an LP's tolerances (1e-10 absolute) would round it to 0. The odds are then refined on the
exact evaluations (the metric is a Möbius function of them, fixed by its values at the
two hybrids and one more: "Long returns" below), which removes the rounding of the
regeneration quantities. The answer is checked on the exact evaluation: it must meet the
bound and reach the dual value.

Order
    The hybrids are Lagrangian-optimal when both policies are greedy for the same
    relative values, which a multichain pair need not be: "never transmit" absorbed in a
    corner beside "always transmit", where the mixture that meets the bound leaves the
    corner. The states are switched in index order first; if that mixture stops short of
    the dual value (by more than :data:`EXACT_RTOL`), again with the violating policy's
    recurrent states first (the corner), and the better mixture is kept.

Long returns
    A return time to :math:`s` beyond about :math:`10^{16}` steps (a corner left with
    probability 1e-19 at N = 14) is lost to rounding in the regeneration solve (it can come
    out negative). Then the fit (:func:`secopt.solvers.average.cmdp.mobius.fit_odds`: the metric is a
    Möbius function of the odds :math:`x = q/(1-q)`, fixed by the hybrids' values and one
    more evaluation) starts from odds 1, on exact evaluations alone. Where the
    regeneration sums are sound the fit starts from their odds and usually ends after two
    evaluations.
"""

from __future__ import annotations

import numpy as np

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, evaluate_policy
from secopt.mdp.objective import BoundRow, Objective
from secopt.solvers.average.cmdp.mobius import excess, fit_odds
from secopt.solvers.average.cmdp.smdp import _semi_markov

__all__ = ["one_state_mixture"]


def one_state_mixture(
    model: MDP,
    objective: Objective,
    row: BoundRow,
    policies,
    dual_value: float,
    rtol: float = 1e-9,
) -> tuple[np.ndarray, Evaluation] | None:
    """The exact mixture of two of ``policies`` (deterministic, Lagrangian-optimal) at one
    state that meets ``row`` with equality and reaches ``dual_value`` (module docstring);
    ``None`` if no pair of them gives one.

    Examples
    --------
    Two states; action 0 stays, action 1 moves to the other state. State 0 costs 1,
    state 1 has "bad" 1. Staying home (bad 0, cost 1) meets bad <= 0.25; bouncing (bad
    and cost 1/2) does not. Leaving home with probability p and always coming back spends
    p / (1 + p) of the time away: p = 1/3 meets the bound, at cost 3/4 (the dual value
    at multiplier 1, where every policy is Lagrangian-optimal).

    >>> from secopt.mdp.objective import bound_rows, Constraint
    >>> P = [[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]]
    >>> m = MDP.from_arrays(P, {"cost": [[1, 1], [0, 0]], "bad": [[0, 0], [1, 1]]})
    >>> (row,) = bound_rows(Constraint("bad", at_most=0.25))
    >>> home, bounce = m.deterministic(np.array([0, 1])), m.deterministic(np.array([1, 1]))
    >>> pol, ev = one_state_mixture(m, Objective({"cost": 1}), row, [home, bounce], 0.75)
    >>> pol[0].round(12).tolist(), round(ev.metrics["bad"], 12), round(ev.metrics["cost"], 12)
    ([0.666666666667, 0.333333333333], 0.25, 0.75)
    """
    evals = [evaluate_policy(model, p) for p in policies]
    feasible = [i for i, ev in enumerate(evals) if excess(row, ev) <= 0]
    violating = [i for i, ev in enumerate(evals) if excess(row, ev) > 0]
    best = None
    for i in feasible:
        for j in violating:
            for first in _switch_first(evals[j]):
                found = _mix(
                    model, objective, row, policies[i], policies[j], dual_value, rtol, first
                )
                if found is None:
                    continue
                value = found[1].value(objective)
                if best is None or value < best[1].value(objective):
                    best = found
                if value - dual_value <= EXACT_RTOL * max(1.0, abs(dual_value)):
                    return best
    return best


#: a mixture within this (relative) of the dual value is the optimum: no other order is tried
EXACT_RTOL = 1e-12


def _switch_first(violating: Evaluation) -> list[np.ndarray]:
    """Orders in which to switch the differing states (module docstring, "Order"): the
    index order, then the violating policy's recurrent states first."""
    recurrent = np.zeros(violating.distribution.size, dtype=bool)
    for cls in violating.recurrent_classes:
        recurrent[cls] = True
    return [np.zeros_like(recurrent), recurrent]


def _mix(model, objective, row, pol0, pol1, dual_value, rtol, first):
    a0, a1 = pol0.argmax(axis=1), pol1.argmax(axis=1)
    differ = np.flatnonzero(a0 != a1)
    if differ.size == 0:
        return None
    differ = differ[np.argsort(~first[differ], kind="stable")]  # ``first`` states first

    def hybrid(k: int) -> np.ndarray:
        acts = a0.copy()
        acts[differ[:k]] = a1[differ[:k]]
        return acts

    evals: dict[int, Evaluation] = {}

    def hybrid_eval(k: int) -> Evaluation:
        if k not in evals:
            evals[k] = evaluate_policy(model, model.deterministic(hybrid(k)))
        return evals[k]

    lo, hi = 0, differ.size  # hybrid(lo) meets the bound, hybrid(hi) violates it
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if excess(row, hybrid_eval(mid)) <= 0:
            lo = mid
        else:
            hi = mid
    base, s = hybrid(lo), int(differ[lo])
    ends = (hybrid_eval(lo), hybrid_eval(lo + 1))
    # the odds from the regeneration sums, else (a return time past 1/eps, say) from 1,
    # fitted to the exact evaluations (module docstring, "Long returns")
    odds = _regeneration_odds(model, objective, row, base, s, a0, a1)
    found = fit_odds(model, row, base, s, a0, a1, ends, 1.0 if odds is None else odds)
    if found is None:
        return None
    value = found[1].value(objective)
    scale = max(1.0, abs(row.bound))
    if excess(row, found[1]) > rtol * scale or abs(value - dual_value) > rtol * max(
        1.0, abs(value)
    ):
        return None
    return found


def _regeneration_odds(model, objective, row, base, s, a0, a1) -> float | None:
    """``a1``'s odds against ``a0`` at ``s`` that meet the bound, from the regeneration
    quantities (module docstring), or ``None`` when they are not sound: no return to
    ``s``, a return time that is not positive and finite, or the bound not between the two
    actions."""
    pidx = model.pair_index()
    pairs = np.array([pidx[s, a0[s]], pidx[s, a1[s]]], dtype=np.int64)
    metrics = {row.metric: model.metrics[row.metric]}
    weight = model.magnitude(objective, (row,))
    ok, tau, R, _ = _semi_markov(model, base, np.array([s]), pairs, metrics, weight)
    if not (np.all(ok) and np.all(np.isfinite(tau)) and np.all(tau > 0)):
        return None
    f = row.sign * (R[row.metric] - row.bound * tau)
    if not (f[0] <= 0 < f[1]):
        return None
    return float(-f[0] / f[1])  # q / (1 - q), without a subtraction (f0 <= 0 < f1)
