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
holds with equality at :math:`q = -f_0/(f_1 - f_0)`, :math:`f_a = \sigma (R_a - b\,\tau_a)`
(and :math:`1 - q = f_1/(f_1 - f_0)`): closed forms that keep full relative precision when
either probability is tiny (a corner that absorbs almost all the mass, left with
probability 1e-8, say), where an LP's tolerances (1e-10 absolute) would round it to 0;
the smaller of the two is stored as computed and the larger as one minus it. One
refinement on the exact evaluations at :math:`q = 0, 1` and the first :math:`q` (three
values fix the Möbius function) removes the rounding of the regeneration quantities.
The answer is checked on the exact evaluation: it must meet the bound and reach the dual
value.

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
    out negative). Then :math:`q` is fitted to exact evaluations alone: in the odds
    :math:`x = q/(1-q)` the metric is :math:`m(x) = (m_0 + m_1 \rho x)/(1 + \rho x)`, so
    one evaluation strictly between the hybrids' values gives :math:`\rho` and the next
    odds :math:`x^* = (b - m_0)/(\rho\,(m_1 - b))`; a value that rounds to a hybrid's
    moves the probe by :data:`FIT_STEP` towards the other, for at most
    :data:`FIT_PROBES` evaluations. Both probabilities are formed without a
    subtraction, :math:`x/(1+x)` and :math:`1/(1+x)`, and the chain's stationary law keeps
    its relative accuracy (GTH, :mod:`secopt.mdp.evaluate`). The same fit, started from
    the closed form's odds, refines a closed-form mixture that still misses its bound by
    more than :data:`FIT_RTOL` after its one correction.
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
    scale = max(1.0, abs(row.bound))

    def refined(found):  # the closed form, its bound met to rounding by the fit
        if found is None or abs(_excess(row, found[1])) <= FIT_RTOL * scale:
            return found
        odds = found[0][s, a1[s]] / found[0][s, a0[s]]
        fit = _fitted(model, row, base, s, a0, a1, ends, odds)
        return (
            fit
            if fit is not None and abs(_excess(row, fit[1])) < abs(_excess(row, found[1]))
            else found
        )

    # the closed form, else (no sound regeneration sums: a return time past 1/eps, say)
    # the fit to exact evaluations (module docstring, "Long returns")
    for attempt in (
        lambda: refined(_closed_form(model, objective, row, base, s, a0, a1, ends)),
        lambda: _fitted(model, row, base, s, a0, a1, ends),
    ):
        found = attempt()
        if found is None:
            continue
        value = found[1].value(objective)
        if _excess(row, found[1]) <= rtol * scale and abs(value - dual_value) <= rtol * max(
            1.0, abs(value)
        ):
            return found
    return None


#: exact evaluations at most for the mixture fitted without regeneration sums
FIT_PROBES = 12
#: a probe whose value rounds to a hybrid's moves its odds by this factor
FIT_STEP = 1e8
#: a closed-form mixture that misses its bound by more than this (relative) is refined
#: by the fit (its regeneration sums carried the LU's rounding beyond one correction)
FIT_RTOL = 1e-14


def _closed_form(model, objective, row, base, s, a0, a1, ends):
    """The mixture from the regeneration quantities at ``s`` with one refinement (module
    docstring), or ``None`` when they are not sound: no return to ``s``, a return time
    that is not positive and finite, or the bound not between the two actions."""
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
    # the mixing probabilities of a1 and of a0, each without a subtraction (f0 <= 0 < f1)
    q, cq = -f[0] / (f[1] - f[0]), f[1] / (f[1] - f[0])
    # parametrize by the smaller one, u: the action it belongs to gets u, the other 1 - u
    small, large = (a1[s], a0[s]) if q <= cq else (a0[s], a1[s])
    u = min(q, cq)

    def mixed(u):
        pol = model.deterministic(base)
        pol[s] = 0.0
        pol[s, small], pol[s, large] = u, 1.0 - u
        return pol, evaluate_policy(model, pol)

    pol, ev = mixed(u)
    # one refinement on the exact evaluations: m(u) is a Moebius function of u, fixed by
    # its values at u = 0, 1 and u (the regeneration quantities carry the LU's rounding)
    m0, m1 = (e.metrics[row.metric] for e in (ends if small == a1[s] else ends[::-1]))
    mu_ = ev.metrics[row.metric]
    if 0.0 < u < 1.0 and mu_ != m1:
        d = (m0 * (1.0 - u) + m1 * u - mu_) / (u * (mu_ - m1))
        denom = m1 * (1.0 + d) - m0 - row.bound * d
        u2 = (row.bound - m0) / denom if denom != 0.0 else u
        if 0.0 < u2 < 1.0:
            pol2, ev2 = mixed(u2)
            if abs(_excess(row, ev2)) < abs(_excess(row, ev)):
                pol, ev = pol2, ev2
    return pol, ev


def _fitted(model, row, base, s, a0, a1, ends, odds: float = 1.0):
    """The mixture fitted to exact evaluations alone from ``odds`` (module docstring,
    "Long returns"), or ``None`` if no probe lies between the hybrids' values."""
    m0, m1 = (e.metrics[row.metric] for e in ends)  # odds 0 (a0) and infinity (a1)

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
        if value == row.bound:
            break
        rho = (value - m0) / (odds * (m1 - value))  # m(x) = (m0 + m1 rho x) / (1 + rho x)
        new = (row.bound - m0) / (rho * (m1 - row.bound))
        if not (np.isfinite(new) and new > 0.0) or new == odds:
            break
        odds = new
    return best
