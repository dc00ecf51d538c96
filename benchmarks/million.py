"""The default on a 1,000,000-state sparse model: wall time, CPU time and peak memory.

Run: python benchmarks/million.py [--states 1000000]

Model: S states x 4 actions, 6 random successors per pair, costs in [0, 1) (seeded,
tests.textbook.random_sparse), built by ``MDP.from_pairs``; then ``secopt.solve(model,
objective)`` with no options (average cost), and a lean hand RVI for the ratio. Prints
the build and solve times, the route, the gain bracket's width, the agreement with the
hand RVI and the process's peak resident memory (``ru_maxrss``). Issue 39's scale target:
at most 60 s wall and 4 GiB. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from secopt import MDP, Objective, solve  # noqa: E402
from tests.textbook import random_sparse  # noqa: E402


def hand_rvi(P, c, A, tau=0.1, tol=1e-12):
    S = P.shape[1]
    Pa = (1 - tau) * P
    h = np.zeros(S)
    while True:
        Th = (c + Pa @ h).reshape(S, A).min(axis=1) + tau * h
        D = Th - h
        if D.max() - D.min() < tol * max(1.0, abs(D.max())):
            return 0.5 * (D.max() + D.min())
        h = Th - Th[0]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=1_000_000)
    S = ap.parse_args(argv).states
    t0 = time.perf_counter()
    P, c, A = random_sparse(S)
    m = MDP.from_pairs(np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": c})
    build = time.perf_counter() - t0
    w0, c0 = time.perf_counter(), time.process_time()
    res = solve(m, Objective({"cost": 1.0}))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    w1, c1 = time.perf_counter(), time.process_time()
    ref = hand_rvi(P, c, A)
    hand_wall, hand_cpu = time.perf_counter() - w1, time.process_time() - c1
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB
    lo, hi = res.solver.stats.get("gain_bracket", [res.objective, res.objective])
    print(f"states {S:,} x {A} actions, {P.nnz:,} transitions; build {build:.1f} s")
    print(f"secopt default: {wall:.1f} s wall, {cpu:.1f} s CPU, method {res.method}")
    print(f"  route: {res.solver.route}")
    print(f"  gain {res.objective:.15g}, bracket width {hi - lo:.1e}")
    print(f"hand RVI: {hand_wall:.1f} s wall, {hand_cpu:.1f} s CPU (ratio {cpu / hand_cpu:.2f}); "
          f"agreement {abs(res.objective - ref) / abs(ref):.1e}")  # fmt: skip
    print(f"peak resident memory {peak:.2f} GiB")


if __name__ == "__main__":
    main()
