"""docs/features.md against the command line: every cell of the feature matrix is run.

A ✓ must exit 0; a letter must exit 2 with the letter's message (quoted in the page's
list of reasons) on the last line of stderr. The page is the reference: a command that
starts working, or fails in a new way, fails this test until the page says so."""

import contextlib
import io
import re
import warnings
from pathlib import Path

import pytest

from secopt.apps.cli import main

PAGE = Path(__file__).resolve().parents[2] / "docs" / "features.md"

SYSTEM = """[system]
A = [[1.2, 0.2], [0.3, 0.8]]
C = [[1.0, 1.0]]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
"""
LINKS = {
    "i.i.d.": "[channel]\nreception = 0.6\neavesdrop = 0.6\n",
    "Markov": '[channel]\nstates = ["good", "bad"]\ntransition = [[0.9, 0.1], [0.3, 0.7]]\n'
    "reception = [0.95, 0.5]\neavesdrop = [0.7, 0.4]\n",
    "power levels": "[power]\nlevels = [1.0, 3.0]\nreception = [0.5, 0.9]\neavesdrop = [0.3, 0.6]\n",
}


def formulation(sends, eavesdropper, link, horizon, constraint=False) -> str:
    text = SYSTEM + LINKS[link]
    h = '"infinite"' if horizon == "infinite" else "6"
    text += f'[model]\nsends = "{sends}"\neavesdropper = "{eavesdropper}"\nhorizon = {h}\n'
    if horizon == "infinite":
        # the belief model grows as Q^N (Q = 3 symbols on these Markov and power links)
        N = 20 if eavesdropper == "known" else 6 if link == "i.i.d." else 4
        text += f"truncation = {N}\n"
    text += "[objective]\nminimize = { estimation_error = 1.0, information = 2.0 }\n"
    if constraint:
        text += '[[constraint]]\nmetric = "estimation_error"\nat_most = 5.0\n'
    return text


def command(column, plain, constrained, tmp):
    return {
        "lp": ["solve", plain, "--method", "lp", "--json"],
        "rvi": ["solve", plain, "--method", "rvi", "--json"],
        "pi": ["solve", plain, "--method", "pi", "--json"],
        "dp": ["solve", plain, "--method", "dp", "--json"],
        "constraints": ["solve", constrained, "--json"],
        "frontier": ["frontier", plain, "--x", "estimation_error", "--y", "information",
                     "--points", "3"],
        "evaluate": ["evaluate", plain, "--policy", "threshold:2", "--json"],
        "simulate": ["simulate", plain, "--policy", "optimal", "--steps", "200", "--seed", "1",
                     "--json"],
        "sweep": ["sweep", plain, "--grid", "objective.minimize.information=[1.0, 2.0]",
                  "--json", "--workers", "1"],
        "heatmap": ["heatmap", plain, "--out", tmp / "h.png"],
    }[column]  # fmt: skip


def page():
    """The table's rows ``((sends, eavesdropper, link, horizon), {column: cell})`` and
    the reasons ``{letter: message}``."""
    text = PAGE.read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = []
    for ln in lines[1:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        rows.append((tuple(cells[:4]), dict(zip(head[4:], cells[4:], strict=True))))
    reasons = dict(re.findall(r"^- \*\*(\w)\*\* — `([^`]+)`", text, flags=re.M))
    return rows, reasons


ROWS, REASONS = page()


def test_the_page_covers_every_family_and_names_every_reason():
    families = {r for r, _ in ROWS}
    assert len(families) == len(ROWS) == 2 * 2 * 3 * 2
    used = {c for _, cells in ROWS for c in cells.values()} - {"✓"}
    assert used <= set(REASONS), used - set(REASONS)


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = main([str(a) for a in argv])
    last = err.getvalue().strip().splitlines()
    return code, last[-1] if last else ""


@pytest.mark.slow
@pytest.mark.parametrize("family, cells", ROWS, ids=[" ".join(r) for r, _ in ROWS])
def test_every_cell_behaves_as_the_page_says(family, cells, tmp_path):
    pytest.importorskip("dask.distributed")
    pytest.importorskip("matplotlib")
    plain, constrained = tmp_path / "f.toml", tmp_path / "g.toml"
    plain.write_text(formulation(*family))
    constrained.write_text(formulation(*family, constraint=True))
    for column, cell in cells.items():
        code, last = _run(command(column, plain, constrained, tmp_path))
        if cell == "✓":
            assert code == 0, (column, last)
        else:
            assert code == 2 and REASONS[cell] in last, (column, cell, code, last)
