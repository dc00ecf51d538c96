"""The serial executor: the interface every parallel loop goes through (base/executor.py)."""

from secopt.base.executor import SERIAL


def _affine(x, *, slope, offset):
    return slope * x + offset


def test_map_keeps_order_and_passes_shared_arguments():
    assert SERIAL.map(_affine, [3, 1, 2], slope=2, offset=1) == [7, 3, 5]
    assert SERIAL.workers == 1


def test_as_completed_yields_each_index_with_its_result():
    got = dict(SERIAL.as_completed(_affine, [5, 6], slope=1, offset=-5))
    assert got == {0: 0, 1: 1}
    with SERIAL as ex:  # a context manager like the Dask executor
        assert ex is SERIAL
