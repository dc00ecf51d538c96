"""``secopt sweep`` and distributed runs on a real ``dask.distributed`` cluster.

One LocalCluster of two worker processes serves the module (started once, ~1-2 s). The
references are independent of the sweep: the exhaustive policy search of tests/helpers.py
built from the swept parameters, and the same computation in this process.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from secopt import Channel, System
from secopt.analysis.frontier import frontier
from secopt.analysis.simulate import simulate
from secopt.apps import sweep as sweep_module
from secopt.apps.cli import main
from secopt.apps.executor import DaskExecutor
from secopt.apps.sweep import solve_point, sweep
from secopt.base.executor import SERIAL
from secopt.io.formulation import load
from tests.conftest import PAPER as PAPER_SYSTEM
from tests.helpers import brute_force_known

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "formulations" / "paper-infinite-information-known.toml"
BUDGET = ROOT / "formulations" / "design-min-information-error-budget.toml"


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_rows_match_an_exhaustive_search(client):
    """Each row's truncated objective is the best of the 2^9 deterministic policies at N = 2
    for that point's (lambda_e, beta), searched independently of secopt."""
    grid = {"channel.eavesdrop": [0.3, 0.8], "objective.minimize.information": [0.2, 0.7]}
    frame = sweep(PAPER, grid, client=client, overrides=["model.truncation=2"], method="lp")
    assert list(frame["status"]) == ["optimal"] * 4
    system = System(**PAPER_SYSTEM)
    for row in frame.to_dict("records"):
        beta = row["objective.minimize.information"]
        weights = {"estimation_error": 0.7, "information": beta}
        best = brute_force_known(system, 0.6, row["channel.eavesdrop"], 2, weights)
        assert row["truncated_objective"] == pytest.approx(best, rel=1e-9)
    assert frame.attrs["computed"] == 4 and frame.attrs["failed"] == 0


def test_a_builder_file_sweeps_on_the_cluster(client):
    """examples/machine_replacement.toml over model.args.repair on two worker processes
    (the .py builder is loaded there from its path): each row equals HiGHS on the
    occupation LP of that point's model, built here."""
    from secopt import Objective
    from secopt.io.builder import to_user_formulation
    from secopt.io.formulation import apply_overrides, read
    from tests.helpers import highs_occupation_lp

    file = ROOT / "examples" / "machine_replacement.toml"
    frame = sweep(str(file), {"model.args.repair": [4.0, 8.0]}, client=client)
    assert list(frame["status"]) == ["optimal", "optimal"]
    for row in frame.to_dict("records"):
        data = apply_overrides(read(file), [f"model.args.repair={row['model.args.repair']}"])
        model = to_user_formulation(data, file.parent).model
        ref = highs_occupation_lp(model, Objective({"cost": 1.0}), [("downtime", "<=", 0.1)])
        assert row["objective"] == pytest.approx(ref, rel=1e-9)


def test_rows_equal_the_same_solve_here(client):
    """A constrained point on the cluster equals Problem.solve in this process, metric by
    metric, and its row names the randomized state and the thresholds."""
    frame = sweep(BUDGET, {"constraint.0.at_most": [5.0, 7.0]}, client=client)
    for row in frame.to_dict("records"):
        here = load(BUDGET, [f"constraint.0.at_most={row['constraint.0.at_most']}"]).solve()
        assert row["status"] == here.status
        assert row["objective"] == here.objective
        for metric, value in here.metrics.items():
            assert row[metric] == value
            assert row[f"{metric}_status"] == here.metric_status[metric]
        assert row["boundary_mass"] == here.boundary_mass
        assert bool(row["randomized"]) == (here.basis is not None and len(here.basis.randomized))
        assert row["thresholds"]


def test_failing_points_are_recorded_and_never_stop_the_sweep(client):
    frame = sweep(PAPER, {"channel.reception": [0.6, 1.5, 0.9]}, client=client)
    by = {r["channel.reception"]: r for r in frame.to_dict("records")}
    assert by[0.6]["status"] == by[0.9]["status"] == "optimal"
    assert by[1.5]["status"] == "error"
    assert by[1.5]["error_class"] == "InputError"
    assert "reception" in by[1.5]["error_message"]
    budget = sweep(BUDGET, {"constraint.0.at_most": [0.5]}, workers=1)
    assert budget["status"][0] == "infeasible"
    assert budget["error_class"][0] == "InfeasibleError"
    assert budget.attrs["failed"] == 1


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_rerun_computes_only_the_missing_points(tmp_path, suffix):
    out = str(tmp_path / f"sweep{suffix}")
    first = sweep(PAPER, {"channel.eavesdrop": [0.3, 0.5]}, out=out, workers=1)
    again = sweep(PAPER, {"channel.eavesdrop": [0.3, 0.5, 0.7]}, out=out, workers=1)
    assert (again.attrs["computed"], again.attrs["skipped"]) == (1, 2)
    assert list(again["objective"][:2]) == list(first["objective"])
    alone = sweep(PAPER, {"channel.eavesdrop": [0.7]}, workers=1)
    assert again["objective"][2] == alone["objective"][0]
    assert sweep(PAPER, {"channel.eavesdrop": [0.5]}, out=out, workers=1).attrs["computed"] == 0


