"""Figures are written (matplotlib)."""

import pytest

from secopt import Channel, Objective, finite_model, frontier, known_model, solve_dp, solve_rvi
from secopt.base.errors import InputError

pytest.importorskip("matplotlib")

from secopt.io.plots import plot_frontier, plot_stage  # noqa: E402


def test_frontier_and_heatmaps_are_written(tmp_path, paper_system, channel):
    m = known_model(paper_system, channel, 12)
    plot_frontier(frontier(m, "estimation_error", "information", points=5), tmp_path / "f.png")
    plot_stage(solve_rvi(m, Objective.information_tradeoff(0.05)), None, tmp_path / "s.png")
    r = solve_dp(finite_model(paper_system, channel, 6), Objective.trace_tradeoff(0.7), 6)
    plot_stage(r, 4, tmp_path / "k4.png")
    for name in ("f.png", "s.png", "k4.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_sweep_plots_and_their_argument_checks(tmp_path):
    """A 2 x 2 table: a heat map over both keys, lines over one; keys and columns checked."""
    import pandas as pd

    from secopt.io.plots import plot_sweep

    frame = pd.DataFrame(
        {
            "a": [1, 1, 2, 2],
            "b": [0.1, 0.2, 0.1, 0.2],
            "point": ["p1", "p2", "p3", "p4"],
            "status": ["optimal", "optimal", "error", "optimal"],
            "information": [0.5, 0.4, None, float("inf")],
        }
    )
    for name, y in (("heat.png", "b"), ("lines.svg", None)):
        plot_sweep(frame, str(tmp_path / name), "a", "information", y)
        assert (tmp_path / name).stat().st_size > 0
    with pytest.raises(InputError, match="--x must be a swept key"):
        plot_sweep(frame, str(tmp_path / "x.png"), "c", "information")
    with pytest.raises(InputError, match="--z must be a result column"):
        plot_sweep(frame, str(tmp_path / "x.png"), "a", "a")
    with pytest.raises(InputError, match="different keys"):
        plot_sweep(frame, str(tmp_path / "x.png"), "a", "information", "a")


@pytest.mark.parametrize("lam, lam_e", [(0.8, 0.6), (0.65, 0.45), (0.9, 0.3)])
def test_a_stationary_heat_map_draws_the_visited_states(paper_system, lam, lam_e, tmp_path):
    """Hand derivation: minimising the own error alone, the optimum always transmits (the
    first counter resets on every reception, the second on every eavesdrop), so the two
    counters are independent geometric laws and the state (i, j) has long-run mass
    l l_e (1 - l)^i (1 - l_e)^j. The drawn rows are the largest i with l l_e (1 - l)^i at
    least the floor, plus one and the margin; the columns likewise."""
    import math

    from secopt.io.plots import HEATMAP_MARGIN, HEATMAP_VISIT_FLOOR, visited_extent

    m = known_model(paper_system, Channel(lam, lam_e), 100)
    res = solve_rvi(m, Objective({"estimation_error": 1.0}))
    assert res.policy[:, 1].min() == 1.0  # always transmit

    def last(p):
        return math.floor(math.log(HEATMAP_VISIT_FLOOR / (lam * lam_e)) / math.log(1 - p))

    assert visited_extent(res) == (
        last(lam) + 1 + HEATMAP_MARGIN,
        last(lam_e) + 1 + HEATMAP_MARGIN,
    )
    plot_stage(res, None, tmp_path / "s.png")
    plot_stage(res, None, tmp_path / "whole.png", whole_grid=True)
    assert (tmp_path / "s.png").stat().st_size > 1000
