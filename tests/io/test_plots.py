"""Figures are written (matplotlib)."""

import pytest

from secopt import Objective, finite_model, frontier, known_model, solve_dp, solve_rvi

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
