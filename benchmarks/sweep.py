"""Sweep throughput: one grid on 1 and 2 local workers, and the per-point overhead.

The grid (40 points by default): the information-minimising design under E[tr P] <= b
(formulations/design-min-information-error-budget.toml, N = 60) over the eavesdropper's
reception lambda_e (5 values) x the budget b (8 values). Five models (one per lambda_e)
are built on each worker; budgets reuse them.

Columns: wall time of the whole sweep (cluster start-up included), points per second,
and the per-point overhead, that is, what a point costs beyond ``Problem.solve`` on an
already built model:

* in this process: the formulation keys applied, the problem validated, the cached
  system and model looked up and the row built, timed around the solve of each point;
* on the cluster: (wall - start-up) x workers / points minus the mean ``solve_point``
  time (scheduling, transfer of the rows, the output file, idle workers at the end),
  measured on 200 cheap points (the paper's information trade-off at N = 5 over beta)
  where it is not hidden by the solves.

Rows: this process (``--workers 1``), then local clusters of 1 and 2 single-threaded
worker processes.

    python benchmarks/sweep.py [--N 60] [--workers 1 2]
"""

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from secopt.apps import sweep as sweep_module
from secopt.apps.sweep import _base, _section_key, solve_point, sweep
from secopt.io.formulation import apply_values, to_problem
from secopt.io.sweep_table import result_row

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "formulations" / "design-min-information-error-budget.toml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=60)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    grid = {
        "channel.eavesdrop": [0.3, 0.45, 0.6, 0.75, 0.9],
        "constraint.0.at_most": [4.5, 5.0, 5.5, 6.0, 7.0, 8.0, 10.0, 14.0],
    }
    overrides = [f"model.truncation={args.N}"]
    points = len(grid["channel.eavesdrop"]) * len(grid["constraint.0.at_most"])

    # per-point overhead in this process: everything solve_point does besides the solve
    base, _, _ = _base(FILE, overrides)
    sweep_module._MODELS.clear()
    extra = []
    for lam_e in grid["channel.eavesdrop"]:
        for b in grid["constraint.0.at_most"]:
            point = {"channel.eavesdrop": lam_e, "constraint.0.at_most": b}
            solve_point(point, base=base)  # builds (once per lambda_e) and caches the model
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                data = apply_values(base, point)
                key = _section_key(data, ("system", "channel", "power", "model"))
                system = sweep_module._SYSTEMS[_section_key(data, ("system",))]
                problem = to_problem(data, system=system)
                model = sweep_module._MODELS[key]
                t1 = time.perf_counter()
                res = problem.solve(model=model)
                t2 = time.perf_counter()
                result_row(res)
                extra.append(t1 - t0 + time.perf_counter() - t2)
    print(
        f"grid: {points} points (5 lambda_e x 8 budgets), N = {args.N}; per-point overhead in "
        f"this process (keys applied, problem validated, caches, row): median "
        f"{1e3 * np.median(extra):.2f} ms, max {1e3 * np.max(extra):.2f} ms"
    )
    print(f"{'workers':>8} {'wall s':>8} {'start s':>8} {'points/s':>9} {'solve ms':>9}")
    runs = [("here", 1)] + [("cluster", w) for w in args.workers]
    walls = {}
    for where, w in runs:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            if where == "cluster":
                from secopt.apps.executor import DaskExecutor

                ex = DaskExecutor(workers=w)
                ex._connect()
                start = time.perf_counter() - t0
                with ex:
                    frame = sweep(
                        FILE, grid, overrides=overrides, client=ex.client, out=f"{tmp}/s.csv"
                    )
            else:
                start = 0.0
                frame = sweep(FILE, grid, overrides=overrides, workers=1, out=f"{tmp}/s.csv")
            wall = time.perf_counter() - t0
        if frame.attrs["failed"]:
            raise SystemExit(
                f"{frame.attrs['failed']} points failed: {frame['error_message'].dropna().iloc[0]}"
            )
        walls[where, w] = wall
        solve = float(frame["solve_time_s"].mean())
        label = "1 (here)" if where == "here" else str(w)
        print(f"{label:>8} {wall:>8.2f} {start:>8.2f} {points / wall:>9.2f} {1e3 * solve:>9.1f}")
    if ("cluster", 1) in walls:
        for w in args.workers[1:]:
            print(
                f"speed-up of {w} workers over 1 worker: "
                f"{walls['cluster', 1] / walls['cluster', w]:.2f}x; over this process (where "
                f"BLAS and Clarabel may use every core): {walls['here', 1] / walls['cluster', w]:.2f}x"
            )

    cheap = {"objective.minimize.information": "0.005:0.995:200"}
    paper = ROOT / "formulations" / "paper-infinite-information-known.toml"
    for w in args.workers:
        if w == 1:
            continue
        from secopt.apps.executor import DaskExecutor

        ex = DaskExecutor(workers=w)
        ex._connect()
        with ex:
            t0 = time.perf_counter()
            frame = sweep(paper, cheap, overrides=["model.truncation=5"], client=ex.client)
            wall = time.perf_counter() - t0
        solve = float(frame["solve_time_s"].mean())
        print(
            f"200 cheap points on {w} workers: {wall:.2f} s, solve_point {1e3 * solve:.1f} ms, "
            f"cluster overhead {1e3 * (wall * w / 200 - solve):.1f} ms per point"
        )


if __name__ == "__main__":
    main()
