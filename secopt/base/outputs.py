"""Output paths, checked before the work that writes them.

A command that writes a file or a folder (``--out``, ``--plot``) checks its path first, so
a bad one is one line and exit 2 and nothing is half-written after a long run.
"""

from __future__ import annotations

import os
from pathlib import Path

from secopt.base.errors import InputError
from secopt.base.validate import describe, instance

__all__ = ["output_path"]


def output_path(
    path, name: str, suffixes: tuple[str, ...] = (), *, folder: bool = False,
    companions: tuple[str, ...] = (),
) -> str:  # fmt: skip
    """An output path checked before the work that would write it: a file ending in one of
    ``suffixes`` (any if empty), or with ``folder`` a folder (made if missing), whose
    parent is a writable folder; a file must not be a folder and a folder not a file; each
    of ``companions`` (suffixes of files written beside it) must not be a folder either.

    Examples
    --------
    >>> output_path("out.csv", "--out", (".csv",))
    'out.csv'
    """
    instance(path, name, str)
    if not path or "\x00" in path:
        raise InputError(f"{name} must be a path, found {describe(path)}")
    if suffixes and not path.lower().endswith(tuple(suffixes)):
        raise InputError(f"{name} must end in {' or '.join(suffixes)}, found {path!r}")
    target = Path(path).resolve()
    parent = target.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{name}: {str(parent)!r} is a file, not a folder")
    if not parent.is_dir():
        raise InputError(f"{name}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name}: the folder {str(parent)!r} is not writable")
    if folder and target.exists() and not target.is_dir():
        raise InputError(f"{name}: {path!r} is a file; give a folder")
    if not folder:
        for p in (target, *(target.with_suffix(s) for s in companions)):
            if p.is_dir():
                raise InputError(f"{name}: {str(p)!r} is a folder; give a file path")
            if p.exists() and not os.access(p, os.W_OK):
                raise InputError(f"{name}: {str(p)!r} is not writable")
    return path
