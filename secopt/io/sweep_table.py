"""The table of a sweep: its grid of formulation keys and its resumable output file.

Grid
    Each axis is a formulation key (the dotted keys of ``--set``: ``channel.reception``,
    ``objective.minimize.information``, ``constraint.0.at_most``, ``model.truncation``,
    ``system.A``, ...) with its values: ``start:stop:count`` (evenly spaced, integers when
    both ends are integers and the spacing is whole) or a TOML array. The points are the
    product of the axes, or with ``zip`` the axes paired in order. A point's canonical JSON
    (:func:`point_key`) identifies its row.

Output file
    Rows are written as points finish (a CSV is appended; a Parquet file gets a JSON-lines
    journal ``PATH.partial.jsonl`` that is folded into it at the end or on Ctrl-C). Reading
    the file back gives the rows already computed, by which a rerun resumes. The columns are
    the parameters, then :data:`COLUMNS` (docs/output.md, "Sweep rows"); a user's model
    (``model.builder``) has its own metrics' columns instead of the paper's
    (:func:`columns`).
"""

from __future__ import annotations

import decimal
import itertools
import json
import math
from pathlib import Path

import numpy as np

from secopt.base import outputs, validate
from secopt.base.errors import InputError
from secopt.io.keys import parse_value
from secopt.plant.metrics import METRICS

__all__ = [
    "COLUMNS",
    "columns",
    "cell",
    "result_row",
    "parse_axis",
    "parse_values",
    "grid_points",
    "point_key",
    "SweepTable",
]


#: the columns every row has besides the metrics' (reserved: no metric may take one)
RESERVED = ("point", "status", "objective", "truncated_objective", "boundary_mass",
            "randomized", "thresholds", "method", "solve_time_s", "notes", "error_class",
            "error_message")  # fmt: skip


def columns(metrics=METRICS) -> tuple[str, ...]:
    """The columns of a row after the parameters, for a model with ``metrics``: each
    metric ``m`` has ``m`` and ``m_status``; a metric named like a reserved column or like
    another metric's columns is refused, before any point runs.

    Examples
    --------
    >>> columns(("cost",))[:5]
    ('point', 'status', 'objective', 'cost', 'cost_status')
    >>> columns(("cost", "cost_status"))
    Traceback (most recent call last):
    ...
    secopt.base.errors.InputError: the model's metric 'cost_status' is also the name of a sweep column (metric 'cost' has the columns cost and cost_status); rename it: a sweep's rows have the columns point, status, objective, truncated_objective, boundary_mass, randomized, thresholds, method, solve_time_s, notes, error_class, error_message, and METRIC and METRIC_status for each metric
    """
    owner: dict[str, str] = {}
    for m in metrics:
        for c in (m, f"{m}_status"):
            clash = "a reserved column" if c in RESERVED else owner.get(c)
            if clash is not None:
                what = (
                    clash
                    if clash == "a reserved column"
                    else (f"metric {clash!r} has the columns {clash} and {clash}_status")
                )
                raise InputError(
                    f"the model's metric {m!r} is also the name of a sweep column ({what}); "
                    f"rename it: a sweep's rows have the columns {', '.join(RESERVED)}, and "
                    "METRIC and METRIC_status for each metric"
                )  # fmt: skip
            owner[c] = m
    metric_columns = [c for m in metrics for c in (m, f"{m}_status")]
    return (*RESERVED[:3], *metric_columns, *RESERVED[3:])


#: the columns of a row after the parameters, for the paper's models
COLUMNS = columns()


# ---------------------------------------------------------------- the grid
def parse_axis(text: str) -> tuple[str, list]:
    """``"KEY=VALUES"`` as ``(key, values)`` (module docstring).

    Examples
    --------
    >>> parse_axis("channel.reception=0.5:0.9:5")
    ('channel.reception', [0.5, 0.6, 0.7, 0.8, 0.9])
    >>> parse_axis("model.truncation=[20, 40]")
    ('model.truncation', [20, 40])
    """
    if not isinstance(text, str) or "=" not in text:
        raise InputError(f"--grid must be KEY=VALUES, found {validate.describe(text)}")
    key, raw = (s.strip() for s in text.split("=", 1))
    if not key or not all(key.split(".")):
        raise InputError(f"--grid key {key!r} is malformed")
    return key, parse_values(raw, key)


