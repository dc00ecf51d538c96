"""Figures (extra ``plot``: matplotlib): trade-off frontiers and policy heat maps.

matplotlib is imported when a figure is drawn (with the non-interactive Agg backend), and a
missing installation is an :class:`~secopt.base.errors.InputError` saying how to get it.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.frontier import Frontier
from secopt.base.errors import InputError
from secopt.solvers.result import FiniteResult, StationaryResult

__all__ = ["pyplot", "plot_frontier", "plot_stage", "plot_sweep", "visited_extent"]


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
    shown = fr.vertices[fr.vertices[:, 0] <= fr.points[-1, 0] * (1 + 1e-12)]
    driven = [j for j in fr.driven_by_truncation() if j < len(shown)]
    curve = (
        f"truncated model's frontier ({len(driven)} of {len(shown)} vertices truncation-driven)"
        if driven
        else "exact frontier"
    )
    ax.plot(
        fr.points[:, 0], fr.points[:, 1], "--" if driven else "-", color="C0", lw=1.5, label=curve
    )
    ax.plot(shown[:, 0], shown[:, 1], "o", color="C0", ms=4, label="vertices (deterministic)")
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
    ax.set_xlabel(f"{METRIC_LABELS.get(fr.x_metric, fr.x_metric)}  ({fr.x_metric})")
    ax.set_ylabel(f"{METRIC_LABELS.get(fr.y_metric, fr.y_metric)}  ({fr.y_metric})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: a stationary heat map draws the states the optimal chain visits with at least this
#: long-run probability (and :data:`HEATMAP_MARGIN` more in each direction)
HEATMAP_VISIT_FLOOR = 1e-9
#: states drawn beyond the visited region on each axis, so the first unvisited ones show
HEATMAP_MARGIN = 3
#: tick labels per axis at most
HEATMAP_TICKS = 10


def visited_extent(res: StationaryResult, floor: float = HEATMAP_VISIT_FLOOR) -> tuple[int, int]:
    """Rows and columns ``(n, n_e)`` a stationary heat map draws: the largest counters the
    optimal chain visits with long-run probability at least ``floor`` (over every channel
    state), plus :data:`HEATMAP_MARGIN`, within the grid. At N = 100 the paper's chain
    lives on a thin region near the origin; the rest of the grid is never visited.

    Examples
    --------
    Always transmitting (the least own error), both counters are independent geometric
    laws, the state ``(i, j)`` has mass ``l l_e (1 - l)^i (1 - l_e)^j``; with l = 0.8,
    l_e = 0.6 it is at least 1e-9 up to i = 12 and j = 21, so 13 + 3 rows and 22 + 3 columns:

    >>> from secopt import Channel, Objective, System, known_model, solve_rvi
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=[[1, 0], [0, 1]], R=[[1]])
    >>> m = known_model(s, Channel(0.8, 0.6), 100)
    >>> visited_extent(solve_rvi(m, Objective({"estimation_error": 1.0})))
    (16, 25)
    """
    mass = np.asarray(res.model.layout.grid(np.asarray(res.distribution, dtype=float)))
    if mass.ndim == 3:
        mass = mass.sum(axis=2)
    rows, cols = np.nonzero(mass >= floor)
    size_n, size_e = mass.shape
    if rows.size == 0:
        return size_n, size_e
    return (
        min(size_n, int(rows.max()) + 1 + HEATMAP_MARGIN),
        min(size_e, int(cols.max()) + 1 + HEATMAP_MARGIN),
    )


def plot_stage(
    res: StationaryResult | FiniteResult,
    k: int | None,
    path: str,
    title: str = "",
    whole_grid: bool = False,
) -> None:
    """Heat map of the decisions over ``(n, n_e)`` (the paper's Figs. threshold_plot and
    threshold_plot2): stage ``k`` of a finite horizon (reachable states ``n, n_e < k``) or
    the stationary policy, drawn on the states the optimal chain visits
    (:func:`visited_extent`; the title says so) unless ``whole_grid``. On a Markov link,
    one panel per channel state; with power levels the colour is the expected level
    ``sum_a a pi(a|s)`` (0 waits)."""
    plt = pyplot()
    model = res.model
    lay = model.layout
    if isinstance(res, FiniteResult):
        policy = res.policy[k - 1]
        label = f"k = {k}"
    else:
        policy = res.policy
        label = "stationary"
    names = lay.names
    if names[:2] != ("n", "n_e") or len(names) > 3 or (len(names) == 3 and names[2] != "c"):
        raise InputError(f"a heat map needs the layout (n, n_e[, c]), found {names}")
    levels = model.n_actions - 1
    value = lay.grid(np.asarray(policy, dtype=float) @ np.arange(model.n_actions))
    if value.ndim == 2:
        value = value[..., None]
    shown = ""
    if isinstance(res, FiniteResult):
        value = value[:k, :k]
    elif not whole_grid:
        rows, cols = visited_extent(res)
        if (rows, cols) != value.shape[:2]:
            shown = (
                f"\nn < {rows}, n_e < {cols} of the grid to N = {value.shape[0] - 1} (visited "
                f"with prob. >= {HEATMAP_VISIT_FLOOR:g}, + {HEATMAP_MARGIN})"
            )
        value = value[:rows, :cols]
    panels = value.shape[-1]
    fig, axes = plt.subplots(
        1, panels, figsize=(4.4 * panels + 0.6, 4.2), squeeze=False, constrained_layout=True
    )
    if levels > 1:  # one shade per action, centred on its integer
        cmap, lo, hi = plt.get_cmap("Greys", levels + 1), -0.5, levels + 0.5
    else:  # a randomized state is grey by its transmit probability
        cmap, lo, hi = plt.get_cmap("Greys"), 0.0, 1.0
    for c, ax in enumerate(axes[0]):
        im = ax.imshow(value[..., c], origin="lower", cmap=cmap, vmin=lo, vmax=hi, aspect="equal")
        ax.set_xlabel("$n_e$  ($P_{e,k-1|k-1} = f^{n_e}(\\bar P)$)")
        if c == 0:
            ax.set_ylabel("$n$  ($P_{k-1|k-1} = f^{n}(\\bar P)$)")
        if panels > 1:
            ax.set_title(f"channel state {lay.value_label('c', c)}", fontsize=9)
        for axis, length in ((ax.xaxis, value.shape[1]), (ax.yaxis, value.shape[0])):
            step = -(-length // HEATMAP_TICKS)  # at most HEATMAP_TICKS labels
            axis.set_ticks(range(0, length, step))
    what = "black = transmit" if levels == 1 else "shade = power level (white waits)"
    fig.suptitle(title or f"$\\nu^*$ ({label}); {what}{shown}", fontsize=9)
    bar = fig.colorbar(im, ax=axes[0].tolist(), ticks=range(levels + 1), fraction=0.046)
    bar.ax.set_yticklabels(list(model.actions))
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: axis labels of the metrics in the paper's notation and units
METRIC_LABELS = {
    "estimation_error": "E[tr P]",
    "eavesdropper_error": "E[tr P_e]",
    "information": "E[I_e] (nats)",
    "transmission_rate": "transmission rate",
    "energy": "energy per step",
    "objective": "objective",
    "truncated_objective": "objective (truncated model)",
}


def _tick(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


def plot_sweep(frame, path: str, x: str, z: str, y: str | None = None, title: str = "") -> None:
    """A sweep's metric ``z`` as a heat map over the axes ``x`` and ``y``, or as lines over
    ``x`` (one line per value of the other axes). Failed points and infinite values are
    gaps. ``frame`` is a :func:`secopt.apps.sweep.sweep` table."""
    plt = pyplot()
    cols = list(frame.columns)
    params = cols[: cols.index("point")] if "point" in cols else []
    for name, key in (("--x", x), ("--y", y)):
        if key is not None and key not in params:
            raise InputError(f"{name} must be a swept key ({', '.join(params)}), found {key!r}")
    if z not in cols or z in params or z == "point":
        raise InputError(f"--z must be a result column such as objective or a metric, found {z!r}")
    values = frame[z].astype(float).where(lambda v: np.isfinite(v))
    data = frame.assign(_z=values)
    others = [p for p in params if p not in (x, y)]
    fig, ax = plt.subplots(figsize=(6, 4.4))
    if y is not None:
        if y == x:
            raise InputError("--x and --y must be different keys")
        if others and data.groupby([x, y]).size().max() > 1:
            raise InputError(
                f"a heat map over {x} and {y} needs the other swept keys fixed, found "
                f"{', '.join(others)} varying"
            )
        table = data.pivot_table(index=y, columns=x, values="_z", aggfunc="first", dropna=False)
        im = ax.imshow(table.to_numpy(float), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(table.shape[1]), [_tick(v) for v in table.columns], rotation=45)
        ax.set_yticks(range(table.shape[0]), [_tick(v) for v in table.index])
        ax.set_ylabel(y)
        fig.colorbar(im, ax=ax, label=METRIC_LABELS.get(z, z))
    else:
        groups = data.groupby(others) if others else [((), data)]
        for key, part in groups:
            part = part.sort_values(x)
            label = ", ".join(
                f"{k}={v}"
                for k, v in zip(others, key if isinstance(key, tuple) else (key,), strict=True)
            )
            ax.plot(part[x], part["_z"], "o-", ms=3, label=label or None)
        ax.set_ylabel(METRIC_LABELS.get(z, z))
        ax.grid(alpha=0.3)
        if others:
            ax.legend(fontsize=7)
    ax.set_xlabel(x)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
