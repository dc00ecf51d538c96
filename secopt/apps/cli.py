"""``secopt`` command line (docs/output.md).

Exit codes: 0 success; 2 bad input (one line on stderr naming the key or argument);
3 infeasible constraints; 4 solver failure or failed cross-check.

The parser imports nothing heavy: each command imports its models and solvers when it
runs, so ``secopt --help`` and argument errors answer at once.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from secopt import __version__
from secopt.base import validate
from secopt.base.errors import InfeasibleError, InputError, SecoptError
from secopt.plant.metrics import METRICS

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints usage + message)
        sys.stderr.write(f"secopt: error: {message}\n")
        raise SystemExit(2)


def _add_executor(parser, default: str) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int,
        help=f"worker processes of a local Dask cluster; 1 runs in this process ({default})",
    )
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (e.g. tcp://host:8786); "
        "its workers need secopt installed",
    )


def _executor(args):
    from secopt.apps.executor import executor

    if args.workers is None and args.scheduler is None:
        from secopt.base.executor import SERIAL

        return SERIAL
    return executor(workers=args.workers, scheduler=args.scheduler)


_METHOD_HELP = "override solve.method: %(choices)s"


class _MethodNames:
    """The names of :data:`secopt.solvers.registry.METHODS`, for ``--method``'s choices;
    imported when argparse first checks or lists them (the registry imports every solver)."""

    def __iter__(self):
        from secopt.solvers.registry import METHODS

        return iter(list(METHODS))

    def __contains__(self, name) -> bool:
        return name in list(self)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="secopt",
        description="Secure transmission schedules for remote state estimation.",
        epilog="metrics: " + ", ".join(METRICS) + ". exit codes: 0 success; 2 bad input "
        "(one line naming the key); 3 infeasible constraints; 4 solver failure or failed "
        "cross-check; 130 interrupted; 141 stdout closed early. Formulation keys: "
        "docs/formulations.md; output: docs/output.md.",
    )
    p.add_argument("--version", action="version", version=f"secopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("solve", help="solve a formulation file")
    s.add_argument("file", help="formulation TOML file")
    s.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key, e.g. model.truncation=40 (repeatable)",
    )
    s.add_argument("--method", choices=_MethodNames(), metavar="METHOD", help=_METHOD_HELP)
    s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    s.add_argument("--stage", type=int, help="finite horizon: stage whose policy grid is printed")
    s.add_argument(
        "--compare-known",
        action="store_true",
        help="unknown eavesdropper: also solve the known pattern and report both",
    )
    e = sub.add_parser("evaluate", help="exact metrics of a threshold policy (no truncation)")
    e.add_argument("file")
    e.add_argument(
        "--policy",
        required=True,
        help="threshold:T (transmit iff n >= T; T = 0 always); on a Markov channel "
        "threshold:T1,T2,... gives one T per channel state",
    )
    e.add_argument(
        "--levels",
        help="power levels: the level used in each channel state, e.g. 2,1 (default: the "
        "level with the best reception in each state)",
    )
    e.add_argument("--json", action="store_true")
    e.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    m = sub.add_parser("simulate", help="Monte Carlo simulation of a schedule")
    m.add_argument("file")
    m.add_argument("--policy", required=True, help="threshold:T or optimal (solve the file first)")
    m.add_argument("--steps", type=int, required=True)
    m.add_argument("--runs", type=int, default=1)
    m.add_argument("--seed", type=int, required=True)
    m.add_argument("--mode", choices=["counters", "full"], default="counters")
    m.add_argument("--batches", type=int, default=20)
    m.add_argument("--json", action="store_true")
    m.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    _add_executor(m, "default: 1")
    r = sub.add_parser("reproduce", help="regenerate the paper's numerical section")
    r.add_argument("--out", default="reproduce-out", help="output folder (default reproduce-out)")
    r.add_argument("--mc-steps", type=int, default=1_000_000, help="Monte Carlo steps per run")
    r.add_argument("--mc-seeds", type=int, default=8, help="Monte Carlo runs (seeds) per table row")
    _add_executor(r, "default: 1")
    h = sub.add_parser("heatmap", help="PNG of the optimal decisions over (n, n_e) at one stage")
    h.add_argument("file")
    h.add_argument("--stage", type=int, help="stage k of a finite horizon (default: the last, K)")
    h.add_argument("--out", required=True, help="PATH.png")
    h.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    f = sub.add_parser("frontier", help="exact trade-off boundary between two metrics")
    f.add_argument("file", help="formulation TOML file (its system, channel and truncation)")
    f.add_argument("--x", required=True, help="metric on the x axis (minimised)")
    f.add_argument(
        "--y", required=True, help="metric on the y axis (minimised; eavesdropper_error maximised)"
    )
    f.add_argument("--points", type=int, default=50, help="points along the boundary (default 50)")
    f.add_argument("--out", help="write PATH.csv, or PATH.png (plot; needs secopt[plot])")
    f.add_argument("--x-max", type=float, help="right end of the boundary (default 10 x min)")
    f.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    _add_executor(f, "default: 1")
    w = sub.add_parser("sweep", help="solve a formulation over a grid of its keys (Dask)")
    w.add_argument("file", help="formulation TOML file")
    w.add_argument(
        "--grid",
        action="append",
        required=True,
        metavar="KEY=VALUES",
        help="an axis: a formulation key and start:stop:count or a TOML array (repeatable)",
    )
    w.add_argument("--zip", action="store_true", help="pair the axes instead of their product")
    w.add_argument("--out", help="PATH.csv or PATH.parquet, written as points finish; resumable")
    w.add_argument("--method", choices=_MethodNames(), metavar="METHOD", help=_METHOD_HELP)
    w.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    w.add_argument("--plot", metavar="PATH", help="heat map (--x, --y) or lines (--x) of --z")
    w.add_argument("--x", help="swept key on the plot's x axis")
    w.add_argument("--y", help="swept key on the heat map's y axis")
    w.add_argument("--z", help="result column plotted: objective or a metric")
    w.add_argument(
        "--retry-failed", action="store_true", help="solve again the points recorded as failed"
    )
    _add_executor(w, "default: one per core")
    return p


def _frontier(args) -> int:
    from secopt.analysis.frontier import MAX_POINTS, frontier
    from secopt.io.builder import is_builder
    from secopt.io.formulation import apply_overrides, load, read
    from secopt.plant.metrics import check_metric

    if args.x == args.y:
        raise InputError(f"--x and --y must differ, found {args.x!r} for both")
    validate.integer(args.points, "--points", minimum=2, maximum=MAX_POINTS)
    if args.x_max is not None:
        validate.real(args.x_max, "--x-max", minimum=0.0, strict_min=True)
    if args.out:
        validate.output_path(args.out, "--out", (".csv", ".png", ".pdf", ".svg"))
    data = apply_overrides(read(args.file), args.overrides)
    if is_builder(data):
        from secopt.apps.user_models import frontier_inputs

        model, constraints, title = frontier_inputs(args, data)
    else:
        check_metric(args.x, "--x")
        check_metric(args.y, "--y")
        problem = load(args.file, args.overrides)
        if problem.horizon != "infinite":
            raise InputError(
                f"frontier applies to an infinite horizon, found model.horizon = {problem.horizon}"
            )
        model, constraints = problem.model(), problem.constraints
        title = f"{problem.name} (N={problem.truncation})"
    with _executor(args) as ex:
        fr = frontier(
            model,
            args.x,
            args.y,
            points=args.points,
            x_max=args.x_max,
            constraints=constraints,
            executor=ex,
            progress=sys.stderr.isatty(),
        )
    driven = fr.driven_by_truncation()
    if driven:
        worst = {fr.vertex_status(j) for j in driven}
        sys.stderr.write(
            f"secopt: warning: truncation: the frontier is the truncated model's (N = "
            f"{model.truncation}); at {len(driven)} of its {len(fr.vertices)} vertices the "
            f"policy's untruncated {fr.x_metric} or {fr.y_metric} is not the curve's "
            f"({', '.join(sorted(worst))}; see the CSV's status column); increase "
            "model.truncation\n"
        )
    out = args.out
    if out and not out.lower().endswith(".csv"):
        from secopt.io.plots import plot_frontier

        plot_frontier(fr, out, title=title)
        csv_path = str(Path(out).with_suffix(".csv"))
        with open(csv_path, "w", encoding="utf-8") as fh:
            fh.write(fr.to_csv())
        print(f"wrote {out} and {csv_path}: {len(fr.vertices)} vertices, {len(fr.points)} points")
    elif out:
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(fr.to_csv())
        print(f"wrote {out}: {len(fr.vertices)} vertices, {len(fr.points)} points")
    else:
        sys.stdout.write(fr.to_csv())
    return 0


def _heatmap(args) -> int:
    from secopt.io.formulation import load
    from secopt.io.plots import plot_stage

    problem = load(args.file, args.overrides)
    if problem.eavesdropper != "known":
        raise InputError("heatmap needs model.eavesdropper = 'known' (a grid over (n, n_e))")
    if problem.sends != "estimate":
        raise InputError(
            "heatmap needs model.sends = 'estimate' (the measurement case's policy is over "
            "covariance words, not (n, n_e))"
        )
    validate.output_path(args.out, "--out", (".png", ".pdf", ".svg"))
    if args.stage is not None and problem.horizon == "infinite":
        raise InputError("--stage applies to a finite horizon, found model.horizon = 'infinite'")
    if problem.horizon != "infinite":
        args.stage = problem.horizon if args.stage is None else args.stage
        if not 1 <= args.stage <= problem.horizon:
            raise InputError(f"--stage must be in 1..{problem.horizon}, found {args.stage}")
    with _working(problem, None):
        res = problem.solve()
    plot_stage(res, args.stage if problem.horizon != "infinite" else None, args.out)
    print(f"wrote {args.out}")
    return 0


def _working(problem, method):
    """An elapsed-time indicator on a terminal while ``problem`` solves (apps.progress),
    naming the method the registry will run."""
    from secopt.apps.progress import working
    from secopt.solvers.registry import method_name

    if not sys.stderr.isatty():
        return working("", False)
    infinite = problem.kind == "infinite"
    n = problem.state_count() if infinite else 0
    asked = method or problem.method
    what = method_name(problem.kind, problem.finite_horizon, bool(problem.constraints), asked, n)
    size = f", {n:,} states" if infinite else ""
    return working(f"secopt: solving ({what}{size})", True)


def _solve(args) -> int:
    from secopt.io.builder import is_builder
    from secopt.io.formulation import apply_overrides, load, read

    data = apply_overrides(read(args.file), args.overrides)
    if is_builder(data):
        from secopt.apps.user_models import solve_user

        return solve_user(args, data)
    problem = load(args.file, args.overrides)
    if args.stage is not None and problem.horizon == "infinite":
        raise InputError("--stage applies to a finite horizon, found model.horizon = 'infinite'")
    if args.stage is not None and not 1 <= args.stage <= problem.horizon:
        raise InputError(f"--stage must be in 1..{problem.horizon}, found {args.stage}")
    with warnings.catch_warnings(record=True) as caught, _working(problem, args.method):
        warnings.simplefilter("always")
        cmp = problem.compare_known(args.method) if args.compare_known else None
        res = cmp.unknown if cmp else problem.solve(args.method)
    for w in caught:
        if not any(str(w.message) in n for n in res.notes):
            sys.stderr.write(f"secopt: warning: {w.category.__name__}: {w.message}\n")
    if args.json:
        from secopt.io.contract import jsonable_float, print_json

        out = res.to_dict()
        if cmp:
            known = cmp.known.to_dict()
            out["known"] = {
                k: known[k]
                for k in ("status", "objective", "metrics", "metric_status", "truncated")
                if k in known
            }
            out["value_of_information"] = jsonable_float(cmp.value_of_information)
        print_json(out)
        return 0
    title = problem.name + (
        f" — {problem.description}"
        if problem.description and not args.overrides
        else f" (with --set {' '.join(args.overrides)})"
        if args.overrides
        else ""
    )
    options = {"stage": args.stage} if problem.horizon != "infinite" else {}
    print(res.summary(title=title, **options))
    if cmp:
        k = cmp.known
        print(
            f"known eavesdropper (benchmark): objective {k.objective:.12g}; truncated optima: "
            f"unknown - known = {cmp.value_of_information:.6g} (value of knowing P_e)"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``secopt`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings():  # every warning in one format, no source path
            warnings.showwarning = _show_warning
            return _dispatch(args)
    except BrokenPipeError:  # stdout closed early (| head): stop quietly
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``secopt: warning: <kind>: <message>`` on stderr, one line (docs/output.md)."""
    text = " ".join(str(message).split())
    sys.stderr.write(f"secopt: warning: {category.__name__}: {text}\n")