def test_retry_failed(tmp_path):
    out = str(tmp_path / "s.csv")
    sweep(PAPER, {"channel.reception": [1.5]}, out=out, workers=1)
    assert sweep(PAPER, {"channel.reception": [1.5]}, out=out, workers=1).attrs["computed"] == 0
    retried = sweep(PAPER, {"channel.reception": [1.5]}, out=out, workers=1, retry_failed=True)
    assert retried.attrs["computed"] == 1


def test_models_are_reused_when_only_the_objective_changes():
    from secopt.apps.sweep import _base

    data = _base(PAPER, ["model.truncation=8"])[0]
    sweep_module._MODELS.clear()
    sweep_module._SYSTEMS.clear()
    for beta in (0.2, 0.4, 0.6):
        row = solve_point({"objective.minimize.information": beta}, base=data)
        assert row["status"] == "optimal"
    assert len(sweep_module._MODELS) == 1 and len(sweep_module._SYSTEMS) == 1
    solve_point({"model.truncation": 9}, base=data)
    assert len(sweep_module._MODELS) == 2


@pytest.mark.parametrize("runs", [40, 100])  # event by event (<= FEW_RUNS), and stepped
@pytest.mark.filterwarnings("ignore::secopt.analysis.simulate.HeavyTailWarning")  # expected
def test_monte_carlo_is_the_same_on_any_number_of_workers(client, runs):
    system = System(**PAPER_SYSTEM)
    kwargs = dict(steps=2000, runs=runs, seed=7, batches=20)
    here = simulate(system, Channel(0.6, 0.7), 2, **kwargs)
    with DaskExecutor(client=client) as ex:
        there = simulate(system, Channel(0.6, 0.7), 2, executor=ex, **kwargs)
    assert here.mean == there.mean
    assert here.half_width == there.half_width


def test_frontier_beta_sweep_on_the_cluster_equals_here(client):
    model = load(PAPER, ["model.truncation=8"]).model()
    args = dict(points=10, betas=[0.1, 0.5, 0.9])
    here = frontier(model, "estimation_error", "information", executor=SERIAL, **args)
    with DaskExecutor(client=client) as ex:
        there = frontier(model, "estimation_error", "information", executor=ex, **args)
    assert there.sweep == here.sweep
    assert np.array_equal(there.vertices, here.vertices)


def _cli(*args):
    p = subprocess.run(
        [sys.executable, "-m", "secopt.apps.cli", *map(str, args)], capture_output=True, text=True
    )
    return p.returncode, p.stdout, p.stderr


