"""LP versus RVI on the paper's information objective, for growing truncation N.

For N in {10, 30, 60, 100, 200} and a few beta, prints the LP and RVI objectives (exact
values of their policies), the LP solver's own value, the relative difference, policy
mismatches on visited states (ties excluded; the cross-check raises on any) and the times.

    python examples/compare_lp_rvi.py [--sizes 10 30 60 100 200] [--betas 0.01 0.05 0.3 0.7]
"""

import argparse
import time

import numpy as np

from secopt import Channel, Objective, System, known_model, solve_lp, solve_rvi
from secopt.solvers.crosscheck import crosscheck


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 60, 100, 200])
    ap.add_argument("--betas", type=float, nargs="+", default=[0.01, 0.05, 0.3, 0.7])
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    print(
        f"{'N':>4} {'beta':>5} {'LP objective':>19} {'RVI objective':>19} {'LP solver value':>17} "
        f"{'rel diff':>8} {'mism':>4} {'ties':>4} {'t_lp':>6} {'t_rvi':>6}"
    )
    for N in args.sizes:
        model = known_model(system, Channel(0.6, 0.6), N)
        for beta in args.betas:
            obj = Objective.information_tradeoff(beta)
            t = time.perf_counter()
            lp = solve_lp(model, obj)
            t_lp = time.perf_counter() - t
            t = time.perf_counter()
            rvi = solve_rvi(model, obj)
            t_rvi = time.perf_counter() - t
            cc = crosscheck(lp, rvi)
            print(
                f"{N:>4} {beta:>5} {lp.objective:>19.15f} {rvi.objective:>19.15f} "
                f"{lp.solver.stats['lp_objective']:>17.12f} {cc.relative_difference:>8.1e} "
                f"{cc.policy_mismatches:>4} {cc.ties:>4} {t_lp:>6.2f} {t_rvi:>6.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