def _dispatch(args) -> int:
    try:
        if args.command == "solve":
            return _solve(args)
        if args.command == "frontier":
            return _frontier(args)
        if args.command == "heatmap":
            return _heatmap(args)
        if args.command == "evaluate":
            from secopt.apps.policies import evaluate

            return evaluate(args)
        if args.command == "simulate":
            from secopt.apps.policies import simulate

            with _executor(args) as ex:
                return simulate(args, executor=ex)
        if args.command == "sweep":
            from secopt.apps.sweep import run

            return run(args)
        if args.command == "reproduce":
            from secopt.apps.reproduce import reproduce

            for name, v, lo in (
                ("--mc-steps", args.mc_steps, 20),
                ("--mc-seeds", args.mc_seeds, 1),
            ):
                if v < lo:
                    raise InputError(f"{name} must be an integer >= {lo}, found {v}")
            if args.mc_steps % 20:
                raise InputError(f"--mc-steps must be a multiple of 20, found {args.mc_steps}")
            validate.output_path(args.out, "--out")
            with _executor(args) as ex:
                reproduce(
                    args.out,
                    mc_steps=args.mc_steps,
                    mc_seeds=args.mc_seeds,
                    executor=ex,
                    progress=sys.stderr.isatty(),
                )
            print(f"wrote {args.out}/report.md and the figures")
            return 0
    except InfeasibleError as exc:
        if getattr(args, "json", False):
            from secopt.io.contract import jsonable_float, print_json

            ranges = {
                m: [jsonable_float(lo), jsonable_float(hi)] for m, (lo, hi) in exc.ranges.items()
            }
            out = {"status": "infeasible", "message": str(exc), "ranges": ranges}
            out["conflict"] = getattr(exc, "conflict", None)
            out["least"] = jsonable_float(getattr(exc, "least", None))
            print_json(out, allow_nan=True)
        sys.stderr.write(f"secopt: infeasible: {exc}\n")
        return exc.exit_code
    except SecoptError as exc:
        kind = "error" if exc.exit_code == 2 else "failure"
        sys.stderr.write(f"secopt: {kind}: {exc}\n")
        return exc.exit_code
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
