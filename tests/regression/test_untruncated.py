"""Issue cases: printed metrics are the untruncated values of the returned policy, or say so."""

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from secopt import TruncationWarning, evaluate_threshold, load
from tests.helpers import FORMULATIONS

PAPER = FORMULATIONS / "paper-infinite-information-known.toml"
README_EXAMPLE = ["objective.minimize.estimation_error=0.05", "objective.minimize.information=0.95"]


@pytest.mark.parametrize("N", [40, 100])
def test_readme_example_marks_the_infinite_eavesdropper_error(N):
    """The optimum transmits iff n >= 1 on visited states, whose exact E[tr P_e] is
    672.4292856 (closed form); but at the boundary column n_e = N it waits at n = 0, 1, so
    its extension beyond N waits there for every larger n_e, and its E[tr P_e] is infinite.
    The truncated values (41.7 at N = 40, 93.8 at N = 100) are labelled as such."""
    p = load(PAPER, README_EXAMPLE + [f"model.truncation={N}"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve()
    exact = evaluate_threshold(p.system, p.channel, 1).metrics
    assert exact["eavesdropper_error"] == pytest.approx(672.4292856, abs=1e-7)
    grid = r.grid()
    assert np.all(grid[1:, : N - 1][:, :10] == 1) and grid[1, N] == 0
    assert r.metrics["eavesdropper_error"] == math.inf
    assert r.metric_status["eavesdropper_error"] == "inf"
    assert "rho(T)" in r.metric_reasons["eavesdropper_error"]
    assert 0 < r.truncated.metrics["eavesdropper_error"] < 1e3
    text = r.summary()
    assert "eavesdropper_error   inf   [inf:" in text and f"truncated model N={N}:" in text
    assert r.metrics["estimation_error"] == pytest.approx(exact["estimation_error"], rel=1e-8)


def test_design_file_reports_the_same_untruncated_values_at_40_and_100():
    """E[tr P] <= 6, minimise E[I_e]: eavesdropper_error is inf at both truncations (its
    truncated value grew 3186 -> 5.7e7); at N = 40 the budget holds on the truncated model
    but not untruncated (a note says so), at N = 100 it holds to 1e-12."""
    path = FORMULATIONS / "design-min-information-error-budget.toml"
    r40 = load(path, ["model.truncation=40"]).solve()
    r100 = load(path, ["model.truncation=100"]).solve()
    for r in (r40, r100):
        assert (
            r.metrics["eavesdropper_error"] == math.inf
            and r.metric_status["eavesdropper_error"] == "inf"
        )
    assert r40.metrics["estimation_error"] > 6.0 + 1e-7
    assert any(
        "holds on the truncated model" in n and "not by the untruncated" in n for n in r40.notes
    )
    assert r100.metrics["estimation_error"] == pytest.approx(6.0, abs=1e-12)
    assert r40.objective == pytest.approx(r100.objective, rel=1e-6)


@pytest.mark.parametrize("N", [10, 20])
def test_rewarding_the_estimation_error_is_unbounded(N):
    """minimize = {estimation_error = -1}: never transmitting makes E[tr P] infinite (A is
    unstable) with nothing penalised; the truncated optimum (-529 at N = 10) is an artefact."""
    r = load(PAPER, ["objective.minimize={estimation_error=-1.0}", f"model.truncation={N}"]).solve()
    assert r.status == "unbounded" and r.objective == -math.inf
    assert "never transmitting" in r.message
    assert r.artefact.larger[2 * N] < r.artefact.truncated_objective


def test_rewarding_the_estimation_error_against_a_penalised_eavesdropper_error():
    """Penalising E[tr P_e] too: the mirror witness "transmit iff n_e >= t" keeps it finite
    (lambda_e = 0.6 > 0.42) while E[tr P] is infinite."""
    r = load(PAPER, ["objective.minimize={estimation_error=-1.0, eavesdropper_error=0.5}"]).solve()
    assert r.status == "unbounded" and "n_e >=" in r.message


def test_cli_json_contract_for_untruncated_values():
    cmd = [
        sys.executable,
        "-m",
        "secopt.apps.cli",
        "solve",
        str(PAPER),
        "--json",
        "--set",
        "model.truncation=40",
    ]
    for o in README_EXAMPLE:
        cmd += ["--set", o]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["metrics"]["eavesdropper_error"] == "inf"
    assert d["metric_status"] == {
        "estimation_error": "exact",
        "eavesdropper_error": "inf",
        "information": "exact",
        "transmission_rate": "exact",
    }
    assert d["truncated"]["metrics"]["eavesdropper_error"] == pytest.approx(41.73, abs=0.01)
    assert d["crosscheck"]["lp"] == pytest.approx(d["truncated"]["objective"], rel=1e-12)


def test_paper_information_optimum_is_exact_at_the_converged_truncation():
    """At N = 100 every metric of the paper's information optimum is exact and equals the
    truncated value to 1e-12 (the tail contributes below rounding)."""
    r = load(FORMULATIONS / "paper-infinite-information-known-converged.toml").solve()
    assert set(r.metric_status.values()) == {"exact"}
    for m, v in r.metrics.items():
        assert v == pytest.approx(r.truncated.metrics[m], rel=1e-12)
