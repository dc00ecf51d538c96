"""``secopt sweep`` and :func:`sweep`: one formulation solved over a grid of its keys.

The grid, the row columns and the resumable output file are :mod:`secopt.io.sweep_table`'s
(docs/output.md, "Sweeps"). Here: solving one point on a worker, and running the points
through an executor (:mod:`secopt.apps.executor`: a Dask cluster, or this process).

Rows
    One tidy row per point: the parameters, ``status``, ``objective``, each metric and its
    status, the truncated objective, the boundary mass, the randomized states and the
    thresholds in compact form, the solve time, and for a failed point (bad input,
    infeasible, solver failure) ``error_class`` and ``error_message``; a failed point never
    stops the sweep.

Reuse on the workers
    Each worker keeps the last :data:`CACHE_SIZE` systems (their Kalman filter and
    covariance chains) and models, keyed by the formulation sections that define them, so
    points that differ only in the objective, the budgets or the method solve on a model
    built once.

Your own model
    A formulation naming ``model.builder`` (:mod:`secopt.io.builder`) sweeps the same way:
    its axes are ``model.args.*`` (the builder's arguments), the objective's weights, the
    budgets and ``solve.*``; its rows have the model's own metric columns.
"""

from __future__ import annotations

import collections
import json
import math
import sys
import time
import warnings
from pathlib import Path

from secopt.apps.executor import executor as make_executor
from secopt.base import outputs
from secopt.base.errors import (
    InfeasibleError,
    InputError,
    SecoptError,
    TruncationWarning,
    UnknownKeyError,
)
from secopt.io.builder import check_sweep_key, is_builder, to_user_formulation
from secopt.io.contract import print_json
from secopt.io.formulation import apply_overrides, apply_values, read, to_formulation, to_problem
from secopt.io.sweep_table import (
    COLUMNS,
    SweepTable,
    cell,
    grid_points,
    pandas_module,
    point_key,
    result_row,
)
from secopt.plant.metrics import METRICS
from secopt.plant.system import System
from secopt.problem import Problem

__all__ = ["sweep", "solve_point", "summary", "SweepInterrupted", "COLUMNS"]

#: systems and models kept per worker
CACHE_SIZE = 8


class SweepInterrupted(SecoptError):
    """Ctrl-C during a sweep: the finished points are written; rerun to resume."""

    exit_code = 130


# ---------------------------------------------------------------- one point (on a worker)
_SYSTEMS: collections.OrderedDict = collections.OrderedDict()
_MODELS: collections.OrderedDict = collections.OrderedDict()


def _cached(cache, key, build):
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = build()
    cache[key] = value
    if len(cache) > CACHE_SIZE:
        cache.popitem(last=False)
    return value


def _section_key(data: dict, sections) -> str:
    return json.dumps({s: data.get(s) for s in sections}, sort_keys=True, default=str)


def _solve_user(data: dict, folder: str, method: str | None):
    """One point of a builder formulation: its model built once per ``[model]`` table."""
    model = _cached(
        _MODELS,
        "builder:" + folder + _section_key(data, ("model",)),
        lambda: to_user_formulation(data, folder).model,
    )
    return to_user_formulation(data, folder, model=model).solve(method)


def solve_point(point: dict, *, base: dict, method: str | None = None, folder: str = ".") -> dict:
    """Solve one point of a sweep and return its row (module docstring); never raises for
    a problem of the point itself. ``folder`` is where a ``.py`` builder path is found."""
    t0 = time.perf_counter()
    row = {k: cell(v) for k, v in point.items()} | {"point": point_key(point)}
    try:
        data = apply_values(base, point)
        if is_builder(data):
            res = _solve_user(data, folder, method)
            row |= result_row(res)
            if res.status == "infeasible":
                row |= {"error_class": "InfeasibleError", "error_message": res.message}
            row["solve_time_s"] = time.perf_counter() - t0
            return row
        sysd = data.get("system") if isinstance(data.get("system"), dict) else None
        system = None
        if sysd is not None and all(k in sysd for k in "ACQR"):
            system = _cached(
                _SYSTEMS,
                _section_key(data, ("system",)),
                lambda: System(sysd["A"], sysd["C"], sysd["Q"], sysd["R"]),
            )
        problem = to_problem(data, system=system)
        model = _cached(
            _MODELS,
            _section_key(data, ("system", "channel", "power", "model")),
            problem.model,
        )
        with warnings.catch_warnings():  # each warning is also a note of the result
            warnings.simplefilter("ignore", TruncationWarning)
            res = problem.solve(method, model=model)
        row |= result_row(res)
        if res.status == "infeasible":
            row |= {"error_class": "InfeasibleError", "error_message": res.message}
    except InfeasibleError as exc:
        row |= {
            "status": "infeasible",
            "error_class": type(exc).__name__,
            "error_message": str(exc),
        }
    except Exception as exc:  # noqa: BLE001 - recorded in the row: one point never stops a sweep
        row |= {"status": "error", "error_class": type(exc).__name__, "error_message": str(exc)}
    row["solve_time_s"] = time.perf_counter() - t0
    return row


