"""The ``dask.distributed`` executor behind ``--workers`` and ``--scheduler``.

:func:`executor` returns the executor a command asked for (the interface of
:mod:`secopt.base.executor`):

* ``--workers 1``: :data:`~secopt.base.executor.SERIAL`, in this process;
* ``--workers W`` (default: one per core): a ``distributed.LocalCluster`` of ``W`` worker
  processes with one thread each, started on entry and closed on exit;
* ``--scheduler ADDRESS``: a ``distributed.Client`` connected to a running cluster (any
  Dask scheduler: ``dask scheduler`` started by hand, dask-jobqueue on SLURM/PBS,
  Kubernetes); secopt never starts or stops that cluster, and its workers must have
  secopt installed;
* ``client=``: an existing ``Client`` (Python), used as given and left open.

secopt is neither a scheduler nor a worker pool: every task goes through Dask. Workers run
with ``OMP_NUM_THREADS = 1`` (and the BLAS equivalents) so that W workers use W cores.
"""

from __future__ import annotations

import contextlib
import logging
import os

from secopt.base import validate
from secopt.base.errors import ClusterError, InputError
from secopt.base.executor import SERIAL

__all__ = ["DaskExecutor", "executor", "require_distributed", "check_scheduler", "check_workers"]

#: threads of the numerical libraries in each worker process
_SINGLE_THREAD = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "RAYON_NUM_THREADS": "1",
}


def require_distributed():
    """The ``distributed`` module, or an InputError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise InputError(
            "parallel runs need dask.distributed: pip install 'secopt[sweep]'"
        ) from None
    return distributed


class DaskExecutor:
    """Tasks on a Dask cluster (module docstring); a context manager.

    Examples
    --------
    >>> with DaskExecutor(workers=2) as ex:  # doctest: +SKIP
    ...     ex.map(pow, [1, 2, 3], exp=2)
    [1, 4, 9]
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, client=None):
        if sum(x is not None for x in (workers, scheduler, client)) > 1:
            raise InputError("give at most one of workers, scheduler and client")
        if workers is not None:
            workers = check_workers(workers)
        if scheduler is not None:
            scheduler = check_scheduler(scheduler)
        self._workers, self._scheduler, self.client = workers, scheduler, client
        self._own_client = client is None
        self._cluster = None

    @property
    def workers(self) -> int:
        self._connect()
        info = self.client.scheduler_info(n_workers=-1) if self.client is not None else {}
        return max(1, len(info.get("workers", {})))

    def __enter__(self) -> DaskExecutor:
        require_distributed()  # the cluster itself starts with the first task
        return self

    def _connect(self) -> None:
        distributed = require_distributed()
        if self.client is not None:
            return
        if self._scheduler is not None:
            try:
                self.client = distributed.Client(self._scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise InputError(
                    f"--scheduler {self._scheduler}: cannot connect within {CONNECT_TIMEOUT} "
                    f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
                ) from None
            return
        import dask

        if _bootstrapping():  # a worker process importing the user's script: it stops here,
            # in one line (the parent then reports the same advice as a ClusterError)
            raise SystemExit(f"secopt: error: {SCRIPT_GUARD}")
        if _unguarded_script_call():  # refused before any worker starts: older Dask
            # restarts a worker that stops while importing the script, without end
            raise ClusterError(SCRIPT_GUARD)
        n = self._workers or os.cpu_count() or 1
        # no statistical profiler in the workers: it samples every thread every 10 ms
        try:
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                self._cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                    env=_SINGLE_THREAD,
                )
        except RuntimeError as exc:  # "Nanny failed to start": the workers could not start
            raise ClusterError(
                f"the local worker processes did not start ({exc}); {SCRIPT_GUARD}"
            ) from None
        self.client = distributed.Client(self._cluster)

    def __exit__(self, *exc) -> None:
        lost = _lost_errors()
        if self._own_client and self.client is not None:
            with contextlib.suppress(*lost):  # a cluster already gone closes quietly
                self.client.close()
            self.client = None
        if self._cluster is not None:
            with contextlib.suppress(*lost):
                self._cluster.close()
            self._cluster = None

    def _submit(self, fn, items, shared):
        self._connect()
        futures_shared = {  # [v]: a list, tuple or dict is one value, not a collection
            k: self.client.scatter([v], broadcast=True, hash=False)[0] for k, v in shared.items()
        }
        return self.client.map(fn, list(items), pure=False, **futures_shared)

    def map(self, fn, items, **shared) -> list:
        with _cluster_errors():
            futures = self._submit(fn, items, shared)  # connects: self.client exists after it
            return self.client.gather(futures)

    def as_completed(self, fn, items, **shared):
        distributed = require_distributed()
        with _cluster_errors():
            futures = self._submit(fn, items, shared)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            with _cluster_errors():
                for fut in distributed.as_completed(futures):
                    yield index[fut.key], fut.result()
        finally:  # an interrupted loop leaves nothing running
            for f in futures:
                f.cancel()


def _lost_errors() -> tuple[type[BaseException], ...]:
    """Dask's errors for a worker or a connection lost mid-run."""
    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    return (KilledWorker, CommClosedError)


