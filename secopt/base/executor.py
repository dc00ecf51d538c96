"""Where independent tasks run: the interface every parallel loop of secopt goes through.

An *executor* has ``workers`` and two methods:

``map(fn, items, **shared)``
    ``[fn(item, **shared) for item in items]``, in order;
``as_completed(fn, items, **shared)``
    yields ``(index, fn(items[index], **shared))`` as tasks finish.

``shared`` are large arguments common to every task (a model): a distributed executor
sends them to each worker once. :class:`SerialExecutor` runs everything in this process and
is the default everywhere; :class:`secopt.apps.executor.DaskExecutor` runs the same calls on
a ``dask.distributed`` cluster. ``fn`` must be a module-level function (picklable).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

__all__ = ["SerialExecutor", "SERIAL"]


class SerialExecutor:
    """Run the tasks here, one after the other (module docstring).

    Examples
    --------
    >>> SERIAL.map(pow, [1, 2, 3], exp=2)
    [1, 4, 9]
    """

    workers = 1

    def map(self, fn: Callable, items: Iterable, **shared) -> list:
        return [fn(item, **shared) for item in items]

    def as_completed(self, fn: Callable, items: Iterable, **shared) -> Iterator[tuple[int, object]]:
        for i, item in enumerate(items):
            yield i, fn(item, **shared)

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        return None


#: the default executor
SERIAL = SerialExecutor()
