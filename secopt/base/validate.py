"""Input checks shared by every layer (the one place that owns them).

Each checker returns the cleaned value or raises :class:`~secopt.base.errors.InputError`
whose message names the argument or TOML key (``name``), what was expected and what was
found, after python-control's ``_check_shape``. numpy scalars are accepted wherever Python
numbers are (``np.int64(5)`` is an integer, ``np.float32(0.5)`` a probability); ``bool`` is
never a number. Messages name Python arguments or formulation keys, never CLI flags: the
command line translates where its flags differ.

Examples
--------
>>> integer(np.int64(5), "model.truncation", minimum=1)
5
>>> probability(0.6, "channel.reception")
0.6
>>> integer(0, "model.truncation", minimum=1)
Traceback (most recent call last):
...
secopt.base.errors.InputError: model.truncation must be an integer >= 1, found 0
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from secopt.base.errors import InputError
from secopt.base.tolerances import SPD_RTOL

# fmt: off
__all__ = [
    "integer", "real", "probability", "choice", "boolean", "matrix", "array", "indices",
    "text", "texts", "sparse",
    "state_mask", "covariance", "stochastic", "probabilities", "mapping", "instance",
    "options", "describe",
]
# fmt: on


def describe(value) -> str:
    """Short ``repr`` of ``value`` for a message (long values are cut)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_integer(value) -> bool:
    return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def _is_real(value) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def _range_text(minimum, maximum, strict_min=False, strict_max=False) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if strict_min else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if strict_max else '<='} {maximum:g}")
    return " and ".join(parts)


