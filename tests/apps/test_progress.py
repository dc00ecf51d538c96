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


def test_the_solve_indicator_names_the_method_the_registry_runs(monkeypatch):
    """On a terminal the line names the method that will run: the file's, the LP by
    default, RVI when the model is past the LP's limit (229,362 states at N = 13 for the
    unknown eavesdropper, secopt.solvers.registry.LP_MAX_STATES = 150,000)."""
    import dataclasses
    import sys

    import secopt.apps.progress as progress
    from secopt import load
    from secopt.apps.cli import _working
    from tests.helpers import FORMULATIONS

    seen = []
    monkeypatch.setattr(progress, "working", lambda desc, enabled: seen.append(desc))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    known = load(FORMULATIONS / "paper-infinite-information-known.toml")  # method "all"
    big = load(FORMULATIONS / "paper-infinite-information-unknown.toml", ["model.truncation=13"])
    small = f"{(known.truncation + 1) ** 2:,} states"  # (N + 1)^2 counter pairs
    _working(known, None)
    _working(known, "rvi")
    _working(dataclasses.replace(known, method=None), None)
    _working(dataclasses.replace(big, method=None), None)
    assert seen == [
        f"secopt: solving (all, {small})",
        f"secopt: solving (rvi, {small})",
        f"secopt: solving (lp, {small})",
        "secopt: solving (rvi, 229,362 states)",  # (N + 1)(2^(N + 1) - 1) at N = 13
    ]
