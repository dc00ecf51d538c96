"""docs/own-models.md stays true: its Python blocks run, and every output block it quotes
is, line for line, what examples/own_cmdp.py prints."""

import contextlib
import importlib.util
import io
import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "own-models.md").read_text()


def test_the_pages_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", PAGE, re.S)
    assert blocks
    env: dict = {}
    for code in blocks:
        if "import stormpy" in code and importlib.util.find_spec("stormpy") is None:
            continue  # no stormpy wheel for this platform (pyproject.toml, test extra)
        exec(compile(code, "docs/own-models.md", "exec"), env)
    assert env["r"].objective == 1.6 or abs(env["r"].objective - 1.6) < 1e-12


def test_quoted_output_is_what_the_example_prints():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        runpy.run_path(str(ROOT / "examples" / "own_cmdp.py"), run_name="__main__")
    printed = {_rounding(line.strip()) for line in out.getvalue().splitlines()}
    quoted = [_rounding(line) for block in _fenced(PAGE, "") for line in block if line]
    assert quoted
    missing = [line for line in quoted if line not in printed]
    assert not missing, missing
    for number in ("[13.846154, 16.923077, 18.461538, 18.461538]", "5.5"):
        assert number in out.getvalue()


_GAP = re.compile(r"gap (-?[0-9.]+(?:e-?[0-9]+)?)")


def _rounding(line: str) -> str:
    """A duality gap below 1e-12 is rounding (its digits vary with the BLAS and numpy
    build: 2.1e-16 on one install, 4.1e-16 on another), so it is compared as such."""
    match = _GAP.search(line)
    if match and abs(float(match.group(1))) < 1e-12:
        return line[: match.start(1)] + "<rounding>" + line[match.end(1) :]
    return line


def _fenced(text: str, language: str) -> list[list[str]]:
    """The stripped lines of each fenced block opened by ``` + ``language``."""
    blocks, inside, wanted = [], False, False
    for line in text.splitlines():
        if line.startswith("```"):
            if not inside:
                wanted = line[3:].strip() == language
                if wanted:
                    blocks.append([])
            inside = not inside
        elif inside and wanted:
            blocks[-1].append(line.strip())
    return blocks
