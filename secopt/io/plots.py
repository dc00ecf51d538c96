"""Figures (extra ``plot``: matplotlib): trade-off frontiers and policy heat maps.

matplotlib is imported when a figure is drawn (with the non-interactive Agg backend), and a
missing installation is an :class:`~secopt.base.errors.InputError` saying how to get it.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.frontier import Frontier
from secopt.base.errors import InputError
from secopt.solvers.result import FiniteResult, StationaryResult

__all__ = ["pyplot", "plot_frontier", "plot_stage"]


def pyplot():
    """``matplotlib.pyplot`` with the non-interactive Agg backend, or a clear InputError."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("PNG output needs matplotlib: pip install 'secopt[plot]'") from None
    return plt


def plot_frontier(fr: Frontier, path: str, title: str = "") -> None:
    """Save the frontier: the exact boundary, its vertices and the paper's beta sweep."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(fr.points[:, 0], fr.points[:, 1], "-", color="C0", lw=1.5, label="exact frontier")
    shown = fr.vertices[fr.vertices[:, 0] <= fr.points[-1, 0] * (1 + 1e-12)]
    ax.plot(shown[:, 0], shown[:, 1], "o", color="C0", ms=4, label="vertices (deterministic)")
    driven = [j for j in fr.driven_by_truncation() if j < len(shown)]
    if driven:
        ax.plot(
            shown[driven, 0],
            shown[driven, 1],
            "o",
            mfc="none",
            mec="C1",
            ms=8,
            label="untruncated value differs (truncation-driven)",
        )
    if fr.sweep:
        sw = np.array([(x, y) for _, x, y in fr.sweep])
        inside = sw[:, 0] <= fr.points[-1, 0] * (1 + 1e-12)
        label = "β-sweep (paper)"
        if not inside.all():
            label += f"; {int((~inside).sum())} beyond the x range not shown"
        ax.plot(sw[inside, 0], sw[inside, 1], "x", color="C3", ms=6, label=label)
    ax.set_xlabel(fr.x_metric)
    ax.set_ylabel(fr.y_metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stage(
    res: StationaryResult | FiniteResult, k: int | None, path: str, title: str = ""
) -> None:
    """Heat map of the decisions over ``(n, n_e)`` (the paper's Figs. threshold_plot and
    threshold_plot2): stage ``k`` of a finite horizon (reachable states ``n, n_e < k``) or
    the stationary policy."""
    plt = pyplot()
    if isinstance(res, FiniteResult):
        grid = res.stage_grid(k)[:k, :k]
        label = f"k = {k}"
    else:
        grid = res.grid()
        label = "stationary"
    if grid.ndim != 2:
        raise InputError(
            f"a heat map needs a two-coordinate layout, found {res.model.layout.names}"
        )
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    im = ax.imshow(grid, origin="lower", cmap="Greys", vmin=0, vmax=1, aspect="equal")
    ax.set_xlabel("$n_e$  ($P_{e,k-1|k-1} = f^{n_e}(\\bar P)$)")
    ax.set_ylabel("$n$  ($P_{k-1|k-1} = f^{n}(\\bar P)$)")
    ax.set_title(title or f"$\\nu^*$ ({label}); black = transmit", fontsize=9)
    ax.set_xticks(range(grid.shape[1]))
    ax.set_yticks(range(grid.shape[0]))
    fig.colorbar(im, ax=ax, ticks=[0, 1], fraction=0.046)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
