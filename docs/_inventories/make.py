"""Write the offline intersphinx inventories: the subsets of other projects' objects.inv
that secopt's pages refer to.

The build machine may have no access to docs.python.org, numpy.org and the others; with
these files intersphinx resolves the same references offline (``docs/conf.py`` tries the
sites first and takes these when a site cannot be reached). Each entry is the object's
address on that project's site, as its own inventory gives it. Run after adding a
reference to another project::

    python docs/_inventories/make.py
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: project -> (display name, [(object, domain:role, address relative to the site root)])
INVENTORIES: dict[str, tuple[str, list[tuple[str, str, str]]]] = {
    "python": (
        "Python",
        [
            ("ValueError", "py:exception", "library/exceptions.html#$"),
            ("UserWarning", "py:exception", "library/exceptions.html#$"),
            ("Exception", "py:exception", "library/exceptions.html#$"),
            ("float", "py:class", "library/functions.html#$"),
            ("int", "py:class", "library/functions.html#$"),
            ("str", "py:class", "library/stdtypes.html#$"),
            ("dict", "py:class", "library/stdtypes.html#$"),
            ("list", "py:class", "library/stdtypes.html#$"),
            ("tuple", "py:class", "library/stdtypes.html#$"),
            ("bool", "py:class", "library/functions.html#$"),
            ("callable", "py:function", "library/functions.html#$"),
            ("pathlib.Path", "py:class", "library/pathlib.html#$"),
            ("warnings.warn", "py:function", "library/warnings.html#$"),
            ("concurrent.futures.Executor", "py:class", "library/concurrent.futures.html#$"),
            ("argparse.ArgumentParser", "py:class", "library/argparse.html#$"),
            ("fractions.Fraction", "py:class", "library/fractions.html#$"),
        ],
    ),
    "numpy": (
        "NumPy",
        [
            ("numpy.ndarray", "py:class", "reference/generated/$.html#$"),
            ("numpy.random.Generator", "py:class", "reference/random/generator.html#$"),
            ("numpy.linalg.eigvals", "py:function", "reference/generated/$.html#$"),
            ("numpy.typing.ArrayLike", "py:data", "reference/typing.html#$"),
        ],
    ),
    "scipy": (
        "SciPy",
        [
            ("scipy.sparse", "py:module", "reference/sparse.html#module-$"),
            ("scipy.sparse.csr_matrix", "py:class", "reference/generated/$.html#$"),
            ("scipy.sparse.csr_array", "py:class", "reference/generated/$.html#$"),
            ("scipy.sparse.csgraph", "py:module", "reference/sparse.csgraph.html#module-$"),
            ("scipy.sparse.linalg.splu", "py:function", "reference/generated/$.html#$"),
            ("scipy.optimize.linprog", "py:function", "reference/generated/$.html#$"),
            ("scipy.linalg.solve_discrete_are", "py:function", "reference/generated/$.html#$"),
        ],
    ),
    "cvxpy": (
        "CVXPY",
        [
            ("cvxpy.Problem", "py:class", "api_reference/cvxpy.problems.html#$"),
            ("cvxpy.Parameter", "py:class", "api_reference/cvxpy.expressions.html#$"),
        ],
    ),
    "pandas": (
        "pandas",
        [("pandas.DataFrame", "py:class", "reference/api/$.html#$")],
    ),
    "dask": (
        "Dask",
        [("dask.distributed", "py:module", "deploying.html#module-$")],
    ),
    "distributed": (
        "Dask.distributed",
        [
            ("distributed.Client", "py:class", "api.html#$"),
            ("distributed.LocalCluster", "py:class", "api.html#$"),
        ],
    ),
}


def write(name: str, project: str, entries: list[tuple[str, str, str]]) -> Path:
    header = (
        "# Sphinx inventory version 2\n"
        f"# Project: {project}\n"
        "# Version: \n"
        "# The remainder of this file is compressed using zlib.\n"
    )
    # the format expands a '$' only at the end of an address, so expand the others here
    body = "".join(
        f"{obj} {role} 1 {uri[:-1].replace('$', obj) + uri[-1]} -\n" for obj, role, uri in entries
    )
    path = HERE / f"{name}.inv"
    path.write_bytes(header.encode() + zlib.compress(body.encode()))
    return path


if __name__ == "__main__":
    for name, (project, entries) in INVENTORIES.items():
        print(write(name, project, entries))