def integer(value, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (Python or numpy) in ``[minimum, maximum]``."""
    if not _is_integer(value):
        raise InputError(
            f"{name} must be {_integer_text(minimum, maximum)}, found {describe(value)}"
        )
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise InputError(f"{name} must be {_integer_text(minimum, maximum)}, found {v}")
    return v


def _integer_text(minimum, maximum) -> str:
    rng = _range_text(minimum, maximum)
    return "an integer" + (f" {rng}" if rng else "")


def real(
    value,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_min: bool = False,
    strict_max: bool = False,
    finite: bool = True,
) -> float:
    """A real number (Python or numpy), finite unless ``finite=False``, within the bounds."""
    if _is_real(value):
        v = float(value)
        low_bad = minimum is not None and (v <= minimum if strict_min else v < minimum)
        high_bad = maximum is not None and (v >= maximum if strict_max else v > maximum)
        if not (math.isnan(v) or (finite and math.isinf(v)) or low_bad or high_bad):
            return v
        found = repr(v)
    else:
        found = describe(value)
    rng = _range_text(minimum, maximum, strict_min, strict_max)  # the message only
    expected = ("a finite number" if finite else "a number") + (f" {rng}" if rng else "")
    raise InputError(f"{name} must be {expected}, found {found}")


def probability(value, name: str, *, open_interval: bool = True) -> float:
    """A probability: in ``(0, 1)`` (default) or in ``[0, 1]`` (``open_interval=False``)."""
    where = "(0, 1)" if open_interval else "[0, 1]"
    if not _is_real(value):
        raise InputError(f"{name} must be a probability in {where}, found {describe(value)}")
    v = float(value)
    ok = (0.0 < v < 1.0) if open_interval else (0.0 <= v <= 1.0)
    if not ok:  # NaN fails both comparisons
        raise InputError(f"{name} must be a probability in {where}, found {v!r}")
    if 0.0 < v < np.finfo(float).tiny:  # subnormal: no digits left (secopt.mdp.arrays)
        raise InputError(
            f"{name} must be 0 or at least the smallest normal double 2.2e-308, found {v!r}"
        )
    return v


def choice(value, name: str, choices: Iterable[str]) -> str:
    """One of ``choices`` (strings)."""
    options_ = tuple(choices)
    if not isinstance(value, str) or value not in options_:
        raise InputError(
            f"{name} must be one of {', '.join(repr(c) for c in options_)}, found {describe(value)}"
        )
    return value


def boolean(value, name: str) -> bool:
    """``True`` or ``False`` (Python or numpy bool)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be true or false, found {describe(value)}")
    return bool(value)


def _numbers(value, name: str, what: str) -> np.ndarray:
    """``value`` as a float array if it holds real numbers only (no strings, booleans or
    complex numbers, which ``numpy`` would convert or cast silently)."""
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise InputError(f"{name} must be {what}, found {describe(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be {what}, found {describe(value)}") from None
    if raw.dtype.kind == "c":
        raise InputError(f"{name} must be real, found complex entries {describe(value)}")
    if raw.dtype.kind not in "iuf":
        raise InputError(f"{name} must be {what} (numbers), found {describe(value)}")
    return raw.astype(float)


def array(value, name: str, *, shape: tuple | None = None) -> np.ndarray:
    """A finite real array of ``shape`` (entries ``None`` are free), after python-control's
    ``_check_shape``: the message names the argument, the expected and the found shape.

    Examples
    --------
    >>> array([[1, 2]], "costs['c']", shape=(1, None)).tolist()
    [[1.0, 2.0]]
    """
    arr = _numbers(value, name, "an array of real numbers")
    if shape is not None and (
        arr.ndim != len(shape)
        or any(e is not None and e != f for e, f in zip(shape, arr.shape, strict=True))
    ):
        want = ", ".join("?" if e is None else str(e) for e in shape) + (
            "," if len(shape) == 1 else ""
        )
        raise InputError(f"{name} must have shape ({want}), found {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} must have finite entries, found NaN or inf")
    return arr


def text(value, name: str) -> str:
    """A non-empty string (a metric, action or label name)."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{name} must be a non-empty string, found {describe(value)}")
    return value


def texts(value, name: str) -> tuple[str, ...]:
    """A sequence of non-empty strings (not one string)."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise InputError(f"{name} must be a sequence of names, found {describe(value)}")
    return tuple(text(v, f"{name}[{i}]") for i, v in enumerate(value))


def sparse(value, name: str):
    """A sparse matrix as real float64 CSR (complex refused, other reals cast)."""
    import scipy.sparse as sp  # a sparse input has loaded scipy already

    if value.dtype.kind == "c":
        raise InputError(f"{name} must be real, found a complex sparse matrix")
    if value.dtype.kind not in "iuf":
        raise InputError(f"{name} must hold real numbers, found dtype {value.dtype}")
    return sp.csr_array(value, dtype=np.float64)


def state_mask(value, name: str, size: int) -> np.ndarray:
    """A set of states as a boolean mask of shape ``(size,)``, from that mask or from state
    indices in ``0..size-1`` (possibly none).

    >>> state_mask([2, 0], "until", 4).tolist()
    [True, False, True, False]
    """
    raw = None if isinstance(value, (str, bytes, Mapping)) else np.asarray(value)
    if raw is not None and raw.dtype == bool and raw.shape == (size,):
        return raw.copy()
    mask = np.zeros(size, dtype=bool)
    if (
        raw is None
        or raw.dtype == bool
        or (raw.ndim == 1 and raw.size and raw.dtype.kind not in "iu")
    ):
        raise InputError(
            f"{name} must be a boolean mask of shape ({size},) or state indices, found "
            f"{describe(value)}" + ("" if raw is None else f" of shape {raw.shape}")
        )
    if raw.size:
        mask[indices(value, name, size=size)] = True
    return mask


def indices(value, name: str, *, size: int | None = None) -> np.ndarray:
    """A non-empty 1-D array of integers in ``0..size-1`` (``size`` given) or ``>= 0``."""
    raw = np.asarray(value)
    if raw.ndim != 1 or raw.size == 0 or raw.dtype.kind not in "iu":
        raise InputError(
            f"{name} must be a non-empty 1-D array of integers, found {describe(value)}"
        )
    if raw.min() < 0 or (size is not None and raw.max() >= size):
        top = "" if size is None else f"..{size - 1}"
        raise InputError(
            f"{name} must hold indices in 0{top}, found {int(raw.min())}..{int(raw.max())}"
        )
    return raw.astype(np.int64)


def matrix(value, name: str, *, square: bool = False, shape: tuple | None = None) -> np.ndarray:
    """A finite 2-D float array; scalars become 1x1 and 1-D sequences row vectors.

    ``shape`` entries that are ``None`` are free.

    Examples
    --------
    >>> matrix([1.0, 1.0], "system.C").shape
    (1, 2)
    """
    arr = _numbers(value, name, "a real matrix")
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"{name} must be a non-empty 2-D matrix, found shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must have finite entries, found {describe(arr.tolist())}")
    if square and arr.shape[0] != arr.shape[1]:
        raise InputError(f"{name} must be square, found shape {arr.shape}")
    if shape is not None and any(
        e is not None and e != f for e, f in zip(shape, arr.shape, strict=True)
    ):
        want = "x".join("?" if e is None else str(e) for e in shape)
        raise InputError(f"{name} must be {want}, found {arr.shape[0]}x{arr.shape[1]}")
    return arr


#: a user-given stochastic row sums to one within this many ulps per entry
STOCHASTIC_ULPS = 64