def parse_values(raw: str, key: str) -> list:
    """``start:stop:count`` or a TOML array (module docstring)."""
    parts = raw.split(":")
    if len(parts) == 3:
        try:
            start, stop = (parse_value(p) for p in parts[:2])
            count = int(parts[2])
        except ValueError:
            count = None
        nums = all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in (start, stop)
        )
        if count is None or count < 1 or not nums:
            raise InputError(
                f"--grid {key}: start:stop:count needs two finite numbers and a count >= 1, "
                f"found {raw!r}"
            )
        if count > MAX_GRID_POINTS:
            raise InputError(
                f"--grid {key}: a count of at most {MAX_GRID_POINTS:,} points per axis, found "
                f"{count:,}"
            )
        whole = isinstance(start, int) and isinstance(stop, int)
        if whole and (count == 1 or (stop - start) % (count - 1) == 0):
            step = 0 if count == 1 else (stop - start) // (count - 1)
            return [start + k * step for k in range(count)]
        # decimal-exact points: 0.3:0.9:3 gives 0.6 as typed, not 0.6000000000000001
        d0, d1 = (decimal.Decimal(p.strip()) for p in parts[:2])
        step = (d1 - d0) / (count - 1) if count > 1 else decimal.Decimal(0)
        return [float(d0 + k * step) for k in range(count)]
    value = parse_value(raw)
    if not isinstance(value, list) or not value:
        raise InputError(
            f"--grid {key}: VALUES must be start:stop:count or a non-empty TOML array, "
            f"found {raw!r}"
        )
    return value


def _round_trip(pd) -> dict:
    """read_csv's exact float parsing: an option before pandas 3, the default since."""
    return {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


#: points per axis, and in the whole grid, at most (a million solves is days of work)
MAX_GRID_POINTS = 1_000_000


def grid_points(axes: dict, zip_axes: bool = False) -> list[dict]:
    """The points of the grid: the product of the axes, or the axes paired (``zip_axes``).

    Examples
    --------
    >>> grid_points({"a": [1, 2], "b": [3, 4]})
    [{'a': 1, 'b': 3}, {'a': 1, 'b': 4}, {'a': 2, 'b': 3}, {'a': 2, 'b': 4}]
    >>> grid_points({"a": [1, 2], "b": [3, 4]}, zip_axes=True)
    [{'a': 1, 'b': 3}, {'a': 2, 'b': 4}]
    """
    validate.mapping(axes, "grid")
    if not axes:
        raise InputError("grid must have at least one axis, found none")
    keys = list(axes)
    values = []
    for k in keys:
        v = axes[k]
        if isinstance(v, str):
            v = parse_values(v, k)
        if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) == 0:
            raise InputError(f"grid axis {k!r} needs a non-empty list of values")
        values.append([_plain(x) for x in v])
    if zip_axes:
        sizes = {len(v) for v in values}
        if len(sizes) != 1:
            raise InputError(
                "--zip pairs the axes in order, so they need the same length, found "
                + ", ".join(f"{k}: {len(v)}" for k, v in zip(keys, values, strict=True))
            )
        combos = list(zip(*values, strict=True))
    elif math.prod(len(v) for v in values) > MAX_GRID_POINTS:
        raise InputError(
            f"the grid has {math.prod(len(v) for v in values):,} points "
            f"({' x '.join(str(len(v)) for v in values)}), more than {MAX_GRID_POINTS:,}"
        )
    else:
        combos = list(itertools.product(*values))
    return [dict(zip(keys, c, strict=True)) for c in combos]


