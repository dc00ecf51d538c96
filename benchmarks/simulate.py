"""Counter-level Monte Carlo throughput (steps x runs per second) on the paper's example,
on its i.i.d. link and on a Gilbert-Elliott link (threshold 1 in the good state, 2 in the
bad one).

python benchmarks/simulate.py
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
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HeavyTailWarning)
            simulate(s, ch, policy, steps=steps, runs=runs, seed=1, mode=mode)
        dt = time.perf_counter() - t
        print(f"{name:>7} {runs:>8} {steps:>9} {mode:>9} {dt:>8.2f} {runs * steps / dt:>10.3g}")


if __name__ == "__main__":
    main()
