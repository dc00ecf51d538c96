"""Exact trade-off frontiers: convex, monotone, vertices are weighted optima (RVI)."""

import numpy as np
import pytest

from secopt import InputError, Objective, evaluate_policy, frontier, known_model, solve_rvi
from secopt.models.extension import estimation


def test_frontier_convex_monotone_and_vertices_are_weighted_optima(paper_system, channel):
    m = known_model(paper_system, channel, 30)
    fr = frontier(m, "estimation_error", "information", points=20)
    V = fr.vertices
    assert len(V) >= 4
    assert np.all(np.diff(V[:, 0]) > 0) and np.all(np.diff(V[:, 1]) < 0)  # monotone
    slopes = np.diff(V[:, 1]) / np.diff(V[:, 0])
    assert np.all(np.diff(slopes) >= -1e-9 * np.abs(slopes[1:]))  # convex
    # every vertex is the optimum of the weighted problem at its multiplier (RVI, independent)
    for j in (0, len(V) // 2, len(V) - 2):
        t = fr.multipliers[j]
        r = solve_rvi(m, Objective({"information": 1.0, "estimation_error": t}))
        assert r.truncated.objective == pytest.approx(V[j, 1] + t * V[j, 0], rel=1e-9)
    # beta-sweep points of the paper lie on the frontier (never below it)
    for _, x, y in fr.sweep:
        k = np.searchsorted(V[:, 0], x)
        if 0 < k < len(V):
            a = (x - V[k - 1, 0]) / (V[k, 0] - V[k - 1, 0])
            assert y >= (1 - a) * V[k - 1, 1] + a * V[k, 1] - 1e-9
    assert fr.to_csv().splitlines()[0].startswith("x,y,multiplier,policy_id,x_metric,y_metric,")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(x_metric="nope", y_metric="information"), "x_metric"),
        (dict(x_metric="information", y_metric="information"), "must differ"),
        (dict(x_metric="estimation_error", y_metric="information", points=1), "points"),
        (dict(x_metric="estimation_error", y_metric="information", x_max="big"), "x_max"),
    ],
)
def test_frontier_bad_inputs_name_the_argument(paper_system, channel, kwargs, message):
    with pytest.raises(InputError, match=message):
        frontier(known_model(paper_system, channel, 5), **kwargs)


@pytest.mark.slow
def test_frontier_vertices_carry_their_untruncated_values(paper_system, channel):
    """N = 40, information frontier: the left vertices' untruncated values are the curve's
    (within 1e-6), the right ones (schedules that wait a lot, boundary mass up to 1e-3) are
    flagged. A flagged vertex's untruncated information is confirmed independently: its
    policy, extended by the rule, evaluated on a model truncated at N2 = 120 gives that
    value to 1e-4, while the curve is 1% below it. The eavesdropper-error frontier's first
    vertex waits at the n_e boundary: its untruncated E[tr P_e] is inf."""
    N = 40
    m = known_model(paper_system, channel, N)
    fr = frontier(m, "estimation_error", "information", points=5)
    driven = fr.driven_by_truncation()
    assert fr.vertex_status(0) == "exact" and driven and driven[0] > 10
    row = fr.to_csv().splitlines()[1].split(",")
    assert row[3] == "v0" and row[8] == "exact"
    j = driven[-1]
    grid = m.layout.grid(estimation(m).transmit_probability(fr.policies[j]))
    idx = np.minimum(np.arange(121), N)
    far = evaluate_policy(known_model(paper_system, channel, 120), grid[np.ix_(idx, idx)].ravel())
    u = fr.untruncated[j].metrics["information"]
    assert far.metrics["information"] == pytest.approx(u, rel=1e-4)
    assert abs(fr.vertices[j, 1] - u) > 1e-3 * u


@pytest.mark.slow
def test_maximised_eavesdropper_error_frontier_is_flagged(paper_system, paper_channel):
    """The first vertex (least E[tr P], then most E[tr P_e]) waits at the n_e boundary:
    its untruncated E[tr P_e] is inf (the paper's channel, N = 30)."""
    fe = frontier(
        known_model(paper_system, paper_channel, 30),
        "estimation_error",
        "eavesdropper_error",
        points=3,
    )
    assert fe.vertex_status(0) == "inf" and 0 in fe.driven_by_truncation()
    assert fe.untruncated[0].metrics["eavesdropper_error"] == np.inf


