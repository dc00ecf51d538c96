"""Sphinx configuration of secopt's documentation site.

Build (README, "Documentation")::

    python -m pip install -e ".[docs]"
    python -m sphinx -W --keep-going -b html docs docs/_build/html

The tutorials under ``docs/tutorials/`` are executed by sphinx-gallery at every build: their
printed numbers and figures come from that run, and each checks its numbers against an
independent reference (it raises, failing the build, when one disagrees).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import secopt  # noqa: E402

project = "secopt"
author = "the secopt developers"
copyright = "2026, the secopt developers"
release = secopt.__version__ if hasattr(secopt, "__version__") else "0.3.0"
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "sphinxarg.ext",
    "sphinxcontrib.bibtex",
    "secopt_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_inventories", "_ext", "tutorials", "**/*.ipynb"]
templates_path = ["_templates"]

# --- MyST: the Markdown pages are also read on GitHub, so keep GitHub's anchors -----------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# --- API reference -------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# --- intersphinx: remote inventories first, the shipped subsets when offline ---------------
# docs/_inventories/make.py writes the subsets (the names secopt's pages refer to) so that a
# machine without access to those sites still builds without a warning.
_INV = HERE / "_inventories"
intersphinx_mapping = {
    name: (url, (None, str(_INV / f"{name}.inv")))
    for name, url in {
        "python": "https://docs.python.org/3/",
        "numpy": "https://numpy.org/doc/stable/",
        "scipy": "https://docs.scipy.org/doc/scipy/",
        "cvxpy": "https://www.cvxpy.org/",
        "pandas": "https://pandas.pydata.org/docs/",
        "dask": "https://docs.dask.org/en/stable/",
        "distributed": "https://distributed.dask.org/en/stable/",
    }.items()
}
intersphinx_timeout = 5

# --- bibliography --------------------------------------------------------------------------
bibtex_bibfiles = ["references.bib"]
bibtex_default_style = "unsrt"
bibtex_reference_style = "author_year"

# --- tutorials: executed at build time -----------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "generated/tutorials",
    "filename_pattern": r"/\d\d_",  # every numbered tutorial is executed
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,  # report every failing tutorial, then fail the build
    "only_warn_on_example_error": False,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "plot_gallery": "True",
}

# --- HTML ----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"secopt {release}"
html_static_path: list[str] = []
html_show_sourcelink = False

# doctest builder (``-b doctest``): the pages' ``{doctest}`` blocks. The docstrings'
# examples need their module's namespace and run under pytest (--doctest-modules), so the
# plain ``>>>`` paragraphs the API pages quote are not run a second time here.
doctest_test_doctest_blocks = ""
doctest_global_setup = "import numpy as np\nimport secopt"
