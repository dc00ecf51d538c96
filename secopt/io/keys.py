"""TOML text and dotted keys: parsing a formulation's text and setting its keys.

``--set KEY=VALUE`` overrides and a sweep's points use dotted keys (``model.truncation``,
``objective.minimize.information``, ``constraint.0.at_most``: a list element by its index);
``VALUE`` is parsed as a TOML value, falling back to a plain string. The keys' meaning and
checks are :mod:`secopt.io.formulation`'s.
"""

from __future__ import annotations

import copy
import re
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from secopt.base import validate
from secopt.base.errors import InputError, UnknownKeyError

__all__ = ["parse", "parse_value", "apply_overrides", "apply_values"]


def parse(text: str, source: str = "<string>") -> dict:
    r"""Parse TOML text; a syntax error becomes one :class:`InputError` line that quotes the
    offending line (a duplicate key is named by it), and nesting too deep for the parser
    is refused instead of a RecursionError.

    Examples
    --------
    >>> parse('name = "a"\nname = "b"\n', "f.toml")
    Traceback (most recent call last):
    ...
    secopt.base.errors.InputError: f.toml: malformed TOML: Cannot overwrite a value (at line 2, column 11): 'name = "b"'
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        lineno = getattr(exc, "lineno", None) or _line_of(str(exc))
        lines = text.splitlines()
        quote = ""
        if lineno and 1 <= lineno <= len(lines):
            shown = lines[lineno - 1].strip()
            quote = f": {shown[:77] + '...' if len(shown) > 80 else shown!r}"
        raise InputError(f"{source}: malformed TOML: {exc}{quote}") from None
    except RecursionError:
        raise InputError(
            f"{source}: arrays or inline tables are nested too deeply to parse"
        ) from None


def _line_of(message: str) -> int | None:
    """The line number in tomllib's message ``... (at line 2, column 11)`` (Python < 3.14)."""
    m = re.search(r"at line (\d+)", message)
    return int(m.group(1)) if m else None


def parse_value(raw: str):
    """A ``--set`` value: TOML if it parses as one, else the plain string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw
    except RecursionError:
        raise InputError(f"override value {raw[:40]!r}...: nested too deeply to parse") from None


def apply_overrides(data: dict, overrides) -> dict:
    """Return a copy of ``data`` with dotted ``KEY=VALUE`` overrides applied."""
    validate.mapping(data, "formulation")
    if isinstance(overrides, str) or not isinstance(overrides, (list, tuple)):
        raise InputError(
            f"overrides must be a list of 'KEY=VALUE' strings, found {validate.describe(overrides)}"
        )
    data = copy.deepcopy(dict(data))
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise InputError(f"override must be KEY=VALUE, found {validate.describe(item)}")
        key, raw = item.split("=", 1)
        _set(data, key.strip(), parse_value(raw.strip()))
    return data


def apply_values(data: dict, values: dict) -> dict:
    """Return a copy of ``data`` with dotted keys set to Python values (a sweep's point).

    Examples
    --------
    >>> apply_values({"channel": {"reception": 0.6}}, {"channel.reception": 0.7})
    {'channel': {'reception': 0.7}}
    """
    validate.mapping(data, "formulation")
    validate.mapping(values, "values")
    data = copy.deepcopy(dict(data))
    for key, value in values.items():
        validate.instance(key, "values key", str)
        _set(data, key.strip(), copy.deepcopy(value))
    return data


def _set(data: dict, key: str, value) -> None:
    """Set the dotted ``key`` of ``data`` (tables created, list items by index)."""
    parts = key.split(".")
    if not all(parts):
        raise InputError(f"override key {key!r} is malformed")
    node = data
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            node = _list_item(node, part, where)
            continue
        nxt = node.get(part)
        if nxt is None:
            nxt = [] if part == "constraint" else {}
            node[part] = nxt
        if not isinstance(nxt, (dict, list)):
            raise UnknownKeyError(f"override {key}: {where} is not a table")
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        idx = _index(last, key, len(node) + 1)
        if idx == len(node):
            node.append(value)
        else:
            node[idx] = value
    else:
        node[last] = value


def _index(part: str, where: str, size: int) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise InputError(f"override {where}: expected a list index, found {part!r}") from None
    if not 0 <= idx < size:
        raise UnknownKeyError(f"override {where}: index {idx} out of range (0..{size - 1})")
    return idx


def _list_item(node: list, part: str, where: str):
    idx = _index(part, where, len(node) + 1)
    if idx == len(node):
        node.append({})
    return node[idx]