def test_cli_on_a_running_scheduler(client, tmp_path):
    """--scheduler connects to the test's cluster (it never starts one of its own)."""
    out = tmp_path / "s.csv"
    png = tmp_path / "s.png"
    code, stdout, err = _cli(
        "sweep", PAPER, "--grid", "channel.eavesdrop=0.3:0.7:3", "--grid",
        "objective.minimize.information=[0.2, 0.5]", "--scheduler", client.scheduler.address,
        "--out", out, "--plot", png, "--x", "channel.eavesdrop", "--y",
        "objective.minimize.information", "--z", "information", "--json",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["points"] == summary["computed"] == 6 and summary["failed"] == 0
    assert png.stat().st_size > 0
    import pandas

    rows = pandas.read_csv(out)
    assert len(rows) == 6 and set(rows["status"]) == {"optimal"}
    assert list(rows["channel.eavesdrop"]) == [0.3, 0.3, 0.5, 0.5, 0.7, 0.7]  # grid order
    code, stdout, err = _cli(
        "simulate", PAPER, "--policy", "threshold:2", "--steps", "2000", "--runs", "40",
        "--seed", "3", "--json", "--scheduler", client.scheduler.address,
    )  # fmt: skip
    assert code == 0, err
    code1, stdout1, _ = _cli(
        "simulate", PAPER, "--policy", "threshold:2", "--steps", "2000", "--runs", "40",
        "--seed", "3", "--json", "--workers", "1",
    )  # fmt: skip
    assert json.loads(stdout)["mean"] == json.loads(stdout1)["mean"]


def test_cli_csv_on_stdout(capsys):
    assert main(["sweep", str(PAPER), "--grid", "channel.eavesdrop=[0.4]", "--workers", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("channel.eavesdrop,point,status,objective")
    assert len(lines) == 2


@pytest.mark.parametrize(
    "extra, named",
    [
        (["--grid", "channel.eavesdrop"], "--grid must be KEY=VALUES"),
        (["--grid", "a=1:2:3", "--grid", "a=[1]"], "given twice"),
        (["--grid", "channel.eavesdrop=[0.4]", "--plot", "p.gif", "--x", "x", "--z", "information"], "--plot must end"),
        (["--grid", "channel.eavesdrop=[0.4]", "--plot", "p.png", "--z", "information"], "--x must be a --grid key"),
        (["--grid", "channel.eavesdrop=[0.4]", "--plot", "p.png", "--x", "channel.eavesdrop", "--z", "bogus"], "--z must be one of"),
        (["--grid", "channel.eavesdrop=[0.4]", "--x", "channel.eavesdrop"], "go with --plot"),
        (["--grid", "channel.eavesdrop=[0.4]", "--out", "/nonexistent/s.csv"], "does not exist"),
        (["--grid", "channel.eavesdrop=[0.4]", "--workers", "0"], "workers"),
        (["--grid", "channel.eavesdrop=[0.4]", "--set", "model.truncation=-3"], "model.truncation"),
        (["--grid", "x=[1]", "--zip", "--grid", "y=[1, 2]"], "same length"),
    ],
)  # fmt: skip
def test_cli_bad_sweeps_are_one_line_exit_2(extra, named, capsys):
    assert main(["sweep", str(PAPER), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err, err


def test_ctrl_c_keeps_what_finished(tmp_path, monkeypatch):
    """A KeyboardInterrupt at the second point: the first is in the file, the error says
    so (exit 130 through the CLI), and the rerun computes only the rest."""
    out = str(tmp_path / "s.csv")
    real = sweep_module.solve_point
    calls = []

    def interrupted(point, **kw):
        calls.append(point)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(point, **kw)

    monkeypatch.setattr(sweep_module, "solve_point", interrupted)
    with pytest.raises(sweep_module.SweepInterrupted, match="1 of 3 points computed"):
        sweep(PAPER, {"channel.eavesdrop": [0.3, 0.5, 0.7]}, out=out, workers=1)
    monkeypatch.setattr(sweep_module, "solve_point", real)
    assert sweep_module.SweepInterrupted.exit_code == 130
    again = sweep(PAPER, {"channel.eavesdrop": [0.3, 0.5, 0.7]}, out=out, workers=1)
    assert (again.attrs["computed"], again.attrs["skipped"]) == (2, 1)


def test_progress_bar_counts_points_and_failures(capsys):
    sweep(PAPER, {"channel.reception": [0.6, 1.5]}, workers=1, progress=True)
    err = capsys.readouterr().err
    assert "2/2" in err and "failed=1" in err


def test_missing_optional_dependencies_say_how_to_install(monkeypatch):
    """With dask or pandas not importable, the error names the extra to install."""
    from secopt.apps.executor import DaskExecutor
    from secopt.base.errors import InputError
    from secopt.io import sweep_table

    monkeypatch.setitem(sys.modules, "distributed", None)  # import raises ImportError
    with pytest.raises(InputError, match=r"pip install 'secopt\[sweep\]'"):
        DaskExecutor(workers=2).__enter__()
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(InputError, match=r"pandas and pyarrow: pip install 'secopt\[sweep\]'"):
        sweep_table.pandas_module()


def _die(_):
    import os

    os._exit(1)  # the worker process dies, as one out of memory would


def test_a_worker_lost_mid_run_is_one_cluster_error():
    """A task that kills its worker: Dask gives up (allowed-failures 0 here) and the
    executor raises one ClusterError (exit code 4), not Dask's traceback."""
    import dask

    from secopt.base.errors import ClusterError

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with pytest.raises(ClusterError, match="lost a worker") as info:
            with DaskExecutor(workers=1) as ex:
                ex.map(_die, [1])
    assert info.value.exit_code == 4 and "\n" not in str(info.value)


@pytest.mark.parametrize("layout", ["unguarded", "guarded", "function-under-guard"])
def test_a_sweep_from_a_plain_script(tmp_path, layout):
    """Each local worker process imports the calling script (multiprocessing's spawn): a
    script without the main guard is refused in the parent, before any worker starts (no
    worker's own stop line, no recursion, no restart loop), with one line of advice; a
    call under the guard, directly or through a function defined at the top, gets its
    rows."""
    import subprocess
    import sys

    call = (
        f"df = secopt.sweep({str(PAPER)!r}, {{'objective.minimize.information': [0.3, 0.5]}},"
        " workers=2, overrides=['model.truncation=2'])\n"
        "print(list(df['status']))\n"
    )
    indented = "".join("    " + line + "\n" for line in call.splitlines())
    body = (
        "import secopt\n"
        + {
            "unguarded": call,
            "guarded": "if __name__ == '__main__':\n" + indented,
            "function-under-guard": "def main():\n" + indented + "\n\nif '__main__' == __name__:\n"
            "    main()\n",
        }[layout]
    )
    script = tmp_path / "run.py"
    script.write_text(body)
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=240, cwd=tmp_path
    )
    if layout == "unguarded":
        assert done.returncode != 0
        assert "must run under 'if __name__ == \"__main__\":'" in done.stderr
        assert "ClusterError" in done.stderr and "RecursionError" not in done.stderr
        assert "secopt: error:" not in done.stderr  # no worker was started
    else:
        assert done.returncode == 0 and "['optimal', 'optimal']" in done.stdout, done.stderr