# ---------------------------------------------------------------- the sweep
def _base(problem_or_path, overrides) -> tuple[dict, str, tuple[str, ...]]:
    """The base formulation, the folder of its file and its model's metric names."""
    folder = "."
    if isinstance(problem_or_path, Problem):
        data = to_formulation(problem_or_path)
    elif isinstance(problem_or_path, dict):
        data = problem_or_path
    else:
        data = read(problem_or_path)
        folder = str(Path(problem_or_path).resolve().parent)
    data = apply_overrides(data, overrides if isinstance(overrides, str) else list(overrides))
    if is_builder(data):  # the base problem itself must be valid
        return data, folder, tuple(to_user_formulation(data, folder).model.metrics)
    to_problem(data)
    return data, folder, METRICS


def _check_keys(base: dict, point: dict, folder: str) -> None:
    """A swept key must be a formulation key: an unknown one is an error of the whole
    sweep, found before any point runs (a bad value is one failed point)."""
    for key, value in point.items():
        try:
            data = apply_values(base, {key: value})
            if is_builder(base):
                check_sweep_key(base, key)
                to_user_formulation(data, folder)
            else:
                to_problem(data)
        except UnknownKeyError as exc:
            raise InputError(f"--grid {key}: {exc}") from None
        except InputError:  # a bad value: that point fails, the sweep goes on
            pass


def sweep(
    problem_or_path,
    grid: dict,
    *,
    zip_axes: bool = False,
    out: str | None = None,
    client=None,
    workers: int | None = None,
    scheduler: str | None = None,
    method: str | None = None,
    overrides=(),
    progress: bool = False,
    retry_failed: bool = False,
):
    """Solve ``problem_or_path`` at every point of ``grid`` (module docstring).

    Parameters
    ----------
    problem_or_path : Problem, formulation path or parsed formulation dict
    grid : dict
        Formulation key -> values (a list, or the ``start:stop:count`` / TOML text).
    zip_axes : bool
        Pair the axes instead of taking their product.
    out : str, optional
        ``.csv`` or ``.parquet`` file written as points finish; a rerun resumes it.
    client, workers, scheduler :
        Where the points run (:mod:`secopt.apps.executor`): an existing Dask ``Client``,
        a local cluster of ``workers`` processes (1: in this process), or a scheduler
        address. Default: a local cluster with one worker per core.
    retry_failed : bool
        Solve again the points recorded as failed in ``out``.

    Returns
    -------
    pandas.DataFrame
        One row per point, in grid order; ``attrs`` holds ``computed``, ``skipped``,
        ``failed`` and ``wall_time_s``.

    Examples
    --------
    >>> df = sweep("formulations/paper-infinite-information-known.toml",
    ...            {"objective.minimize.information": [0.3, 0.5]}, workers=1)  # doctest: +SKIP
    >>> df[["objective.minimize.information", "status", "objective"]]  # doctest: +SKIP
    """
    t0 = time.perf_counter()
    pd = pandas_module()
    base, folder, metrics = _base(problem_or_path, overrides)
    points = grid_points(grid, zip_axes)
    _check_keys(base, points[0], folder)
    store = SweepTable(out, list(points[0]), metrics)
    failed_status = {"error", "infeasible"}
    todo = [
        p
        for p in points
        if point_key(p) not in store.rows
        or (retry_failed and store.rows[point_key(p)].get("status") in failed_status)
    ]
    computed = failed = 0
    bar = _bar(progress, len(todo))
    try:
        if todo:
            with make_executor(workers=workers, scheduler=scheduler, client=client) as ex:
                for _, row in ex.as_completed(
                    solve_point, todo, base=base, method=method, folder=folder
                ):
                    store.add(row)
                    computed += 1
                    failed += row.get("status") in failed_status
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(failed=failed)
    except KeyboardInterrupt:
        store.close([point_key(p) for p in points])
        raise SweepInterrupted(
            f"interrupted: {computed} of {len(todo)} points computed"
            + (f" and written to {out}; rerun the same command to resume" if out else "")
        ) from None
    finally:
        if bar is not None:
            bar.close()
    store.close([point_key(p) for p in points])
    rows = [store.rows[point_key(p)] for p in points]
    frame = pd.DataFrame(rows).reindex(columns=store.columns)
    frame.attrs.update(
        computed=computed,
        skipped=len(points) - len(todo),
        failed=int(sum(r.get("status") in failed_status for r in rows)),
        wall_time_s=time.perf_counter() - t0,
    )
    return frame


