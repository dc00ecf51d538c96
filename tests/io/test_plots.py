"""Figures are written (matplotlib)."""

import pytest

from secopt import Objective, finite_model, frontier, known_model, solve_dp, solve_rvi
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