def stochastic(value, name: str, size: int | None = None) -> np.ndarray:
    """A row-stochastic ``size x size`` matrix (any square size if ``size`` is None).

    Entries must lie in [0, 1] and each row sum to one within
    :data:`STOCHASTIC_ULPS` ulps per entry (a scale-aware tolerance that accepts decimal
    input such as ``0.1 + 0.2 + 0.7``); the rows are then normalised exactly.

    Examples
    --------
    >>> stochastic([[0.9, 0.1], [0.3, 0.7]], "channel.transition").sum(axis=1).tolist()
    [1.0, 1.0]
    """
    T = matrix(value, name)
    M = T.shape[0] if size is None else size
    if T.shape != (M, M):
        raise InputError(f"{name} must be {M}x{M}, found {T.shape[0]}x{T.shape[1]}")
    if np.any(T < 0) or np.any(T > 1):
        i, j = np.argwhere((T < 0) | (T > 1))[0]
        raise InputError(
            f"{name}[{i}][{j}] must be a probability in [0, 1], found {float(T[i, j])!r}"
        )
    sums = T.sum(axis=1)
    tol = STOCHASTIC_ULPS * T.shape[1] * np.finfo(float).eps
    bad = np.flatnonzero(np.abs(sums - 1.0) > tol)
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{name} must be row-stochastic: row {i} sums to {float(sums[i])!r}, expected 1 "
            f"(within {tol:.1g})"
        )
    return T / sums[:, None]


def probabilities(value, name: str, shape: tuple[int, int], layout: str) -> np.ndarray:
    """A ``shape`` array of probabilities in [0, 1]; a scalar fills it and, for one row, a
    vector is that row. ``layout`` names the axes in messages (``"[level][channel state]"``).

    Examples
    --------
    >>> probabilities(0.5, "channel.eavesdrop", (1, 2), "per channel state").tolist()
    [[0.5, 0.5]]
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be {layout} probabilities, found {describe(value)}"
        ) from None
    if arr.ndim == 0 or (arr.ndim == 1 and shape[0] == 1 and arr.shape[0] == shape[1]):
        arr = np.broadcast_to(arr, shape)
    if arr.shape != shape:
        want = "x".join(str(e) for e in shape) if shape[0] > 1 else str(shape[1])
        found = "x".join(str(e) for e in arr.shape) or "a scalar"
        raise InputError(f"{name} must be {want} ({layout}), found {found}")
    if not np.all((arr >= 0) & (arr <= 1)):  # NaN fails too
        idx = tuple(np.argwhere(~((arr >= 0) & (arr <= 1)))[0])
        where = "".join(f"[{i}]" for i, e in zip(idx, shape, strict=True) if e > 1)
        raise InputError(
            f"{name}{where} must be a probability in [0, 1], found {float(arr[idx])!r}"
        )
    return np.array(arr, dtype=float)


def mapping(value, name: str) -> Mapping:
    """A mapping (a TOML table or a dict)."""
    if not isinstance(value, Mapping):
        raise InputError(f"{name} must be a table of key = value pairs, found {describe(value)}")
    return value


def instance(value, name: str, cls: type | tuple[type, ...]):
    """``value`` if it is an instance of ``cls``, else an error naming the expected type."""
    if not isinstance(value, cls):
        types = cls if isinstance(cls, tuple) else (cls,)
        expected = " or ".join(t.__name__ for t in types)
        raise InputError(
            f"{name} must be a {expected}, found {type(value).__name__} {describe(value)}"
        )
    return value


def options(given: Mapping, spec: Mapping[str, Callable], where: str) -> dict:
    """Validate keyword options against ``spec`` (option name -> checker taking ``(value, name)``).

    An unknown option is an error naming it and listing the known ones.

    Examples
    --------
    >>> options({"tol": 1e-9}, {"tol": lambda v, n: real(v, n, minimum=0, strict_min=True)}, "rvi")
    {'tol': 1e-09}
    """
    out = {}
    for key, value in given.items():
        if key not in spec:
            known = ", ".join(sorted(spec)) or "none"
            raise InputError(f"{where}: unknown option {key!r}; its options are: {known}")
        out[key] = spec[key](value, f"{where} option {key}")
    return out


def covariance(M: np.ndarray, name: str, *, definite: bool) -> np.ndarray:
    """``M`` symmetric and positive (semi)definite, tested relative to its own scale (so
    ``1e-15 I`` is as definite as ``I``); returns the symmetric part."""
    scale = float(np.max(np.abs(M)))
    if scale == 0.0:
        kind = "definite" if definite else "semidefinite and not zero"
        raise InputError(f"{name} must be positive {kind}, found the zero matrix")
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * scale):
        raise InputError(f"{name} must be symmetric, found {M.tolist()}")
    sym = M / 2 + M.T / 2
    eig = np.linalg.eigvalsh(sym)
    if definite and eig[0] <= SPD_RTOL * eig[-1]:
        raise InputError(
            f"{name} must be positive definite, found smallest eigenvalue {eig[0]:.6g} "
            f"(largest {eig[-1]:.6g})"
        )
    if not definite and (eig[-1] <= 0 or eig[0] < -1e-12 * eig[-1]):
        raise InputError(
            f"{name} must be positive semidefinite, found eigenvalue {eig[0]:.6g} "
            f"(largest {eig[-1]:.6g})"
        )
    return sym
