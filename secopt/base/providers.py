"""Late-bound providers: modules a lower layer uses without importing them.

A result (the solvers layer) is shown by renderers that live in the io layer, above it.
The package facade (``secopt/__init__.py``, above every layer) names the modules that
register them with :func:`provide`; the first render calls :func:`load`, which imports
them. No layer imports a layer above it, and ``import secopt`` stays cheap (neither
scipy nor cvxpy is imported until a model or a solver is used).
"""

from __future__ import annotations

import importlib

__all__ = ["provide", "load"]

_PROVIDERS: dict[str, list[str]] = {}


def provide(kind: str, *modules: str) -> None:
    """Record ``modules`` (dotted names) as providers of ``kind``, imported by :func:`load`.

    Examples
    --------
    >>> provide("example", "json")
    >>> load("example")
    True
    >>> load("example")  # already loaded
    False
    """
    names = _PROVIDERS.setdefault(kind, [])
    names.extend(m for m in modules if m not in names)


def load(kind: str) -> bool:
    """Import the providers of ``kind`` not imported yet; ``True`` if any was."""
    names = _PROVIDERS.get(kind, [])
    for name in names:
        importlib.import_module(name)
    _PROVIDERS[kind] = []
    return bool(names)
