"""Exact trade-off frontiers: convex, monotone, vertices are weighted optima (RVI)."""

import numpy as np
import pytest

from secopt import InputError, Objective, frontier, known_model, solve_rvi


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
        assert r.objective == pytest.approx(V[j, 1] + t * V[j, 0], rel=1e-9)
    # beta-sweep points of the paper lie on the frontier (never below it)
    for _, x, y in fr.sweep:
        k = np.searchsorted(V[:, 0], x)
        if 0 < k < len(V):
            a = (x - V[k - 1, 0]) / (V[k, 0] - V[k - 1, 0])
            assert y >= (1 - a) * V[k - 1, 1] + a * V[k, 1] - 1e-9
    assert fr.to_csv().splitlines()[0] == "x,y,multiplier,policy_id,x_metric,y_metric"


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
