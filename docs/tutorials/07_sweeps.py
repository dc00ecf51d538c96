"""
Sweeps on a laptop and on a cluster
===================================

How does the least information leak under a budget :math:`\\mathrm{tr}\\,E[P] \\le b`
change with the eavesdropper's reception probability and with b? ``secopt sweep`` (and
:func:`secopt.sweep`) solves one formulation over a grid of its keys, any key ``--set``
takes, on Dask (:mod:`dask.distributed`): on the cores of a laptop, or on a cluster you
already have by its scheduler's address. Rows are written as points finish, so a sweep
that stops is resumed by running it again.
"""

# %%
# A cluster
# ---------
# Here a :class:`distributed.LocalCluster` stands in for a real one: two workers, threads
# of this process (worker *processes* import the script that starts them, so a script
# that starts them keeps its calls under ``if __name__ == "__main__":``, and secopt stops
# with that advice when it does not). ``secopt sweep FILE ... --scheduler tcp://head-node:8786`` (or
# ``scheduler=`` in Python) connects to any running scheduler in the same way, with
# secopt installed on the workers; without ``--scheduler`` secopt starts and closes a local
# cluster itself (``--workers W``, default one per core).
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from distributed import LocalCluster

import secopt

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
path = ROOT / "formulations" / "design-min-information-error-budget.toml"
grid = {"channel.eavesdrop": [0.4, 0.8], "constraint.0.at_most": [5.0, 6.0, 8.0]}
out = Path(tempfile.mkdtemp()) / "sweep.csv"

with LocalCluster(
    n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
) as cluster:
    start = time.perf_counter()
    table = secopt.sweep(
        path,
        grid,
        out=str(out),
        scheduler=cluster.scheduler_address,
        overrides=["model.truncation=40"],
    )
    print(f"{len(table)} points in {time.perf_counter() - start:.1f} s")

# %%
# One tidy row per point
# ----------------------
# The returned :class:`pandas.DataFrame` (and the CSV) has the grid's keys, the status,
# the objective, every metric and the randomized state of each design (the columns are
# documented in the :doc:`output contract </output>`). The budgets hold on the truncated
# model (N = 40 here); the untruncated own error exceeds them by about 1e-6, which the
# shipped N = 60 reduces (``docs/conventions.md``, "Untruncated metrics").
print(
    table[
        [
            "channel.eavesdrop",
            "constraint.0.at_most",
            "status",
            "objective",
            "estimation_error",
            "randomized",
        ]
    ].to_string(index=False)
)
assert (table["status"] == "optimal").all()

# %%
# Each point is an ordinary solve: one of them, solved again here in this process, gives
# the same design.
row = table[(table["channel.eavesdrop"] == 0.8) & (table["constraint.0.at_most"] == 6.0)].iloc[0]
direct = secopt.load(
    path, ["model.truncation=40", "channel.eavesdrop=0.8", "constraint.0.at_most=6.0"]
).solve()
print(f"sweep {row['objective']:.12f}, direct {direct.objective:.12f}")
assert abs(row["objective"] - direct.objective) <= 1e-12 * direct.objective

# %%
# Resuming
# --------
# Run the same sweep again with the same ``out``: the points already in the file are not
# recomputed (``workers=1`` runs in this process, no cluster needed). A sweep stopped by
# Ctrl-C, or one whose points failed (``retry_failed=True``), continues the same way.
start = time.perf_counter()
again = secopt.sweep(path, grid, out=str(out), workers=1, overrides=["model.truncation=40"])
print(f"{len(again)} rows, read back in {time.perf_counter() - start:.2f} s")
assert np.allclose(
    again.sort_values(list(grid))["objective"],
    table.sort_values(list(grid))["objective"],
    rtol=0,
    atol=0,
)

# %%
# Plotting
# --------
# A heat map of the least leak over the grid (``secopt sweep ... --plot sweep.png --x
# channel.eavesdrop --y constraint.0.at_most --z information`` draws the same).
pivot = table.pivot(index="constraint.0.at_most", columns="channel.eavesdrop", values="information")
fig, ax = plt.subplots(figsize=(5, 3.6))
image = ax.imshow(pivot.to_numpy(), origin="lower", aspect="auto", cmap="viridis")
ax.set_xticks(range(len(pivot.columns)), [f"{v:g}" for v in pivot.columns])
ax.set_yticks(range(len(pivot.index)), [f"{v:g}" for v in pivot.index])
ax.set_xlabel("channel.eavesdrop")
ax.set_ylabel("budget on tr E[P]")
fig.colorbar(image, label="least E[I_e] (nats)")
ax.set_title("least information leaked")
