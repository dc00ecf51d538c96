"""Every code block of README and docs/ stays true.

* ``toml`` blocks load as formulations: a block with ``[system]`` is whole; any other block
  is tables that replace their namesakes in the page's first whole block (as the page says).
* ``bash`` blocks: each ``secopt`` command parses with the real parser, names existing
  files, and its formulation loads with its ``--set`` keys; a synopsis line (``FILE``
  placeholders) lists exactly the options the parser has, so neither can drift.
* ``python`` blocks run (README's and own-models' in their own tests; the others here).
* The slow test runs every concrete command for real and checks that an output block
  quoted right after it is what it prints (times and paths aside).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - tomli is a dependency on 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PAGES = [
    ROOT / "README.md",
    *sorted(
        p
        for p in (ROOT / "docs").rglob("*.md")
        if not {"_build", "generated"} & set(p.relative_to(ROOT / "docs").parts)
    ),
]


def blocks(page: Path) -> list[tuple[str, str]]:
    """``(language, text)`` of each fenced block, in order (a MyST directive such as
    ```` ```{doctest} ```` is a block whose language is ``{doctest}``)."""
    return re.findall(r"^```(\{[\w-]+\}|\w*)\n(.*?)^```", page.read_text(), re.S | re.M)


def commands(text: str) -> list[list[str]]:
    """The ``secopt ...`` commands of a bash block (continuations joined, comments dropped,
    a ``... && secopt ...`` chain's secopt part kept)."""
    out = []
    joined = re.sub(r"\n[ \t]+", " ", text.replace("\\\n", " "))  # indented: continued
    for line in joined.splitlines():
        for part in line.split("&&"):
            words = shlex.split(part, comments=True)
            if words[:1] == ["secopt"]:
                out.append(words[1:])
    return out


def synopsis(words: list[str]) -> bool:
    return "FILE" in words or any(w.startswith("[") for w in words)


ALL_COMMANDS = [
    (page.name, words)
    for page in PAGES
    for language, text in blocks(page)
    if language == "bash"
    for words in commands(text)
]
CONCRETE = [(name, words) for name, words in ALL_COMMANDS if not synopsis(words)]


def _options(subcommand: str) -> set[str]:
    from secopt.apps.arguments import parser

    sub = next(a for a in parser()._actions if a.dest == "command")
    options = {s for a in sub.choices[subcommand]._actions for s in a.option_strings}
    return options - {"-h", "--help"}


def test_the_pages_have_blocks_of_each_kind():
    kinds = {language for page in PAGES for language, _ in blocks(page)}
    assert {"toml", "bash", "python"} <= kinds
    assert len(CONCRETE) >= 8 and any(synopsis(w) for _, w in ALL_COMMANDS)


@pytest.mark.parametrize(
    "page", [p for p in PAGES if any(b[0] == "toml" for b in blocks(p))], ids=lambda p: p.name
)
def test_every_toml_block_loads(page):
    from secopt.io.formulation import to_problem

    tomls = [tomllib.loads(text) for language, text in blocks(page) if language == "toml"]
    whole = [t for t in tomls if "system" in t]
    assert whole, f"{page.name}: no whole formulation to paste the fragments into"
    for data in tomls:
        to_problem(data if "system" in data else whole[0] | data)


@pytest.mark.parametrize("words", [w for _, w in CONCRETE], ids=" ".join)
def test_every_command_parses_and_its_formulation_loads(words):
    from secopt.apps.arguments import parser
    from secopt.io.builder import is_builder
    from secopt.io.formulation import load
    from secopt.io.keys import apply_overrides

    args = parser().parse_args(words)
    file = getattr(args, "file", None)
    if file is None:
        return
    path = ROOT / file
    assert path.is_file(), f"{file} does not exist"
    data = apply_overrides(tomllib.loads(path.read_text()), args.overrides)
    if not is_builder(data):
        load(path, args.overrides)


@pytest.mark.parametrize("words", [w for _, w in ALL_COMMANDS if synopsis(w)], ids=lambda w: w[0])
def test_every_synopsis_lists_the_parsers_options(words):
    written = {w.strip("[]|.") for w in words if w.strip("[").startswith("--")}
    written = {re.match(r"--[a-z-]+", w).group(0) for w in written}
    # the executor options are written once below the synopsis, not on each line
    assert written == _options(words[0]) - {"--workers", "--scheduler", "--version"}


def test_the_synopses_cover_every_subcommand():
    from secopt.apps.arguments import parser

    sub = next(a for a in parser()._actions if a.dest == "command")
    for page in ("README.md", "output.md"):
        listed = {w[0] for name, w in ALL_COMMANDS if name == page and synopsis(w)}
        assert listed == set(sub.choices), page


def test_the_other_pages_python_blocks_run():
    for page in PAGES:
        if page.name in ("README.md", "own-models.md"):  # run by their own tests
            continue
        for language, text in blocks(page):
            if language == "python":
                exec(compile(text, page.name, "exec"), {})


_VARIABLE = re.compile(r"\d+(\.\d+)? s\b|/\S+")  # times and paths vary by run


@pytest.mark.slow
def test_every_command_runs_and_prints_what_is_quoted(tmp_path):
    """Each concrete command of README and docs/, run from a scratch folder (so their
    output files land there): exit 0, and an output block right after its bash block is,
    line for line, in what it printed."""
    for page in PAGES:
        found = blocks(page)
        for i, (language, text) in enumerate(found):
            if language != "bash":
                continue
            quoted = found[i + 1][1] if i + 1 < len(found) and found[i + 1][0] == "" else ""
            printed = ""
            for words in commands(text):
                if synopsis(words):
                    continue
                words = [str(ROOT / w) if (ROOT / w).is_file() else w for w in words]
                done = subprocess.run(
                    [sys.executable, "-m", "secopt.apps.cli", *words],
                    capture_output=True,
                    text=True,
                    cwd=tmp_path,
                    timeout=900,
                )
                assert done.returncode == 0, (page.name, words, done.stderr)
                printed += done.stdout + done.stderr
            masked = {_VARIABLE.sub("~", line.strip()) for line in printed.splitlines()}
            for line in quoted.splitlines():
                if line.strip():
                    assert _VARIABLE.sub("~", line.strip()) in masked, (page.name, line)