def _bar(progress: bool, total: int):
    if not progress or not total:
        return None
    from tqdm import tqdm  # a dependency; loaded only for a bar

    return tqdm(total=total, unit="point", desc="sweep", file=sys.stderr, leave=False)


def summary(frame, out: str | None) -> dict:
    """The ``--json`` summary of a finished sweep."""
    counts = frame["status"].value_counts().to_dict()
    return {
        "points": int(len(frame)),
        "computed": int(frame.attrs.get("computed", 0)),
        "skipped": int(frame.attrs.get("skipped", 0)),
        "failed": int(frame.attrs.get("failed", 0)),
        "statuses": {str(k): int(v) for k, v in counts.items()},
        "out": out,
        "wall_time_s": float(frame.attrs.get("wall_time_s", math.nan)),
    }


# ---------------------------------------------------------------- the command
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _axes(texts) -> dict:
    from secopt.io.sweep_table import parse_axis

    axes: dict = {}
    for text in texts:
        key, values = parse_axis(text)
        if key in axes:
            raise InputError(f"--grid {key} is given twice")
        axes[key] = values
    return axes


def _check_plot(args, axes, metric_names) -> None:
    """The ``--plot`` options, checked before any point is solved."""
    if args.plot is None:
        if args.x or args.y or args.z:
            raise InputError("--x, --y and --z go with --plot PATH")
        return
    outputs.output_path(args.plot, "--plot", PLOT_SUFFIXES)
    for name, key in (("--x", args.x), ("--y", args.y)):
        if (key is not None or name == "--x") and key not in axes:
            raise InputError(f"{name} must be a --grid key ({', '.join(axes)}), found {key!r}")
    metrics = ["objective", "truncated_objective", *metric_names]
    if args.z not in metrics:
        raise InputError(f"--z must be one of {', '.join(metrics)}, found {args.z!r}")


def run(args) -> int:
    """``secopt sweep`` (docs/output.md, "Sweeps"); returns the exit code."""
    axes = _axes(args.grid)
    if args.plot is not None:
        _check_plot(args, axes, _base(args.file, args.overrides)[2])
    else:
        _check_plot(args, axes, ())
    frame = sweep(
        args.file,
        axes,
        zip_axes=args.zip,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        method=args.method,
        overrides=args.overrides,
        progress=sys.stderr.isatty(),
        retry_failed=args.retry_failed,
    )
    if args.plot:
        from secopt.io.plots import plot_sweep

        plot_sweep(frame, args.plot, args.x, args.z, args.y, title=Path(args.file).stem)
    failed = frame.attrs["failed"]
    if failed:
        sys.stderr.write(
            f"secopt: warning: {failed} of {len(frame)} points failed or are infeasible "
            "(their error_class and error_message columns say why)\n"
        )
    if args.json:
        out = summary(frame, args.out)
        if args.out is None:
            out["rows"] = json.loads(frame.to_json(orient="records"))
        print_json(out)
    elif args.out is None:
        frame.to_csv(sys.stdout, index=False)
    else:
        a = frame.attrs
        print(
            f"wrote {args.out}: {len(frame)} points ({a['computed']} computed, "
            f"{a['skipped']} already there, {failed} failed) in {a['wall_time_s']:.1f} s"
        )
    return 0
