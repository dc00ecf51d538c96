"""Timings of secopt.solve on users' models: every criterion and method, and their agreement.

Run: python benchmarks/own_models.py

Models: the 51-state service queue (3 actions), random dense models in the manner of
pymdptoolbox's rand(S, A) at S = 100 and 250 (5 actions; dense: S * S * 5 non-zeros), machine replacement with a
downtime budget. Prints one row per (model, criterion, method): the best of three wall
times and the objective, and the largest relative difference between the methods of a
criterion. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import functools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from secopt import Constraint, Objective, solve  # noqa: E402
from tests.textbook import machine_replacement, mdptoolbox_rand, service_queue  # noqa: E402


def best_of(fn, repeat=3):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    cases = [
        ("queue S=51 A=3", service_queue(), Objective({"cost": 1.0}), ()),
        ("rand S=100 A=5", mdptoolbox_rand(100, 5, 0)[0], Objective({"reward": -1.0}), ()),
        ("rand S=250 A=5", mdptoolbox_rand(250, 5, 1)[0], Objective({"reward": -1.0}), ()),
        (
            "machine S=4, downtime <= 0.1",
            machine_replacement(),
            Objective({"cost": 1.0}),
            (Constraint("downtime", at_most=0.1),),
        ),
    ]
    criteria = [
        ("average", {}, ("pi", "lp", "rvi")),
        ("discounted 0.95", {"discount": 0.95}, ("pi", "lp", "vi")),
        ("horizon 50", {"horizon": 50}, ("dp",)),
    ]
    print(f"{'model':<30s} {'criterion':<16s} {'method':<6s} {'time':>10s}  objective")
    for name, model, obj, cons in cases:
        for crit, kw, methods in criteria:
            if cons and "horizon" in kw:
                continue
            values = []
            for method in methods if not cons else ("lp",):
                run = functools.partial(solve, model, obj, cons, method=method, **kw)
                t, r = best_of(run)
                values.append(r.objective)
                print(f"{name:<30s} {crit:<16s} {method:<6s} {t * 1e3:8.1f} ms  {r.objective:.15g}")
            spread = np.ptp(values) / max(1.0, abs(values[0]))
            if len(values) > 1:
                print(f"{'':<30s} {crit:<16s} {'agree':<6s} {'':>10s}  rel. spread {spread:.1e}")


if __name__ == "__main__":
    main()
