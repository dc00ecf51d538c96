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
:math:`R_a` the metric accumulated until then (:mod:`secopt.solvers.smdp`). The bound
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
    out negative). Then the fit below starts from odds 1, on exact evaluations alone.
    In the odds :math:`x = q/(1-q)` the metric is
    :math:`m(x) = (m_0 + m_1 \rho x)/(1 + \rho x)`, so one evaluation strictly between
    the hybrids' values gives :math:`\rho` and the next odds
    :math:`x^* = (b - m_0)/(\rho\,(m_1 - b))`; a value that rounds to a hybrid's
    moves the probe by :data:`FIT_STEP` towards the other, for at most
    :data:`FIT_PROBES` evaluations. Both probabilities are formed without a
    subtraction, :math:`x/(1+x)` and :math:`1/(1+x)`, and the chain's stationary law keeps
    its relative accuracy (GTH, :mod:`secopt.mdp.evaluate`). Where the regeneration
    sums are sound the fit starts from their odds and usually ends after two
    evaluations, the bound met to :data:`FIT_RTOL`.
"""

from __future__ import annotations

import numpy as np

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, evaluate_policy
from secopt.mdp.objective import BoundRow, Objective
from secopt.solvers.smdp import _semi_markov

__all__ = ["one_state_mixture"]


def _excess(row: BoundRow, ev: Evaluation) -> float:
    """``sign * (m - b)``: positive where the bound is violated."""
    return row.sign * (ev.metrics[row.metric] - row.bound)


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
    feasible = [i for i, ev in enumerate(evals) if _excess(row, ev) <= 0]
    violating = [i for i, ev in enumerate(evals) if _excess(row, ev) > 0]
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
        if _excess(row, hybrid_eval(mid)) <= 0:
            lo = mid
        else:
            hi = mid
    base, s = hybrid(lo), int(differ[lo])
    ends = (hybrid_eval(lo), hybrid_eval(lo + 1))
    # the odds from the regeneration sums, else (a return time past 1/eps, say) from 1,
    # fitted to the exact evaluations (module docstring, "Long returns")
    odds = _regeneration_odds(model, objective, row, base, s, a0, a1)
    found = _fitted(model, row, base, s, a0, a1, ends, 1.0 if odds is None else odds)
    if found is None:
        return None
    value = found[1].value(objective)
    scale = max(1.0, abs(row.bound))
    if _excess(row, found[1]) > rtol * scale or abs(value - dual_value) > rtol * max(
        1.0, abs(value)
    ):
        return None
    return found


#: exact evaluations at most for the fitted mixture
FIT_PROBES = 12
#: a probe whose value rounds to a hybrid's moves its odds by this factor
FIT_STEP = 1e8
#: the fit stops when the bound is met to this (relative)
FIT_RTOL = 1e-15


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


def _fitted(model, row, base, s, a0, a1, ends, odds: float):
    """The mixture fitted to exact evaluations from ``odds`` (module docstring, "Long
    returns"), or ``None`` if no probe lies between the hybrids' values."""
    m0, m1 = (e.metrics[row.metric] for e in ends)  # odds 0 (a0) and infinity (a1)
    scale = max(1.0, abs(row.bound))

    def mixed(odds: float):
        pol = model.deterministic(base)
        pol[s] = 0.0
        pol[s, a1[s]], pol[s, a0[s]] = odds / (1.0 + odds), 1.0 / (1.0 + odds)
        return pol, evaluate_policy(model, pol)

    best = None
    for _ in range(FIT_PROBES):
        pol, ev = mixed(odds)
        value = ev.metrics[row.metric]
        if not (min(m0, m1) < value < max(m0, m1)):  # rounded to a hybrid's value
            odds = odds / FIT_STEP if abs(value - m1) <= abs(value - m0) else odds * FIT_STEP
            continue
        if best is None or abs(_excess(row, ev)) < abs(_excess(row, best[1])):
            best = (pol, ev)
        if abs(_excess(row, ev)) <= FIT_RTOL * scale:
            break
        rho = (value - m0) / (odds * (m1 - value))  # m(x) = (m0 + m1 rho x) / (1 + rho x)
        new = (row.bound - m0) / (rho * (m1 - row.bound))
        if not (np.isfinite(new) and new > 0.0) or new == odds:
            break
        odds = new
    return best
