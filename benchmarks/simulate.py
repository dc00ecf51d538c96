"""Counter-level Monte Carlo throughput (steps x runs per second) on the paper's example.

python benchmarks/simulate.py
"""

import time
import warnings

import numpy as np

from secopt import Channel, System
from secopt.analysis.simulate import HeavyTailWarning, simulate


def main():
    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(0.6, 0.6)
    print(f"{'runs':>8} {'steps':>9} {'mode':>9} {'seconds':>8} {'steps/s':>10}")
    for runs, steps, mode in (
        (1, 10_000_000, "counters"),
        (8, 200_000, "counters"),
        (10_000, 2_000, "counters"),
        (100_000, 500, "counters"),
        (1_000, 2_000, "full"),
    ):
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HeavyTailWarning)
            simulate(s, ch, 1, steps=steps, runs=runs, seed=1, mode=mode)
        dt = time.perf_counter() - t
        print(f"{runs:>8} {steps:>9} {mode:>9} {dt:>8.2f} {runs * steps / dt:>10.3g}")


if __name__ == "__main__":
    main()
