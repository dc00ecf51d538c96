"""Every shipped formulation gives the same answer as before the layered redesign.

The pinned values (``pinned_formulations.json``) were computed by commit f87c64f, where
they were cross-checked as the suite then did (LP against RVI, DP against its forward
evaluation, the duality certificate of constrained designs). A change of any of them is
a change of behaviour and must be deliberate.
"""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from secopt import FiniteResult, MeasurementResult, TruncationWarning, load

ROOT = Path(__file__).resolve().parents[2]
PINS = json.loads((Path(__file__).with_name("pinned_formulations.json")).read_text())[
    "formulations"
]
ALL_FILES = sorted((ROOT / "formulations").glob("*.toml"))
#: formulations added after the redesign, checked by independent references instead of pins
#: (test_link_formulations.py)
NEWER = {
    "markov-gilbert-elliott",
    "markov-correlated-blocked",
    "power-two-levels-energy-budget",
    "markov-unknown-gilbert-elliott",
    "markov-unknown-finite-trace",
    "power-unknown-energy-budget",
    "markov-measurement-known",
    "power-measurement-unknown",
}
FILES = [p for p in ALL_FILES if p.stem not in NEWER]


def _cells(p) -> tuple[str, dict]:
    p = np.asarray(p, float).ravel()
    ch = np.where(p <= 1e-12, "0", np.where(p >= 1 - 1e-12, "1", "p"))
    runs, prev, k = [], None, 0
    for c in ch.tolist():
        if c == prev:
            k += 1
        else:
            if prev is not None:
                runs.append(f"{prev}{k}")
            prev, k = c, 1
    runs.append(f"{prev}{k}")
    return ",".join(runs), {str(i): float(p[i]) for i in np.flatnonzero(ch == "p")}


def _stages(res):
    if isinstance(res, MeasurementResult):
        return res.decisions
    if isinstance(res, FiniteResult):
        return list(res.transmit_decisions())
    return [res.transmit_probability]


def test_every_shipped_formulation_is_pinned_or_newer():
    assert sorted(PINS) == sorted(p.stem for p in FILES)
    assert NEWER <= {p.stem for p in ALL_FILES}


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_same_answer_as_before_the_redesign(path):
    """Status, objective, metrics and policy as pinned. A degenerate design (its optimal
    face holds several basic optima) returns the canonical vertex of the estimation
    domain's tie-break rule (secopt.solvers.average.cmdp.face), the same with any HiGHS or Clarabel
    version: on design-energy-budget that is f87c64f's answer again (HiGHS 1.16's own
    vertex had E[tr P_e] = 11622.85, another's 12882.33). A design marked
    ``policy_free`` has the same metrics on its whole face, so the rule fixes the
    metrics (pinned) but not the decisions."""
    problem = load(path)
    pin = PINS[path.stem]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        res = problem.solve()
    assert res.status == pin["status"]
    # the pins are the truncated model's values (infinite horizons) or exact (finite)
    values = res.truncated if hasattr(res, "truncated") else res
    if math.isinf(pin["objective"]):
        assert res.objective == pin["objective"]
    else:
        assert values.objective == pytest.approx(pin["objective"], rel=1e-12, abs=1e-14)
    for m, v in pin["metrics"].items():
        assert values.metrics[m] == pytest.approx(v, rel=1e-10, abs=1e-14), m
    if "policy_free" in pin:
        return
    stages = _stages(res)
    assert len(stages) == len(pin["policy"])
    for got, want in zip(stages, pin["policy"], strict=True):
        cells, randomized = _cells(got)
        assert cells == want["cells"]
        assert randomized.keys() == want["randomized"].keys()
        for s, p in want["randomized"].items():
            assert randomized[s] == pytest.approx(p, abs=1e-9)


def test_converged_truncation_is_converged():
    """The '-converged' file's N gives the same optimum as twice that N (to 1e-12)."""
    p = load(ROOT / "formulations" / "paper-infinite-information-known-converged.toml")
    a = p.solve("rvi")
    b = p.replace(truncation=2 * p.truncation).solve("rvi")
    assert a.truncated.objective == pytest.approx(b.truncated.objective, rel=1e-12)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)
    assert set(a.metric_status.values()) == {"exact"}
    assert a.boundary_mass < 1e-12


def test_the_paper_formulation_at_n_10_has_converged_by_doubling():
    """Its chain reaches the boundary (mass 2.1e-4), but the optimum at N = 20, solved here,
    has the same untruncated objective: a note says so and no TruncationWarning fires."""
    path = ROOT / "formulations" / "paper-infinite-information-known.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("error", TruncationWarning)
        res = load(path).solve("rvi")
    doubled = load(path, ["model.truncation=20"]).solve("rvi")
    assert res.boundary_mass > 1e-6
    assert doubled.objective == pytest.approx(res.objective, rel=1e-12)
    (note,) = [n for n in res.notes if "boundary mass" in n]
    assert "has converged in N as far as doubling it shows" in note and "N=20" in note
