"""The elapsed-time indicator (secopt/apps/progress.py)."""

import io
import threading
import time

from secopt.apps.progress import working


def test_the_indicator_appears_after_the_delay_and_is_cleared():
    """1.6 s of work with a 0.2 s delay: the description and the elapsed time are drawn
    by the refresh thread (every 0.5 s), the line is blanked at the end, and the thread
    is gone."""
    out = io.StringIO()
    with working("solving (lp)", True, delay=0.2, file=out):
        time.sleep(1.6)
    text = out.getvalue()
    assert "solving (lp): 00:01" in text
    assert text.endswith("\r")
    assert not any(t.name == "secopt-progress" for t in threading.enumerate())


def test_quick_or_disabled_work_shows_nothing():
    out = io.StringIO()
    with working("solving", True, delay=5.0, file=out):
        time.sleep(0.6)
    with working("solving", False, file=out):
        pass
    assert out.getvalue() == ""
