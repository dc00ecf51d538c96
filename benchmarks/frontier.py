"""Time an exact 50-point frontier (E[tr P] vs E[I_e]) at N = 60 on the paper's example.

python benchmarks/frontier.py [--truncation 60] [--points 50]
"""

import argparse
import time

import numpy as np

from secopt import Channel, System, frontier, known_model


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--truncation", type=int, default=60)
    ap.add_argument("--points", type=int, default=50)
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    m = known_model(system, Channel(0.6, 0.6), args.truncation)
    t = time.perf_counter()
    fr = frontier(m, "estimation_error", "information", points=args.points)
    dt = time.perf_counter() - t
    print(f"{'N':>4} {'points':>6} {'vertices':>8} {'x range':>22} {'time s':>7}")
    print(
        f"{args.truncation:>4} {len(fr.points):>6} {len(fr.vertices):>8} "
        f"{fr.points[0, 0]:>10.4f}..{fr.points[-1, 0]:<10.4f} {dt:>7.2f}"
    )


if __name__ == "__main__":
    main()
