"""The layered architecture holds: import-linter contracts kept, no module over ~400 lines."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 420  # "about 400"


def test_no_module_is_too_long():
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / "secopt").rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, long


def test_layer_and_cycle_contracts_are_kept():
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.skip("import-linter is not installed")
    p = subprocess.run(
        [exe, "--config", str(ROOT / "pyproject.toml")], capture_output=True, text=True, cwd=ROOT
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "2 kept, 0 broken" in p.stdout


def test_importing_secopt_does_not_import_the_heavy_solvers():
    """cvxpy (about 1 s) and networkx load only when an LP or a chain report needs them;
    matplotlib, pandas and dask only for a figure or a sweep."""
    heavy = ("cvxpy", "networkx", "matplotlib", "pandas", "dask", "distributed")
    code = f"import sys, secopt; print(*(m in sys.modules for m in {heavy!r}))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False"] * len(heavy)
