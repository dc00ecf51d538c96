"""Counter-level Monte Carlo throughput (steps x runs per second) on the paper's example,
on its i.i.d. link and on a Gilbert-Elliott link (threshold 1 in the good state, 2 in the
bad one).

python benchmarks/simulate.py

Each row is the second of two identical runs (the first also builds the system's
counter tables, a one-time cost per system and horizon). The second table runs the same i.i.d. threshold schedule through a minimal numpy loop
(counters vectorised over runs, one uniform draw per outcome, running sums of the four
metrics; no batches, streams or intervals) in the same process, and prints secopt's
throughput as a ratio of it.
"""

import time
import warnings

import numpy as np

from secopt import Channel, MarkovChannel, System
from secopt.analysis.simulate import HeavyTailWarning, simulate


def main():
    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    iid = Channel(0.6, 0.6)
    ge = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.5], [0.7, 0.4])
    print(f"{'link':>7} {'runs':>8} {'steps':>9} {'mode':>9} {'seconds':>8} {'steps/s':>10}")
    for name, ch, policy, runs, steps, mode in (
        ("i.i.d.", iid, 1, 1, 10_000_000, "counters"),
        ("i.i.d.", iid, 1, 8, 200_000, "counters"),
        ("i.i.d.", iid, 1, 10_000, 2_000, "counters"),
        ("i.i.d.", iid, 1, 100_000, 500, "counters"),
        ("i.i.d.", iid, 1, 1_000, 2_000, "full"),
        ("Markov", ge, (1, 2), 10_000, 2_000, "counters"),
        ("Markov", ge, (1, 2), 100_000, 500, "counters"),
        ("Markov", ge, (1, 2), 1_000, 2_000, "full"),
    ):
        for _ in range(2):  # the second run: the first also builds the system's tables
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", HeavyTailWarning)
                simulate(s, ch, policy, steps=steps, runs=runs, seed=1, mode=mode)
            dt = time.perf_counter() - t
        print(f"{name:>7} {runs:>8} {steps:>9} {mode:>9} {dt:>8.2f} {runs * steps / dt:>10.3g}")
    print()
    print(f"{'runs':>8} {'steps':>7} {'secopt steps/s':>15} {'minimal numpy':>14} {'ratio':>6}")
    for runs, steps in ((10_000, 2_000), (100_000, 500)):
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HeavyTailWarning)
            simulate(s, iid, 1, steps=steps, runs=runs, seed=1)
        ours = runs * steps / (time.perf_counter() - t)
        t = time.perf_counter()
        minimal_numpy(s, 0.6, 0.6, 1, runs, steps, seed=1)
        theirs = runs * steps / (time.perf_counter() - t)
        print(f"{runs:>8} {steps:>7} {ours:>15.3g} {theirs:>14.3g} {ours / theirs:>6.2f}")


def minimal_numpy(system, lam, lam_e, T, runs, steps, seed):
    """What a user writes by hand: "transmit iff n >= T" on the i.i.d. link, counters for
    all runs at once, the long-run averages of the four metrics (no intervals)."""
    chain = system.chain(steps + 2)
    tr = chain.trace
    half = 0.5 * (chain.logdet - chain.logdet[0])
    rng = np.random.default_rng(seed)
    n = np.zeros(runs, dtype=np.int64)
    e = np.zeros(runs, dtype=np.int64)
    sums = np.zeros(4)
    for _ in range(steps):
        u = rng.random((2, runs))
        nu = n >= T
        rec = nu & (u[0] < lam)
        eav = nu & (u[1] < lam_e)
        sums[2] += half[e + 1][eav].sum()
        n = np.where(rec, 0, n + 1)
        e = np.where(eav, 0, e + 1)
        sums[0] += tr[n].sum()
        sums[1] += tr[e].sum()
        sums[3] += nu.sum()
    return sums / (runs * steps)


if __name__ == "__main__":
    main()
