"""The layered architecture holds: import-linter contracts kept, no module over ~400 lines."""

import subprocess
import sys
from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - tomli is a dependency on 3.10
    import tomli as tomllib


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
    """import-linter (a test dependency) runs from this interpreter, never skipped: an
    un-activated venv has no ``lint-imports`` on PATH, but has the package."""
    code = (
        "import sys\nfrom importlinter.cli import lint_imports\n"
        "sys.exit(lint_imports(config_filename='pyproject.toml'))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    n = len(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    )
    assert f"{n} kept, 0 broken" in p.stdout


def test_importing_secopt_does_not_import_the_heavy_solvers():
    """cvxpy (about 1 s) and networkx load only when an LP or a chain report needs them;
    matplotlib, pandas and dask only for a figure or a sweep."""
    heavy = ("cvxpy", "networkx", "matplotlib", "pandas", "dask", "distributed")
    assert not any(_loaded("import secopt", heavy).values())


def _loaded(code: str, modules: tuple[str, ...]) -> dict[str, bool]:
    code = f"import sys\n{code}\nprint(*(m in sys.modules for m in {modules!r}))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    return dict(zip(modules, (w == "True" for w in out.split()), strict=True))


def test_the_package_and_the_parser_load_no_scipy():
    """``import secopt`` and ``secopt --help`` import neither scipy nor any model or solver
    (the names load on first use); ``secopt.System`` then loads its own module."""
    modules = ("scipy", "secopt.mdp.core", "secopt.solvers.table", "secopt.io.contract")
    assert not any(_loaded("import secopt", modules).values())
    help_code = (
        "import contextlib, io\nfrom secopt.apps.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "    main(['--help'])"
    )
    assert not any(_loaded(help_code, modules).values())
    lazy = _loaded("import secopt\nsecopt.System", ("secopt.plant.system", "secopt.problem"))
    assert lazy == {"secopt.plant.system": True, "secopt.problem": False}


def test_a_result_renders_without_importing_io_first():
    """The renderers (io layer) are imported by the first ``summary()``/``to_dict()`` of a
    result made through the solver modules alone (secopt.base.providers)."""
    code = (
        "from secopt.plant.system import System\nfrom secopt.plant.channel import Channel\n"
        "from secopt.mdp.objective import Objective\n"
        "from secopt.models.known import known_model\nfrom secopt.solvers.solve import solve_rvi\n"
        "m = known_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 6)\n"
        "r = solve_rvi(m, Objective.information_tradeoff(0.3))\n"
        "before = 'secopt.io.report' in sys.modules\n"
        "d, text = r.to_dict(), r.summary()\n"
        "assert not before and d['status'] == r.status and 'optimal' in text"
    )
    assert _loaded(code, ("secopt.io.contract", "secopt.io.report")) == {
        "secopt.io.contract": True,
        "secopt.io.report": True,
    }


#: the estimation model's data (issue 37): they live in its extension, never in the core
ESTIMATION_FIELDS = {
    "boundary",
    "transmitting",
    "reset_action",
    "family",
    "truncation",
    "params",
    "tails",
    "boundary_mass",
    "transmit_probability",
    "transmit_decisions",
}


def test_the_core_names_no_field_of_the_estimation_model():
    """No attribute of that name is read or defined in the core's code (base, mdp,
    solvers; docstrings may explain what a domain does with a hook), the core MDP has none
    of them, and a user's result has no truncation, transmit probabilities or grid."""
    import ast
    import dataclasses

    import numpy as np

    import secopt
    from secopt.mdp.core import MDP

    found = []
    for pkg in ("base", "mdp", "solvers"):
        for path in (ROOT / "secopt" / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                name = None
                if isinstance(node, ast.Attribute):
                    name = node.attr
                elif isinstance(node, (ast.FunctionDef, ast.arg)):
                    name = getattr(node, "name", None) or getattr(node, "arg", None)
                elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                    name = node.target.id
                if name in ESTIMATION_FIELDS:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
    assert not found, found
    assert not ESTIMATION_FIELDS & {f.name for f in dataclasses.fields(MDP)}
    m = MDP.from_arrays(np.ones((2, 2, 2)) / 2, {"c": [[1.0, 2.0], [3.0, 4.0]]})
    res = secopt.solve(m, secopt.Objective({"c": 1.0}))
    for attr in ("truncation", "transmit_probability", "grid", "boundary_mass"):
        assert not hasattr(res, attr), attr
