"""What a report costs beside the solve: ``summary()`` and ``to_dict()`` on a fresh result
(the chain structure, statuses and renderers computed on first use), against the solve.

python benchmarks/report.py [--sizes 100 200] [--beta 0.05] [--method lp]

Each row is one fresh model, solved once; the report's time is its first ``summary()``
plus its first ``to_dict()`` (what `secopt solve --json` pays), then the same pair again
(cached on the result).
"""

import argparse
import time
import warnings

import numpy as np

from secopt import Channel, Objective, System, known_model, solve_lp, solve_rvi


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 200])
    ap.add_argument("--beta", type=float, default=0.05)
    ap.add_argument("--method", choices=("lp", "rvi"), default="lp")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    obj = Objective.information_tradeoff(args.beta)
    solve = solve_lp if args.method == "lp" else solve_rvi
    solve(known_model(system, Channel(0.6, 0.6), 10), obj).to_dict()  # imports, first calls
    print(f"{'N':>4} {'states':>7} {'solve s':>8} {'report s':>9} {'share':>6} {'again s':>8}")
    for N in args.sizes:
        m = known_model(system, Channel(0.6, 0.6), N)
        t = time.perf_counter()
        res = solve(m, obj)
        t_solve = time.perf_counter() - t
        t = time.perf_counter()
        res.summary()
        res.to_dict()
        t_report = time.perf_counter() - t
        t = time.perf_counter()
        res.summary()
        res.to_dict()
        t_again = time.perf_counter() - t
        print(
            f"{N:>4} {m.n_states:>7} {t_solve:>8.3f} {t_report:>9.3f} "
            f"{t_report / t_solve:>6.1%} {t_again:>8.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
