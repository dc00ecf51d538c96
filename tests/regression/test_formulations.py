"""Regression over formulations/: every shipped file loads and solves as documented."""

import warnings
from pathlib import Path

import pytest

from secopt import TruncationWarning
from secopt.io.formulation import load

FILES = sorted((Path(__file__).resolve().parents[2] / "formulations").glob("*.toml"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_formulation_solves(path):
    problem = load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        res = problem.solve()
    assert res.status in ("optimal", "unbounded", "diverges")
    if (
        res.status == "optimal"
        and "crosscheck" in res.extra
        and res.extra["crosscheck"]["rvi"] is not None
    ):
        assert res.extra["crosscheck"]["policy_mismatches"] == 0


def test_converged_truncation_is_converged():
    """The '-converged' file's N gives the same optimum as twice that N (to 1e-12)."""
    p = load(Path(FILES[0]).parent / "paper-infinite-information-known-converged.toml")
    a = p.solve("rvi")
    b = p.replace(truncation=2 * p.truncation).solve("rvi")
    assert a.objective == pytest.approx(b.objective, rel=1e-12)
    assert a.boundary_mass < 1e-12


def test_paper_truncation_warns():
    p = load(Path(FILES[0]).parent / "paper-infinite-information-known.toml")
    with pytest.warns(TruncationWarning, match="boundary mass"):
        p.solve("rvi")
