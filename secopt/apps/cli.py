"""``secopt`` command line (docs/output.md).

Exit codes: 0 success; 2 bad input (one line on stderr naming the key or argument);
3 infeasible constraints; 4 solver failure or failed cross-check.

The parser imports nothing heavy: each command imports its models and solvers when it
runs, so ``secopt --help`` and argument errors answer at once.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

from secopt.apps.arguments import parser
from secopt.base import outputs, validate
from secopt.base.errors import InfeasibleError, InputError, SecoptError

__all__ = ["main"]


def _executor(args):
    from secopt.apps.executor import executor

    if args.workers is None and args.scheduler is None:
        from secopt.base.executor import SERIAL

        return SERIAL
    return executor(workers=args.workers, scheduler=args.scheduler)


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
        outputs.output_path(
            args.out, "--out", (".csv", ".png", ".pdf", ".svg"), companions=(".csv",)
        )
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
        from secopt.models.extension import estimation

        worst = {fr.vertex_status(j) for j in driven}
        sys.stderr.write(
            f"secopt: warning: truncation: the frontier is the truncated model's (N = "
            f"{estimation(model).truncation}); at {len(driven)} of its {len(fr.vertices)} vertices the "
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
    outputs.output_path(args.out, "--out", (".png", ".pdf", ".svg"))
    _check_stage(problem, args.stage)
    with _working(problem, None):
        res = problem.solve()
    stage = None if problem.horizon == "infinite" else args.stage or problem.horizon
    plot_stage(res, stage, args.out, whole_grid=args.whole_grid)
    print(f"wrote {args.out}")
    return 0


def _working(problem, method):
    """An elapsed-time indicator on a terminal while ``problem`` solves (apps.progress),
    naming the method the method table will run."""
    from secopt.apps.progress import working
    from secopt.solvers.table import planned_method

    if not sys.stderr.isatty():
        return working("", False)
    infinite = problem.kind == "infinite"
    n = problem.state_count() if infinite else 0
    asked = method or problem.method
    what = planned_method(  # the counter models prefer, and offer a coarsening for, the LP
        problem.criterion, bool(problem.constraints), asked, n, "lp", infinite
    )
    size = f", {n:,} states" if infinite else ""
    return working(f"secopt: solving ({what}{size})", True)


def _check_stage(problem, stage: int | None) -> None:
    """``--stage`` names a stage 1..K of a finite horizon."""
    if stage is not None and problem.horizon == "infinite":
        raise InputError("--stage applies to a finite horizon, found model.horizon = 'infinite'")
    if stage is not None and not 1 <= stage <= problem.horizon:
        raise InputError(f"--stage must be in 1..{problem.horizon}, found {stage}")


def _solve(args) -> int:
    from secopt.io.builder import is_builder
    from secopt.io.formulation import apply_overrides, load, read

    data = apply_overrides(read(args.file), args.overrides)
    if is_builder(data):
        from secopt.apps.user_models import solve_user

        return solve_user(args, data)
    problem = load(args.file, args.overrides)
    _check_stage(problem, args.stage)
    with warnings.catch_warnings(record=True) as caught, _working(problem, args.method):
        warnings.simplefilter("always")
        cmp = problem.compare_known(args.method) if args.compare_known else None
        res = cmp.unknown if cmp else problem.solve(args.method)
    for w in caught:
        if not any(str(w.message) in n for n in res.notes):
            sys.stderr.write(f"secopt: warning: {w.category.__name__}: {w.message}\n")
    if res.status == "infeasible":
        from secopt.apps.outcome import infeasible_exit

        return infeasible_exit(res, args.json)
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
            out["comparison_notes"] = list(cmp.notes)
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
        print("".join(f"note: {n}\n" for n in cmp.notes), end="")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``secopt`` console script; returns the exit code."""
    args = parser().parse_args(argv)
    try:
        with warnings.catch_warnings():  # every warning in one format, no source path
            warnings.showwarning = _show_warning
            return _dispatch(args)
    except BrokenPipeError:  # stdout closed early (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:  # Ctrl-C: one line, the shell's code (docs/output.md)
        sys.stderr.write("\nsecopt: interrupted\n")
        return 130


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
            from secopt.analysis.simulate import check_budget

            check_budget(args.mc_seeds, args.mc_steps, 20, ("--mc-seeds", "--mc-steps"))
            outputs.output_path(args.out, "--out", folder=True)
            with _executor(args) as ex:
                reproduce(
                    args.out,
                    mc_steps=args.mc_steps,
                    mc_seeds=args.mc_seeds,
                    executor=ex,
                    progress=sys.stderr.isatty(),
                    quiet=not sys.stderr.isatty(),  # no progress lines in a log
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
        user_traceback = getattr(exc, "user_traceback", "")
        if user_traceback and (args.traceback or os.environ.get("SECOPT_DEBUG") == "1"):
            sys.stderr.write(user_traceback)
        return exc.exit_code
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
