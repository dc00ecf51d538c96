"""README examples stay true: its Python blocks run, and CI runs its test command."""

import re
from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - tomli is a dependency on 3.10
    import tomli as tomllib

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
    assert install == 'python3 -m pip install -e ".[test]"' and test == "python3 -m pytest"
    ci = (ROOT / ".ci" / "run").read_text()
    # a fresh venv, README's install from its own interpreter, README's test command from it
    assert re.search(r"^\s*python3 -m venv ", ci, re.M)
    assert re.search(r'"\$venv/bin/python" -m pip install -q "\$@" -e "\.\[test\]"', ci)
    assert re.search(r'"\$venv/bin/python" -m pytest "\$@"', ci)
    assert re.search(r"^pytest_in newest -q$", ci, re.M)
    assert re.search(r"^pytest_in oldest -q$", ci, re.M)


def test_ci_checks_the_layer_contracts():
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r'^"\$work/newest/bin/lint-imports"', ci, re.M)


def test_the_oldest_job_pins_every_lower_bound():
    """.ci/oldest.txt pins each dependency of pyproject.toml (and its test extra) at its
    lower bound, so CI's second job installs the oldest supported versions."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = dict(
        line.split("==")
        for line in (ROOT / ".ci" / "oldest.txt").read_text().splitlines()
        if "==" in line
    )
    for req in meta["dependencies"] + meta["optional-dependencies"]["test"]:
        if ";" in req:  # tomli on Python < 3.11 only
            continue
        name, low = re.match(r"([A-Za-z0-9_.\-]+)(?:\[.*\])?>=([0-9.a-z]+)$", req).groups()
        assert pins.get(name) is not None, name
        assert pins[name] == low or pins[name].startswith(low + "."), (name, pins[name], low)


def test_readme_python_section_imports_only_from_secopt():
    for code in re.findall(r"```python\n(.*?)```", README, re.S):
        for line in code.splitlines():
            if line.startswith(("from secopt", "import secopt")):
                assert line.startswith("from secopt import "), line


def test_license_and_citation_agree_with_the_package_metadata():
    """LICENSE is the MIT text pyproject names; CITATION.cff carries pyproject's version
    and the same arXiv identifier as README's BibTeX entry for the paper."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "MIT" and meta["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf"^version: {re.escape(meta['version'])}$", cff, re.M)
    (arxiv,) = set(re.findall(r"arXiv:(\d{4}\.\d{5})", cff))
    bibtex = re.search(r"```bibtex\n(.*?)```", README, re.S).group(1)
    assert f"eprint        = {{{arxiv}}}" in bibtex and arxiv in bibtex


def test_ci_builds_the_site_as_readme_says():
    """README's documentation command is what CI runs: the docs extra installed into the
    fresh venv, Sphinx with warnings as errors, then the page doctests, the link check and
    the browser tests on the built site."""
    section = README.split("## Documentation", 1)[1].split("\n## ", 1)[0]
    command = re.search(r"^python3 -m pip install .*$", section, re.M).group(0)
    install, build = command.split(" && ")
    assert install == 'python3 -m pip install -e ".[docs]"'
    assert build == "python3 -m sphinx -W --keep-going -b html docs docs/_build/html"
    ci = (ROOT / ".ci" / "run").read_text()
    assert '"$work/newest/bin/python" -m pip install -q -e ".[docs]"' in ci
    assert re.search(r'-m sphinx -W --keep-going -b html docs "\$site"', ci)
    assert re.search(r"-m sphinx -W --keep-going -b doctest docs ", ci)
    assert 'docs/check_links.py "$site"' in ci
    assert re.search(r'SECOPT_DOCS_SITE="\$site" .*-m pytest', ci)
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    docs = " ".join(meta["optional-dependencies"]["docs"])
    for package in ("sphinx", "numpydoc", "myst-parser", "sphinx-gallery", "sphinx-argparse"):
        assert package + ">=" in docs, package
