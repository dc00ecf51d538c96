"""secopt's default on large sparse random models against lean hand-written value iteration.

Run: python benchmarks/sparse_users.py [--sizes 1000,10000,100000]

Models: S states x 4 actions, 6 random successors per pair, random costs in [0, 1)
(seeded). For each size and criterion (average cost; discounted at 0.99), one row: the
process CPU time of ``secopt.solve(model, objective)`` with no options (build excluded),
that of a lean numpy/scipy value iteration (relative VI with the span rule to 1e-12 for
the average; VI to a Bellman residual of 1e-12 (1 - beta) for the discounted), their
ratio, and the relative difference of the two answers at the start state. Issue 39's
table. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from secopt import MDP, Objective, solve  # noqa: E402
from tests.textbook import random_sparse  # noqa: E402


def hand_rvi(P, c, A, tol=1e-12):
    S = P.shape[1]
    h = np.zeros(S)
    while True:
        q = (c + P @ h).reshape(S, A).min(axis=1)
        diff = q - h
        if np.ptp(diff) < tol:
            return 0.5 * (diff.max() + diff.min())
        h = q - q[0]


def hand_vi(P, c, A, beta, tol=1e-12):
    S = P.shape[1]
    v = np.zeros(S)
    while True:
        new = (c + beta * (P @ v)).reshape(S, A).min(axis=1)
        if np.max(np.abs(new - v)) < tol * (1 - beta):
            return new[0]
        v = new


def cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    sizes = [int(s) for s in ap.parse_args(argv).sizes.split(",")]
    print(f"{'states':>8} {'criterion':<12} {'secopt s':>9} {'hand s':>8} {'ratio':>7} "
          f"{'method':<6} {'rel. diff':>9}")  # fmt: skip
    for S in sizes:
        P, c, A = random_sparse(S)
        m = MDP.from_pairs(np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": c})
        o = Objective({"cost": 1.0})
        cases = (
            ("average", {}, functools.partial(hand_rvi, P, c, A)),
            ("disc. 0.99", {"discount": 0.99}, functools.partial(hand_vi, P, c, A, 0.99)),
        )
        for name, kw, hand in cases:
            t_s, res = cpu(functools.partial(solve, m, o, **kw))
            t_h, ref = cpu(hand)
            ours = res.objective if not kw else float(res.values[0])
            diff = abs(ours - ref) / abs(ref)
            print(f"{S:>8} {name:<12} {t_s:>9.3f} {t_h:>8.3f} {t_s / t_h:>7.2f} "
                  f"{res.method:<6} {diff:>9.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