@contextlib.contextmanager
def _cluster_errors():
    """A worker or connection lost mid-run is one :class:`ClusterError` line, not Dask's
    traceback (exit code 4); the task's own errors pass through."""
    lost = _lost_errors()
    try:
        yield
    except lost as exc:
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise ClusterError(
            f"the Dask cluster lost a worker or its connection ({type(exc).__name__}: "
            f"{first}); a worker may have run out of memory: rerun with fewer --workers, "
            "or --workers 1"
        ) from None


#: why local worker processes fail to start from a script without the main guard
SCRIPT_GUARD = (
    "called from a script, secopt.sweep/simulate/frontier with workers > 1 must run under "
    "'if __name__ == \"__main__\":' (each worker process imports the script, as with "
    "multiprocessing and Dask), or pass workers=1"
)


def _bootstrapping() -> bool:
    """Whether this call comes from a spawned child importing the parent's script: the
    script runs there as the module ``__mp_main__`` (multiprocessing's spawn)."""
    import sys

    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_globals.get("__name__") == "__mp_main__":
            return True
        frame = frame.f_back
    return False


def _is_main_guard(node) -> bool:
    """``if __name__ == "__main__":`` (either side of the ``==``)."""
    import ast

    test = node.test if isinstance(node, ast.If) else None
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1):
        return False
    if not isinstance(test.ops[0], ast.Eq):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s.id for s in sides if isinstance(s, ast.Name)]
    texts = [s.value for s in sides if isinstance(s, ast.Constant)]
    return names == ["__name__"] and texts == ["__main__"]


def _unguarded_script_call() -> bool:
    """Whether this call comes from the top level of a script file outside its
    ``if __name__ == "__main__":`` block, so that every spawned worker, which imports the
    script, would make the same call again. Read from the script's syntax tree at the line
    that is running; ``python -c``, stdin, notebooks and a script that cannot be read are
    never refused here (their workers import nothing, or the worker-side check stops them).
    """
    import ast
    import sys

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not path:
        return False
    frame, line = sys._getframe(1), None
    while frame is not None:  # the outermost frame running the script's own top level
        if frame.f_globals is main.__dict__ and frame.f_code.co_name == "<module>":
            line = frame.f_lineno
        frame = frame.f_back
    if line is None:
        return False
    try:
        with open(path, encoding="utf-8") as handle:
            tree = ast.parse(handle.read(), filename=path)
    except (OSError, SyntaxError, ValueError, UnicodeDecodeError):
        return False
    for node in tree.body:
        if _is_main_guard(node):
            first, last = node.body[0].lineno, node.body[-1].end_lineno or node.lineno
            if first <= line <= last:
                return False
    return True


#: how long a connection to ``--scheduler`` may take before it is an error
CONNECT_TIMEOUT = "10s"
#: local worker processes at most per core (each one a Python process of ~150 MB)
MAX_WORKERS_PER_CORE = 8
#: scheduler address schemes secopt connects to without extra configuration
SCHEMES = ("tcp", "ws", "wss")


def check_workers(workers) -> int:
    """``workers`` as an integer from 1 to :data:`MAX_WORKERS_PER_CORE` per core."""
    cores = os.cpu_count() or 1
    return validate.integer(workers, "workers", minimum=1, maximum=MAX_WORKERS_PER_CORE * cores)


def check_scheduler(address) -> str:
    """A Dask scheduler address ``[tcp://]host:port`` (or ``ws://``/``wss://``), checked
    before any connection: the message names the part that is wrong.

    Examples
    --------
    >>> check_scheduler("tcp://127.0.0.1:8786")
    'tcp://127.0.0.1:8786'
    >>> check_scheduler("localhost:notaport")
    Traceback (most recent call last):
    ...
    secopt.base.errors.InputError: --scheduler 'localhost:notaport': the port must be an integer from 1 to 65535, found 'notaport'
    """
    validate.instance(address, "scheduler", str)
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in SCHEMES:
        extra = (
            " (TLS needs a security configuration: connect a distributed.Client yourself and "
            "pass it as client=)"
            if scheme == "tls"
            else ""
        )
        raise InputError(
            f"--scheduler {address!r}: the scheme must be one of {', '.join(SCHEMES)}, found "
            f"{scheme!r}{extra}"
        )
    host, colon, port = rest.rpartition(":")
    if not colon or not host:
        raise InputError(
            f"--scheduler {address!r}: expected [tcp://]HOST:PORT, e.g. tcp://127.0.0.1:8786"
        )
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise InputError(
            f"--scheduler {address!r}: the port must be an integer from 1 to 65535, found {port!r}"
        )
    return f"{scheme}://{host}:{port}"


def executor(workers: int | None = None, scheduler: str | None = None, client=None):
    """The executor for ``--workers`` / ``--scheduler`` / ``client`` (module docstring)."""
    if client is None and scheduler is None and workers is not None:
        workers = check_workers(workers)
        if workers == 1:
            return SERIAL
    if client is not None and not hasattr(client, "scatter"):
        raise InputError(f"client must be a distributed.Client, found {validate.describe(client)}")
    return DaskExecutor(workers=workers, scheduler=scheduler, client=client)
