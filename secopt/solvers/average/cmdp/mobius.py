r"""One state's mixing odds fitted to exact evaluations: the metric is a Möbius function of them.

A policy that takes action :math:`a_1` with probability :math:`q` and :math:`a_0` with
:math:`1-q` at one state :math:`s` (deterministic elsewhere) regenerates at :math:`s`, so
every long-run metric is a ratio of two affine functions of :math:`q` (the reward and the
time of a cycle from :math:`s`, :mod:`secopt.solvers.average.cmdp.smdp`). In the odds
:math:`x = q/(1-q)` it reads

.. math:: m(x) = \frac{m_0 + m_1 \rho x}{1 + \rho x},

with :math:`m_0` and :math:`m_1` the metric of the pure actions (odds 0 and infinity) and
:math:`\rho > 0` one unknown, so one evaluation strictly between :math:`m_0` and :math:`m_1`
gives :math:`\rho` and the odds that meet a bound :math:`b` with equality,
:math:`x^* = (b - m_0)/(\rho\,(m_1 - b))`. :func:`fit_odds` iterates that from a starting
guess; a value that rounds to a pure action's moves the probe by :data:`FIT_STEP` towards
the other, for at most :data:`FIT_PROBES` evaluations. Both probabilities are formed
without a subtraction, :math:`x/(1+x)` and :math:`1/(1+x)`, and the chain's stationary law
keeps its relative accuracy (GTH, :mod:`secopt.mdp.stationary`). From a good start it ends
after one or two evaluations, the bound met to :data:`FIT_RTOL`.
"""

from __future__ import annotations

import numpy as np

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, evaluate_policy
from secopt.mdp.objective import BoundRow

__all__ = ["excess", "fit_odds", "FIT_PROBES", "FIT_STEP", "FIT_RTOL"]


def excess(row: BoundRow, ev: Evaluation) -> float:
    """``sign * (m - b)``: positive where the bound is violated."""
    return row.sign * (ev.metrics[row.metric] - row.bound)


#: exact evaluations at most for one fit
FIT_PROBES = 12
#: a probe whose value rounds to a pure action's moves its odds by this factor
FIT_STEP = 1e8
#: the fit stops when the bound is met to this (relative)
FIT_RTOL = 1e-15


def fit_odds(
    model: MDP,
    row: BoundRow,
    base: np.ndarray,
    s: int,
    a0: np.ndarray,
    a1: np.ndarray,
    ends: tuple[Evaluation, Evaluation],
    odds: float,
) -> tuple[np.ndarray, Evaluation] | None:
    """``(policy, evaluation)``: the actions ``base`` with ``a1[s]`` against ``a0[s]`` at
    state ``s`` at the odds that meet ``row`` with equality, fitted to exact evaluations
    from ``odds`` (module docstring); ``ends`` are the evaluations at odds 0 and infinity.
    The probe nearest the bound, or ``None`` if no probe lies between the ends' values.

    Examples
    --------
    Two states; action 0 stays, action 1 moves to the other state; "bad" is 1 in state 1.
    Leaving state 0 with probability p and always coming back spends p / (1 + p) of the
    time away, so bad <= 0.25 holds with equality at p = 1/3, odds 1/2.

    >>> from secopt.mdp.objective import Constraint, bound_rows
    >>> P = [[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]]
    >>> m = MDP.from_arrays(P, {"bad": [[0, 0], [1, 1]]})
    >>> (row,) = bound_rows(Constraint("bad", at_most=0.25))
    >>> a0, a1 = np.array([0, 1]), np.array([1, 1])
    >>> ends = tuple(evaluate_policy(m, m.deterministic(a)) for a in (a0, a1))
    >>> pol, ev = fit_odds(m, row, a0, 0, a0, a1, ends, odds=1.0)
    >>> pol[0].round(12).tolist(), round(ev.metrics["bad"], 15)
    ([0.666666666667, 0.333333333333], 0.25)
    """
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
        if not (min(m0, m1) < value < max(m0, m1)):  # rounded to an end's value
            odds = odds / FIT_STEP if abs(value - m1) <= abs(value - m0) else odds * FIT_STEP
            continue
        if best is None or abs(excess(row, ev)) < abs(excess(row, best[1])):
            best = (pol, ev)
        if abs(excess(row, ev)) <= FIT_RTOL * scale:
            break
        rho = (value - m0) / (odds * (m1 - value))  # m(x) = (m0 + m1 rho x) / (1 + rho x)
        new = (row.bound - m0) / (rho * (m1 - row.bound))
        if not (np.isfinite(new) and new > 0.0) or new == odds:
            break
        odds = new
    return best
