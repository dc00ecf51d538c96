"""Constrained designs on nearly decomposable chains (issue 40, "silent wrong answers"):
two blocks of two states coupled by 1e-9, so every passage between them takes ~1e9 steps.

References, independent of secopt's solvers: each deterministic policy's long-run averages
by a 40-digit mpmath solve of the stationary equations (the stored rows normalised in
mpmath: a row sum off by 1e-16 is a leak far above the coupling), and the constrained
optimum as the least cost over the convex hull of those (c, d) points, the occupation
measures of a unichain model being mixtures of the deterministic policies' (Altman 1999,
Theorem 4.1; every transition here is positive, so every policy is unichain). With one
budget the optimum is a single feasible vertex or the mix of two that meets it exactly.
"""

import itertools
import warnings

import mpmath as mp
import numpy as np
import pytest

import secopt
from secopt import MDP, Constraint, Objective

COUPLING = 1e-9


def _two_blocks(seed: int):
    """P (A, S, S) with blocks {0, 1} and {2, 3} coupled by COUPLING, random c and d."""
    rng = np.random.default_rng(seed)
    P = np.zeros((2, 4, 4))
    for a, s in itertools.product(range(2), range(4)):
        own, other = ([0, 1], [2, 3]) if s < 2 else ([2, 3], [0, 1])
        w, u = rng.random(2), rng.random(2)
        P[a, s, own] = w / w.sum() * (1 - COUPLING)
        P[a, s, other] = u / u.sum() * COUPLING
    return P, rng.random((2, 4)), rng.random((2, 4))


def _averages(P, policy, costs):
    """Long-run averages of ``costs`` (each (A, S)) under ``policy`` (S, A), in mpmath."""
    with mp.workdps(40):
        S = P.shape[1]
        M = mp.matrix(S, S)
        for s in range(S):
            ws = mp.fsum(map(mp.mpf, policy[s]))
            for a in range(P.shape[0]):
                rs = mp.fsum(map(mp.mpf, P[a, s]))
                for t in range(S):
                    M[t, s] -= mp.mpf(policy[s, a]) / ws * mp.mpf(P[a, s, t]) / rs
            M[s, s] += 1
        for j in range(S):
            M[S - 1, j] = 1
        p = mp.lu_solve(M, mp.matrix([0] * (S - 1) + [1]))
        return [
            float(
                mp.fsum(
                    p[s] * mp.mpf(policy[s, a]) / mp.fsum(map(mp.mpf, policy[s])) * mp.mpf(c[a, s])
                    for s in range(S)
                    for a in range(P.shape[0])
                )
            )
            for c in costs
        ]


def _hull_optimum(points, budget):
    """min c over the convex hull of (c, d) points with d <= budget (None: infeasible)."""
    best = None
    for (ci, di), (cj, dj) in itertools.product(points, points):
        if di > budget:
            continue
        value = ci
        if dj > budget:  # the mix with weight lam on i meets the budget exactly
            lam = (dj - budget) / (dj - di)
            value = lam * ci + (1 - lam) * cj
        best = value if best is None else min(best, value)
    return best


#: the seeds that failed before (3, 18, 20, 25: refused; 28: infeasible) run by default
DEFAULT_SEEDS = (0, 1, 3, 18, 20, 25, 28)


@pytest.mark.parametrize(
    "seed",
    [s if s in DEFAULT_SEEDS else pytest.param(s, marks=pytest.mark.slow) for s in range(30)],
)
def test_a_budget_on_two_blocks_coupled_by_1e9_is_met_exactly_or_refused(seed):
    """The returned policy's exact metrics are what the report says (1e-12), the budget
    holds on them, and the objective is the hull optimum; or the hull has no feasible
    point and the status is infeasible. Before: 3 of these 30 were refused with a multichain
    LP value of 0 (below every cost), and the policies' d differed from the report by 1e-8."""
    P, c, d = _two_blocks(seed)
    m = MDP.from_arrays(P, {"c": c.T, "d": d.T})
    budget = 0.5 * (d.min() + d.max())
    points = [
        _averages(P, np.eye(2)[list(a)], (c, d)) for a in itertools.product(range(2), repeat=4)
    ]
    optimum = _hull_optimum(points, budget)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = secopt.solve(m, Objective({"c": 1.0}), Constraint("d", at_most=budget))
    if optimum is None:
        assert r.status == "infeasible"
        return
    exact_c, exact_d = _averages(P, r.policy, (c, d))
    assert r.status == "optimal"
    assert r.metrics["d"] == pytest.approx(exact_d, rel=1e-12, abs=1e-15)
    assert r.objective == pytest.approx(exact_c, rel=1e-12)
    assert exact_d <= budget * (1 + 1e-12)
    assert r.objective == pytest.approx(optimum, rel=1e-10)


def test_the_multichain_lp_does_not_claim_a_value_below_every_cost():
    """HiGHS's multichain LP on the coupled blocks of seed 3 reports 0 (its tolerance of
    1e-7 merges classes coupled by 1e-9), though every cost is positive (c >= min c > 0,
    so every average is): it is refused as unresolved, not reported as the least average
    over all policies."""
    from secopt.base.errors import SolverError
    from secopt.mdp.objective import bound_rows
    from secopt.solvers.average.multichain_lp import solve_multichain_lp

    P, c, d = _two_blocks(3)
    assert c.min() > 0
    m = MDP.from_arrays(P, {"c": c.T, "d": d.T})
    rows = bound_rows(Constraint("d", at_most=0.5 * (d.min() + d.max())))
    try:
        res, _ = solve_multichain_lp(m, Objective({"c": 1.0}), rows)
    except SolverError as exc:
        assert "below the unconstrained optimum" in str(exc)
    else:  # a HiGHS that resolves the chain: then its answer is the hull optimum's
        assert res.objective >= c.min()