def test_frontier_under_a_budget_on_a_third_metric(paper_system, channel):
    """E[nu] <= 0.6 on the information frontier (N = 10): every vertex meets the budget;
    a vertex is the optimum of its weighted design, checked against HiGHS on the plain
    occupation LP with the budget; once the budget is slack (x large) the vertices are
    the unconstrained frontier's."""
    from secopt import Constraint
    from tests.helpers import highs_occupation_lp

    m = known_model(paper_system, channel, 10)
    budget = Constraint("transmission_rate", at_most=0.6)
    fr = frontier(m, "estimation_error", "information", points=5, constraints=budget, x_max=30.0)
    free = frontier(m, "estimation_error", "information", points=5, x_max=30.0)
    assert fr.vertices[0, 0] > free.vertices[0, 0] + 0.5  # the budget binds at the left end
    for j in (0, len(fr.vertices) // 3):
        ev = evaluate_policy(m, fr.policies[j])
        assert ev.metrics["transmission_rate"] <= 0.6 + 1e-12
        t = fr.multipliers[j]
        obj = Objective({"information": 1.0, "estimation_error": t})
        ref = highs_occupation_lp(m, obj, [("transmission_rate", "<=", 0.6)])
        assert fr.vertices[j, 1] + t * fr.vertices[j, 0] == pytest.approx(ref, rel=1e-7)
    right = fr.vertices[-2]  # the last vertex below x_max: the budget is slack there
    assert any(np.allclose(right, v, rtol=1e-10) for v in free.vertices)


def test_progress_counts_the_weighted_solves(paper_system, channel, capsys):
    from secopt import known_model

    frontier(known_model(paper_system, channel, 6), "estimation_error", "information",
             points=5, betas=[0.5], progress=True)  # fmt: skip
    err = capsys.readouterr().err
    assert "frontier" in err and "vertices=" in err


def test_frontier_of_a_users_model_is_the_lower_hull_of_its_deterministic_policies():
    """Machine replacement (tests/textbook.py) with its own metric names: the frontier of
    (downtime, cost) is the lower-left convex hull of the 16 deterministic policies'
    (downtime, cost), each evaluated by the Cesàro limit in the test (brute force)."""
    import itertools

    from tests.textbook import cesaro_gain, machine_replacement

    m = machine_replacement()
    P = np.stack([m.policy_matrix(m.deterministic(np.full(4, a))).toarray() for a in (0, 1)])
    C = {}
    for k in ("cost", "downtime"):
        C[k] = np.zeros((4, 2))
        C[k][m.state_of, m.action_of] = m.metrics[k]
    pts = set()
    for pol in itertools.product((0, 1), repeat=4):
        Ppi = P[list(pol), np.arange(4)]
        pts.add(
            tuple(
                round(float(cesaro_gain(Ppi, C[k][np.arange(4), list(pol)])[0]), 12)
                for k in ("downtime", "cost")
            )
        )
    # lower hull from the least downtime to the least cost (monotone chain)
    hull = []
    for p in sorted(pts):
        while (
            len(hull) >= 2
            and (
                (hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1])
                - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0])
            )
            <= 0
        ):
            hull.pop()
        hull.append(p)
    least_cost = min(pts, key=lambda p: (p[1], p[0]))
    hull = [p for p in hull if p[0] <= least_cost[0]]
    fr = frontier(m, "downtime", "cost", points=5)
    np.testing.assert_allclose(fr.vertices, np.array(hull), rtol=1e-10, atol=1e-12)
    assert fr.driven_by_truncation() == []  # a user's exact model: nothing truncated
    assert all(p.shape == (4, 2) for p in fr.policies)
    with pytest.raises(InputError, match="no y_metric 'nope' .*it has cost, downtime"):
        frontier(m, "downtime", "nope")


def test_the_csv_lists_every_vertex_with_its_status(paper_system, channel):
    """The trace frontier at N = 10: E[tr P_e] is unbounded (Theorem 3.4), so the
    vertices' untruncated eavesdropper errors differ from the curve. Every vertex in the
    x range is a CSV row with its status, and each mixture row between vertices that are
    not exact says so."""
    import csv
    import io

    m = known_model(paper_system, channel, 10)
    fr = frontier(m, "estimation_error", "eavesdropper_error", points=20)
    rows = list(csv.DictReader(io.StringIO(fr.to_csv())))
    x_end = fr.points[-1, 0] * (1 + 1e-12)
    vertex_rows = {
        r["policy_id"]: r["status"] for r in rows if not r["policy_id"].startswith("mix")
    }
    in_range = [j for j in range(len(fr.vertices)) if fr.vertices[j, 0] <= x_end]
    assert {f"v{j}" for j in in_range} == set(vertex_rows)
    for j in in_range:
        assert vertex_rows[f"v{j}"] == fr.vertex_status(j)
    assert fr.driven_by_truncation()
    for r in rows:
        if r["policy_id"].startswith("mix:"):
            a, b = (int(v[1:]) for v in r["policy_id"][4:].split("-"))
            driven = {fr.vertex_status(a), fr.vertex_status(b)} != {"exact"}
            assert r["status"] == ("mixture (truncation-driven)" if driven else "mixture")
    xs = [float(r["x"]) for r in rows]
    assert xs == sorted(xs)
