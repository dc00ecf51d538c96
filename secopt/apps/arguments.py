"""The argument parser of the ``secopt`` command line (:mod:`secopt.apps.cli` runs it).

It imports nothing heavy: ``secopt --help`` and argument errors answer at once; the
``--method`` choices come from the solver registry only when argparse checks or lists them.
"""

from __future__ import annotations

import argparse
import sys

from secopt import __version__
from secopt.plant.metrics import METRICS

__all__ = ["parser"]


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


def _add_set(parser) -> None:
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key, e.g. model.truncation=40 (repeatable)",
    )


_METHOD_HELP = "override solve.method: %(choices)s"


class _MethodNames:
    """Every method name of the method table (:mod:`secopt.solvers.table`), for
    ``--method``'s choices; read when argparse first checks or lists them. The solve
    checks the name against the file's criterion and names that criterion's methods."""

    def __iter__(self):
        from secopt.solvers.table import all_method_names

        return iter(all_method_names())

    def __contains__(self, name) -> bool:
        return name in list(self)


def parser() -> argparse.ArgumentParser:
    """The ``secopt`` parser: one subcommand per task (README "Command line")."""
    p = _Parser(
        prog="secopt",
        description="Secure transmission schedules for remote state estimation.",
        epilog="metrics: " + ", ".join(METRICS) + ". exit codes: 0 success; 2 bad input "
        "(one line naming the key); 3 infeasible constraints; 4 solver failure or failed "
        "cross-check; 130 interrupted; 141 stdout closed early. Formulation keys: "
        "docs/formulations.md; output: docs/output.md.",
    )
    p.add_argument("--version", action="version", version=f"secopt {__version__}")
    p.add_argument(
        "--traceback",
        action="store_true",
        help="when a builder file or function fails, print its full traceback (also "
        "SECOPT_DEBUG=1)",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("solve", help="solve a formulation file")
    s.add_argument("file", help="formulation TOML file")
    _add_set(s)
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
    _add_set(e)
    m = sub.add_parser("simulate", help="Monte Carlo simulation of a schedule")
    m.add_argument("file")
    m.add_argument("--policy", required=True, help="threshold:T or optimal (solve the file first)")
    m.add_argument("--steps", type=int, required=True)
    m.add_argument("--runs", type=int, default=1)
    m.add_argument("--seed", type=int, required=True)
    m.add_argument(
        "--force",
        action="store_true",
        help="run even when the pilot estimates more than an hour (secopt.apps.policies."
        "MAX_SIMULATE_SECONDS)",
    )
    m.add_argument("--mode", choices=["counters", "full"], default="counters")
    m.add_argument("--batches", type=int, default=20)
    m.add_argument("--json", action="store_true")
    _add_set(m)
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
    h.add_argument(
        "--whole-grid",
        action="store_true",
        help="infinite horizon: draw every (n, n_e) to N, not only the states the chain visits",
    )
    _add_set(h)
    f = sub.add_parser("frontier", help="exact trade-off boundary between two metrics")
    f.add_argument("file", help="formulation TOML file (its system, channel and truncation)")
    f.add_argument("--x", required=True, help="metric on the x axis (minimised)")
    f.add_argument(
        "--y", required=True, help="metric on the y axis (minimised; eavesdropper_error maximised)"
    )
    f.add_argument("--points", type=int, default=50, help="points along the boundary (default 50)")
    f.add_argument("--out", help="write PATH.csv, or PATH.png (plot; needs secopt[plot])")
    f.add_argument("--x-max", type=float, help="right end of the boundary (default 10 x min)")
    _add_set(f)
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
    _add_set(w)
    w.add_argument("--plot", metavar="PATH", help="heat map (--x, --y) or lines (--x) of --z")
    w.add_argument("--x", help="swept key on the plot's x axis")
    w.add_argument("--y", help="swept key on the heat map's y axis")
    w.add_argument("--z", help="result column plotted: objective or a metric")
    w.add_argument(
        "--retry-failed", action="store_true", help="solve again the points recorded as failed"
    )
    _add_executor(w, "default: one per core")
    return p
