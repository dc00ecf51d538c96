"""Constrained design: basic randomized optima, duality certificate, frontier."""

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from secopt import Channel, Constraint, Objective, TruncationWarning, known_model, solve_rvi
from secopt.solvers.design import duality_check, frontier, purify
from secopt.io.formulation import load
from secopt.solvers.lp import solve_lp
from secopt.mdp.core import MDP
from secopt.plant.objective import METRICS
from secopt.problem import Problem, min_threshold_unbounded

ROOT = Path(__file__).resolve().parents[2] / "formulations"


def _one_state_cmdp():
    """One state, two actions. Action 1 costs 1 and has metric 0; action 0 costs 0 and has
    metric 1. Transmit probability p gives cost p and metric 1 - p, so minimising the
    cost s.t. metric <= 0.3 gives p = 0.7 (randomized), value 0.7, and multiplier 1:
    relaxing the bound by d lowers p, and the value, by d."""
    cost = np.array([0.0, 1.0])
    metric = np.array([1.0, 0.0])
    metrics = {m: np.zeros(2) for m in METRICS}
    metrics["estimation_error"] = cost
    metrics["transmission_rate"] = metric
    return MDP(
        1,
        np.array([0, 0]),
        np.array([0, 1]),
        sp.csr_array(np.ones((2, 1))),
        metrics,
        0,
        np.array([False]),
        "known",
        {"N": 0},
    )


def test_hand_solved_cmdp():
    m = _one_state_cmdp()
    obj = Objective({"estimation_error": 1.0})
    cons = [Constraint("transmission_rate", at_most=0.3)]
    lp = solve_lp(m, obj, cons)
    pol, ev, info = purify(m, obj, cons, lp)
    assert info["basic"] and info["randomized_state"] == 0
    assert pol[0, 1] == pytest.approx(0.7, abs=1e-12)
    assert ev.value(obj) == pytest.approx(0.7, abs=1e-12)
    assert lp.extra["multipliers"][0]["multiplier"] == pytest.approx(1.0, rel=1e-6)


def _highs_constrained(model, objective, metric, bound):
    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    A_eq = sp.vstack([E - model.P.T, sp.csr_array(np.ones((1, L)))]).tocsr()
    r = linprog(
        model.cost(objective),
        A_ub=model.metrics[metric][None, :],
        b_ub=[bound],
        A_eq=A_eq,
        b_eq=np.r_[np.zeros(S), 1.0],
        bounds=(0, None),
        method="highs",
    )
    assert r.status == 0
    return r.fun


