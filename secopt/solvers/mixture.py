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
    for i in feasible:
        for j in violating:
            found = _mix(model, objective, row, policies[i], policies[j], dual_value, rtol)
            if found is not None:
                return found
    return None


def _mix(model, objective, row, pol0, pol1, dual_value, rtol):
    a0, a1 = pol0.argmax(axis=1), pol1.argmax(axis=1)
    differ = np.flatnonzero(a0 != a1)
    if differ.size == 0:
        return None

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
    pidx = model.pair_index()
    pairs = np.array([pidx[s, a0[s]], pidx[s, a1[s]]], dtype=np.int64)
    metrics = {row.metric: model.metrics[row.metric]}
    weight = model.magnitude(objective, (row,))
    ok, tau, R, _ = _semi_markov(model, base, np.array([s]), pairs, metrics, weight)
    if not np.all(ok):
        return None  # the chain need not return to s: no regeneration there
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
    # u = 0 and u = 1 are the two hybrids (evaluated once, in the bisection or here)
    ends = (hybrid_eval(lo), hybrid_eval(lo + 1))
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
    scale = max(1.0, abs(row.bound))
    value = ev.value(objective)
    if _excess(row, ev) > rtol * scale or abs(value - dual_value) > rtol * max(1.0, abs(value)):
        return None
    return pol, ev