def _plain(v):
    """numpy scalars and arrays as Python values (JSON and TOML friendly)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def point_key(point: dict) -> str:
    """The canonical JSON of a point (rows are matched by it)."""
    return json.dumps(point, sort_keys=True, separators=(",", ":"))


# ---------------------------------------------------------------- the rows
def cell(v):
    """A parameter value as a table cell: scalars as they are, lists as JSON text."""
    return v if isinstance(v, (int, float, str, bool)) else json.dumps(v)


def _num(v):
    return None if v is None else float(v)


def result_row(res) -> dict:
    """The result columns of a sweep row for ``res`` (docs/output.md, "Sweep rows")."""
    row = {
        "status": res.status,
        "objective": _num(res.objective),
        "method": res.method,
        "notes": "; ".join(res.notes),
    }
    status = getattr(res, "metric_status", {})
    for m, v in res.metrics.items():
        row[m] = _num(v)
        row[f"{m}_status"] = status.get(m, "exact")
    truncated = getattr(res, "truncated", None)
    if truncated is not None:
        from secopt.models.results import as_estimation

        est = as_estimation(res)
        row["truncated_objective"] = _num(truncated.objective)
        row["boundary_mass"] = float(est.boundary_mass) if est is not None else 0.0
        row["randomized"] = _randomized(res)
        row["thresholds"] = _thresholds(est) if est is not None else ""
    return row


def _randomized(res) -> str:
    """``"(n, n_e) = (3, 1): transmit 0.42; ..."`` for the randomized states."""
    lay, model = res.model.layout, res.model
    states = res.basis.randomized if res.basis is not None else res.randomized()
    parts = []
    for s in states[:8]:
        probs = ", ".join(
            f"{a} {p:.6g}" for a, p in zip(model.actions, res.policy[s], strict=True) if p > 0
        )
        parts.append(f"{lay.label(int(s))}: {probs}")
    return "; ".join(parts)


def _thresholds(res) -> str:
    """Per channel state, T(n_e) over the visited n_e (at most 20): transmit iff n >= T, the
    convention of ``evaluate --policy threshold:T``."""
    from secopt.analysis.structure import check_thresholds

    lay = res.model.layout
    if lay.names[:2] != ("n", "n_e"):
        return ""
    grid, mass = res.grid(), lay.grid(res.distribution)
    if grid.ndim == 2:
        grid, mass = grid[..., None], mass[..., None]
    out = []
    for c in range(grid.shape[-1]):
        visited = mass[..., c] > 0
        rep = check_thresholds(grid[..., c], visited)
        top = int(np.max(np.flatnonzero(visited.any(axis=0)), initial=0))
        t = " ".join(str(int(v) + 1) for v in rep.n_threshold[: min(top, 19) + 1])
        out.append(f"{lay.value_label('c', c)}: {t}" if "c" in lay.names else t)
    return " | ".join(out)


# ---------------------------------------------------------------- the output file
class SweepTable:
    """Rows already computed and the ones being added (module docstring, "Output file")."""

    def __init__(self, path: str | None, params: list[str], metrics=METRICS):
        self.path = None if path is None else Path(path)
        row_columns = columns(metrics)
        clash = sorted(set(params) & set(row_columns))
        if clash:
            raise InputError(
                f"--grid key {clash[0]!r} is also the name of a column of the rows; sweep "
                "a formulation key (e.g. model.args.NAME) instead"
            )
        self.columns = list(params) + list(row_columns)
        self.rows: dict[str, dict] = {}
        if self.path is None:
            return
        outputs.output_path(str(path), "--out", (".csv", ".parquet"))
        self.parquet = self.path.suffix.lower() == ".parquet"
        self.journal = self.path.with_name(self.path.name + ".partial.jsonl")
        pd = pandas_module()
        if self.path.exists():
            try:
                old = (
                    pd.read_parquet(self.path)
                    if self.parquet
                    else pd.read_csv(self.path, **_round_trip(pd))
                )
            except Exception as exc:  # noqa: BLE001 - any unreadable file is the same error
                raise InputError(
                    f"--out {str(self.path)!r} exists but cannot be read: {exc}"
                ) from None
            if "point" not in old.columns:
                raise InputError(
                    f"--out {str(self.path)!r} is not a secopt sweep (no 'point' column)"
                )
            for rec in old.to_dict("records"):
                self.rows[rec["point"]] = rec
        if self.parquet and self.journal.exists():
            for line in self.journal.read_text().splitlines():
                if line.strip():
                    rec = json.loads(line)
                    self.rows[rec["point"]] = rec

    def add(self, row: dict) -> None:
        self.rows[row["point"]] = row
        if self.path is None:
            return
        if self.parquet:
            with open(self.journal, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(row, default=_json_default) + "\n")
        else:
            pd = pandas_module()
            frame = pd.DataFrame([row]).reindex(columns=self.columns)
            header = not self.path.exists() or self.path.stat().st_size == 0
            frame.to_csv(self.path, mode="a", header=header, index=False)

    def close(self, order=()) -> None:
        """Write the file whole: the rows of ``order`` (point keys) first, in that order,
        then any others it held."""
        if self.path is None:
            return
        pd = pandas_module()
        first = [k for k in order if k in self.rows]
        keys = first + [k for k in self.rows if k not in set(first)]
        frame = pd.DataFrame([self.rows[k] for k in keys]).reindex(columns=self.columns)
        if self.parquet:
            frame.to_parquet(self.path, index=False)
            self.journal.unlink(missing_ok=True)
        else:  # rewritten in grid order (the appends kept it usable meanwhile)
            frame.to_csv(self.path, index=False)


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v).__name__)


def pandas_module():
    try:
        import pandas
    except ImportError:
        raise InputError("sweeps need pandas and pyarrow: pip install 'secopt[sweep]'") from None
    return pandas
