"""docs/own-models.md stays true: its Python blocks run, and every output block it quotes
is, line for line, what examples/own_cmdp.py prints."""

import contextlib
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
        exec(compile(code, "docs/own-models.md", "exec"), env)
    assert env["r"].objective == 1.6 or abs(env["r"].objective - 1.6) < 1e-12


def test_quoted_output_is_what_the_example_prints():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        runpy.run_path(str(ROOT / "examples" / "own_cmdp.py"), run_name="__main__")
    printed = {line.strip() for line in out.getvalue().splitlines()}
    quoted = [line for block in _fenced(PAGE, "") for line in block if line]
    assert quoted
    missing = [line for line in quoted if line not in printed]
    assert not missing, missing
    for number in ("[13.846154, 16.923077, 18.461538, 18.461538]", "5.5"):
        assert number in out.getvalue()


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
