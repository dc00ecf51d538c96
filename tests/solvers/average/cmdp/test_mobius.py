"""The one-state Möbius fit (secopt.solvers.average.cmdp.mobius) and the polish that starts from it
(secopt.solvers.average.cmdp.smdp.polish), on a chain whose mixing probability has a closed form."""

import numpy as np
import pytest

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import Constraint, bound_rows
from secopt.solvers.average.cmdp.mobius import fit_odds
from secopt.solvers.average.cmdp.smdp import polish


def _excursion(eps: float) -> MDP:
    """State 0 (home) stays under action 0 and leaves under action 1; state 1 (away,
    "bad" 1) returns home with probability ``eps`` per step under either action."""
    stay = [[1.0, 0.0], [eps, 1.0 - eps]]
    leave = [[0.0, 1.0], [eps, 1.0 - eps]]
    return MDP.from_arrays([stay, leave], {"bad": [[0.0, 0.0], [1.0, 1.0]]})


def _closed_form(b: float, eps: float) -> float:
    """Leaving home with probability q spends 1/q steps home and 1/eps away per cycle,
    so the time away is (1/eps) / (1/q + 1/eps) = q / (q + eps), which equals b at
    q = b eps / (1 - b)."""
    return b * eps / (1.0 - b)


@pytest.mark.parametrize("b, eps", [(0.25, 0.5), (1e-6, 1e-3), (1e-9, 0.1)])
def test_the_fit_meets_the_bound_at_the_closed_form_probability(b, eps):
    m = _excursion(eps)
    (row,) = bound_rows(Constraint("bad", at_most=b))
    a0, a1 = np.array([0, 0]), np.array([1, 0])
    ends = tuple(evaluate_policy(m, m.deterministic(a)) for a in (a0, a1))
    pol, ev = fit_odds(m, row, a0, 0, a0, a1, ends, odds=1.0)
    assert pol[0, 1] == pytest.approx(_closed_form(b, eps), rel=1e-12)
    assert ev.metrics["bad"] == pytest.approx(b, rel=1e-14)


@pytest.mark.parametrize("b, eps", [(0.5, 1e-8), (0.3, 1e-9), (1e-3, 1e-7)])
@pytest.mark.parametrize("start", [0.5, 2.0, 10.0])
def test_polish_meets_a_bound_whose_probability_is_below_newtons_step(b, eps, start):
    """A return probability ``eps`` of 1e-9 to 1e-7 puts the mixing probability (the
    closed form, 1e-10 to 1e-8) and the curvature of the metric below the
    finite-difference step of Newton's method (1e-7), which left these vertices 30-100 %
    off the bound; the polish starts from a vertex ``start`` times off and ends at the
    closed form."""
    m = _excursion(eps)
    rows = bound_rows(Constraint("bad", at_most=b))
    q = start * _closed_form(b, eps)
    vertex = np.array([[1.0 - q, q], [1.0, 0.0]])
    pol, ev = polish(m, vertex, np.array([0]), rows, np.array([True]))
    assert pol[0, 1] == pytest.approx(_closed_form(b, eps), rel=1e-12)
    assert ev.metrics["bad"] == pytest.approx(b, rel=1e-14)


def _two_excursions(eps1: float, eps2: float) -> MDP:
    """Homes A (state 0) and B (state 2) alternate; under action 1 a home leaves instead
    for its excursion (state 1 from A, 3 from B, "bad1" and "bad2" 1 there), which ends
    with probability ``eps`` per step at the other home."""
    P0 = np.zeros((4, 4))  # action 0: A -> B, B -> A
    P0[0, 2] = P0[2, 0] = 1.0
    P0[1, 1], P0[1, 2] = 1.0 - eps1, eps1
    P0[3, 3], P0[3, 0] = 1.0 - eps2, eps2
    P1 = P0.copy()  # action 1: the homes leave
    P1[0], P1[2] = np.eye(4)[1], np.eye(4)[3]
    bad1 = np.repeat([[0.0], [1.0], [0.0], [0.0]], 2, axis=1)
    bad2 = np.repeat([[0.0], [0.0], [0.0], [1.0]], 2, axis=1)
    return MDP.from_arrays([P0, P1], {"bad1": bad1, "bad2": bad2})


@pytest.mark.parametrize("eps", [1e-8, 1e-3])
def test_polish_meets_two_bounds_whose_probabilities_are_below_newtons_step(eps):
    """Leaving A with probability q1 and B with q2, a cycle A -> B -> A lasts
    T = 2 + u1 + u2 steps, u_i = q_i / eps the expected time on excursion i, so
    bad_i = u_i / T. Both bounds bad_i = b_i hold at T = 2 / (1 - b1 - b2),
    u_i = b_i T: q_i = 2 b_i eps / (1 - b1 - b2). At eps = 1e-8 that is about 1e-8, below
    Newton's finite-difference step on the probabilities (1e-7), not on the odds."""
    b1, b2 = 0.3, 0.2
    m = _two_excursions(eps, eps)
    rows = bound_rows([Constraint("bad1", at_most=b1), Constraint("bad2", at_most=b2)])
    q = [2 * b * eps / (1 - b1 - b2) for b in (b1, b2)]
    start = [2.0 * q[0], 0.5 * q[1]]
    vertex = np.array([[1 - start[0], start[0]], [1, 0], [1 - start[1], start[1]], [1, 0]])
    pol, ev = polish(m, vertex, np.array([0, 2]), rows, np.array([True, True]))
    assert pol[[0, 2], 1] == pytest.approx(q, rel=1e-12)
    assert [ev.metrics["bad1"], ev.metrics["bad2"]] == pytest.approx([b1, b2], rel=1e-14)