def _dense_metrics(model, transmit):
    """Independent evaluation: dense chain, left null vector by least squares."""
    S = model.n_states
    P = model.P.toarray()
    Ppi = (1 - transmit)[:, None] * P[0::2] + transmit[:, None] * P[1::2]
    A = np.vstack([Ppi.T - np.eye(S), np.ones((1, S))])
    pi = np.linalg.lstsq(A, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    return {
        k: float(pi @ ((1 - transmit) * v[0::2] + transmit * v[1::2]))
        for k, v in model.metrics.items()
    }


@pytest.mark.parametrize(
    "objective, metric, bound",
    [
        ({"information": 1.0}, "estimation_error", 5.0),
        ({"information": 1.0}, "estimation_error", 6.0),
        ({"estimation_error": 1.0}, "transmission_rate", 0.5),
        ({"estimation_error": 1.0}, "information", 0.5),
    ],
)
def test_constrained_designs_against_highs(paper_system, objective, metric, bound):
    p = Problem(
        paper_system,
        Channel(0.6, 0.6),
        Objective(objective),
        constraints=(Constraint(metric, at_most=bound),),
        truncation=12,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    model = r.model
    assert r.objective == pytest.approx(
        _highs_constrained(model, p.objective, metric, bound), rel=1e-7
    )
    assert r.randomized_states <= 1
    assert r.extra["basic"]["basic"]
    dense = _dense_metrics(model, r.transmit_probability)
    assert dense[metric] == pytest.approx(bound, abs=1e-8 * max(1.0, bound))
    assert r.extra["duality"]["gap"] < 1e-7


def test_design_formulation_n60(paper_system):
    r = load(ROOT / "design-min-information-error-budget.toml").solve()
    assert r.status == "optimal" and r.randomized_states == 1
    assert r.metrics["estimation_error"] == pytest.approx(6.0, abs=1e-10)
    assert r.extra["duality"]["gap"] < 1e-8
    # the shadow price is the slope of the value in the bound (central difference)
    mu = r.extra["multipliers"][0]["multiplier"]
    vals = []
    for b in (5.99, 6.01):
        vals.append(
            load(ROOT / "design-min-information-error-budget.toml", [f"constraint.0.at_most={b}"])
            .solve()
            .objective
        )
    assert -(vals[1] - vals[0]) / 0.02 == pytest.approx(mu, rel=1e-3)


def test_maximising_eavesdropper_error_is_unbounded():
    """t* = 2 (paper, Section VII-B), and the t = 2 threshold policy has E[tr P] = 7.53 (paper's
    table) < 8: the budget admits infinite E[tr P_e]."""
    p = load(ROOT / "design-max-eavesdropper-error-budget.toml")
    assert min_threshold_unbounded(p.system, p.channel) == 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    assert r.status == "unbounded"
    # a budget below the threshold policy's E[tr P] is not provably unbounded
    tight = p.replace(constraints=(Constraint("estimation_error", at_most=5.0),))
    assert not tight._unbounded_under_constraints()


def test_frontier_convex_monotone_and_vertices_are_weighted_optima(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 30)
    fr = frontier(m, "estimation_error", "information", points=20)
    V = fr.vertices
    assert np.all(np.diff(V[:, 0]) > 0) and np.all(np.diff(V[:, 1]) < 0)  # monotone
    slopes = np.diff(V[:, 1]) / np.diff(V[:, 0])
    assert np.all(np.diff(slopes) >= -1e-9 * np.abs(slopes[1:]))  # convex
    # every vertex is the optimum of the weighted problem at its multiplier (RVI, independent)
    for j in (0, len(V) // 2, len(V) - 2):
        t = fr.multipliers[j]
        r = solve_rvi(m, Objective({"information": 1.0, "estimation_error": t}))
        assert r.objective == pytest.approx(V[j, 1] + t * V[j, 0], rel=1e-9)
    # beta-sweep points of the paper lie on the frontier (never below it)
    for _, x, y in fr.sweep:
        k = np.searchsorted(V[:, 0], x)
        if 0 < k < len(V):
            a = (x - V[k - 1, 0]) / (V[k, 0] - V[k - 1, 0])
            assert y >= (1 - a) * V[k - 1, 1] + a * V[k, 1] - 1e-9


def test_frontier_bad_inputs(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 5)
    with pytest.raises(ValueError, match="unknown metric"):
        frontier(m, "nope", "information")
    with pytest.raises(ValueError, match="must differ"):
        frontier(m, "information", "information")
    with pytest.raises(ValueError, match="points"):
        frontier(m, "estimation_error", "information", points=1)


def test_duality_check_detects_wrong_multiplier(paper_system, paper_channel):
    m = known_model(paper_system, paper_channel, 12)
    obj = Objective({"information": 1.0})
    cons = [Constraint("estimation_error", at_most=6.0)]
    lp = solve_lp(m, obj, cons)
    good = duality_check(m, obj, cons, lp)
    bad_extra = {
        **lp.extra,
        "multipliers": [
            {
                **lp.extra["multipliers"][0],
                "multiplier": 0.5 * lp.extra["multipliers"][0]["multiplier"],
            }
        ],
    }
    bad = duality_check(m, obj, cons, lp.replace(extra=bad_extra))
    assert good["gap"] < 1e-7 < bad["gap"]


def test_unbounded_truncations_the_lp_cannot_solve_are_still_reported():
    """At N = 40 the truncated optimum of the paper's trace trade-off sits on the boundary
    (E[tr P_e] ~ rho(A)^(2N)). Whether or not the LP copes, the status is 'unbounded' (a
    theorem) and the truncated value shown is the truncated optimum, checked here by
    policy iteration, an independent algorithm."""
    from secopt.solvers.pi import solve_pi

    p = load(ROOT / "paper-infinite-trace-known.toml").replace(truncation=40)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve("all")
    assert r.status == "unbounded" and r.objective == -np.inf
    ref = solve_pi(p.model(), p.objective).objective
    assert r.extra["truncated_objective"] == pytest.approx(ref, rel=1e-9)


def test_failed_artefact_solve_falls_back_with_a_note(monkeypatch):
    """Forced LP failure. Unconstrained unbounded problem: the truncated values come from
    RVI and a note says so. Constrained one: the witness threshold t = 2 is shown; it meets
    the budget E[tr P] <= 8 (7.53 in the paper's table). Its truncated E[tr P] at N = 30
    differs from the exact untruncated value by the tail, about ((1 - lambda) rho(A)^2)^N =
    0.69^30 = 1.5e-5 relative. A problem with a finite answer still raises."""
    import secopt.problem as problem
    from secopt import SolverError
    from secopt.plant.threshold import evaluate_threshold

    def broken(*a, **k):
        raise SolverError("forced failure")

    monkeypatch.setattr(problem, "solve_lp", broken)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        p = load(ROOT / "paper-infinite-trace-known.toml")
        r = p.solve("lp")
        assert r.status == "unbounded" and r.method == "rvi"
        assert any("forced failure" in n and "RVI" in n for n in r.notes)
        assert r.extra["truncated_objective"] == pytest.approx(
            solve_rvi(p.model(), p.objective).objective, rel=1e-12
        )
        d = load(ROOT / "design-max-eavesdropper-error-budget.toml")
        r = d.solve()
        assert r.status == "unbounded" and any("witness threshold policy t=2" in n for n in r.notes)
        exact = evaluate_threshold(d.system, d.channel, 2).metrics["estimation_error"]
        assert r.metrics["estimation_error"] == pytest.approx(exact, rel=5e-5)
        assert r.metrics["estimation_error"] <= 8.0
        with pytest.raises(SolverError, match="forced failure"):
            load(ROOT / "paper-infinite-information-known.toml").solve("lp")
