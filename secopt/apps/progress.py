"""Progress on a terminal for work that reports none of its own.

An interior-point solve (Clarabel) has no callback, so :func:`working` shows what is being
done and the elapsed time, refreshed by a background thread (the solver releases the GIL
for most of its run), once the work has taken longer than ``delay`` seconds. The bar is
tqdm's, on stderr, and is cleared when the work ends.
"""

from __future__ import annotations

import contextlib
import sys
import threading

__all__ = ["working"]

#: seconds of work before the indicator appears ("more than a few seconds")
SHOW_AFTER_S = 2.0
_REFRESH_S = 0.5


@contextlib.contextmanager
def working(desc: str, enabled: bool, *, delay: float = SHOW_AFTER_S, file=None):
    """Show ``desc`` and the elapsed time while the block runs, if ``enabled``.

    Examples
    --------
    >>> with working("solving", enabled=False):
    ...     pass
    """
    if not enabled:
        yield
        return
    from tqdm import tqdm

    bar = tqdm(
        total=None,
        desc=desc,
        bar_format="{desc}: {elapsed}",
        delay=delay,
        leave=False,
        file=sys.stderr if file is None else file,
    )
    done = threading.Event()

    def refresh():
        while not done.wait(_REFRESH_S):
            bar.update(0)  # draws the elapsed time once ``delay`` has passed

    thread = threading.Thread(target=refresh, name="secopt-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        bar.close()
