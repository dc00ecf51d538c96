"""README examples stay true: its Python blocks run, and CI runs its test command."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_ci_runs_the_quick_start_test_command():
    quick = README.split("## Quick start", 1)[1].split("##", 1)[0]
    commands = re.findall(r"^python3 .*$", quick, re.M)
    assert len(commands) == 2  # the brief: exactly two commands
    install, test = commands[1].split(" && ")
    ci = (ROOT / ".ci" / "run").read_text()
    assert install.replace("python3 -m pip install", "python3 -m pip install -q") in ci
    assert re.search(r"^python3 -m pytest( -q)?$", ci, re.M) and test == "python3 -m pytest"


def test_ci_checks_the_layer_contracts():
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^lint-imports$", ci, re.M)


def test_readme_python_section_imports_only_from_secopt():
    for code in re.findall(r"```python\n(.*?)```", README, re.S):
        for line in code.splitlines():
            if line.startswith(("from secopt", "import secopt")):
                assert line.startswith("from secopt import "), line
