"""Finite-horizon DP timings on the paper's example (trace objective, beta = 0.7).

python benchmarks/finite.py
"""

import time

import numpy as np

from secopt import Channel, Objective, System, finite_model, solve_dp
from secopt.models.measurement import measurement_model
from secopt.models.measurement_dp import solve_measurement


def main():
    s = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    ch = Channel(0.6, 0.6)
    obj = Objective.trace_tradeoff(0.7)
    print(f"{'case':<34} {'K':>3} {'states':>9} {'build+dp s':>10} {'objective':>16}")
    for K, pat in ((10, "known"), (10, "unknown"), (14, "unknown"), (16, "unknown")):
        t = time.perf_counter()
        m = finite_model(s, ch, K, pat)
        r = solve_dp(m, obj, K)
        dt = time.perf_counter() - t
        label = "estimate, " + ("known" if pat == "known" else "unknown (exact Phi)")
        print(f"{label:<34} {K:>3} {m.n_states:>9} {dt:>10.3f} {r.objective:>16.8f}")
    for pat in ("known", "unknown"):
        for K in (10, 12):
            t = time.perf_counter()
            r = solve_measurement(measurement_model(s, ch, K, pat), obj)
            dt = time.perf_counter() - t
            print(
                f"{'measurement, ' + pat:<34} {K:>3} {4 ** (K - 1):>9} {dt:>10.3f} {r.objective:>16.8f}"
            )


if __name__ == "__main__":
    main()
