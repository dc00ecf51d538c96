"""The sweep's grid and its resumable output file (secopt/io/sweep_table.py)."""

import json

import numpy as np
import pytest

from secopt.base.errors import InputError
from secopt.io.sweep_table import SweepTable, grid_points, parse_axis, point_key


def test_start_stop_count_is_evenly_spaced():
    """0.5:0.9:5 has spacing (0.9 - 0.5)/4 = 0.1; 20:40:3 spacing 10, kept as integers."""
    key, values = parse_axis("channel.reception=0.5:0.9:5")
    assert key == "channel.reception"
    assert np.allclose(values, [0.5, 0.6, 0.7, 0.8, 0.9], rtol=0, atol=1e-15)
    assert parse_axis("model.truncation=20:40:3")[1] == [20, 30, 40]
    assert all(type(v) is int for v in parse_axis("model.truncation=20:40:3")[1])
    # spacing 5/2 is not whole: floats
    assert parse_axis("model.truncation=20:25:3")[1] == [20.0, 22.5, 25.0]


def test_toml_array_values():
    assert parse_axis("system.A=[[[1.1]], [[1.2]]]")[1] == [[[1.1]], [[1.2]]]
    assert parse_axis('solve.method=["lp", "rvi"]')[1] == ["lp", "rvi"]


@pytest.mark.parametrize(
    "text, named",
    [
        ("channel.reception", "KEY=VALUES"),
        ("=1:2:3", "malformed"),
        ("a..b=1:2:3", "malformed"),
        ("a=1:2:0", "a"),
        ("a=x:2:3", "a"),
        ("a=1:2:z", "a"),
        ("a=[]", "a"),
        ("a=0.5", "a"),
        ("a=[1, 2", "a"),
    ],
)
def test_bad_axis_names_the_axis(text, named):
    with pytest.raises(InputError, match=named):
        parse_axis(text)


def test_product_and_zip():
    axes = {"a": [1, 2, 3], "b": [10, 20, 30]}
    assert len(grid_points(axes)) == 9
    assert grid_points(axes, zip_axes=True) == [{"a": i, "b": 10 * i} for i in (1, 2, 3)]
    with pytest.raises(InputError, match="same length.*a: 2, b: 3"):
        grid_points({"a": [1, 2], "b": [1, 2, 3]}, zip_axes=True)
    with pytest.raises(InputError, match="at least one axis"):
        grid_points({})
    with pytest.raises(InputError, match="'a'"):
        grid_points({"a": []})


def test_point_key_ignores_order_and_numpy_types():
    a = grid_points({"x": np.array([0.5]), "y": [np.int64(3)]})[0]
    assert point_key(a) == point_key({"y": 3, "x": 0.5})
    assert json.loads(point_key(a)) == {"x": 0.5, "y": 3}


def _row(point, status="optimal"):
    return {**point, "point": point_key(point), "status": status, "objective": 1.5}


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_rows_survive_a_restart(tmp_path, suffix):
    """Rows added, then the table reopened before close (a Ctrl-C or a crash): the rows come back."""
    path = tmp_path / f"out{suffix}"
    table = SweepTable(str(path), ["a"])
    for a in (1, 2):
        table.add(_row({"a": a}))
    again = SweepTable(str(path), ["a"])
    assert set(again.rows) == {point_key({"a": 1}), point_key({"a": 2})}
    again.add(_row({"a": 3}, "error"))
    again.close()
    final = SweepTable(str(path), ["a"])
    assert {r["status"] for r in final.rows.values()} == {"optimal", "error"}
    assert not (tmp_path / f"out{suffix}.partial.jsonl").exists()


def test_bad_output_paths(tmp_path):
    with pytest.raises(InputError, match=r"--out must end in \.csv or \.parquet"):
        SweepTable(str(tmp_path / "x.txt"), ["a"])
    with pytest.raises(InputError, match="does not exist"):
        SweepTable(str(tmp_path / "missing" / "x.csv"), ["a"])
    other = tmp_path / "other.csv"
    other.write_text("u,v\n1,2\n")
    with pytest.raises(InputError, match="not a secopt sweep"):
        SweepTable(str(other), ["a"])
    garbage = tmp_path / "bad.parquet"
    garbage.write_bytes(b"\x00\x01 not parquet")
    with pytest.raises(InputError, match="cannot be read"):
        SweepTable(str(garbage), ["a"])
