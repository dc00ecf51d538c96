"""Unknown-eavesdropper belief MDP: enumeration, build, RVI, PI and LP times by N.

"lp states" are the LP's (on the aggregated model of a shorter window when it decided the
answer, secopt.models.unknown.coarsen_unknown); "full lp s" is the LP on the full model
(successive=False), whose policy must be the same.

python benchmarks/unknown.py [--sizes 8 10 12] [--beta 0.05] [--lp-max 12] [--link-sizes 4 5 6]

The second table: the same objective on a Gilbert-Elliott link (three symbols).
"""

import argparse
import time

import numpy as np

from secopt import Channel, MarkovChannel, Objective, System, solve_lp, solve_pi, solve_rvi
from secopt.models.unknown import belief_set, unknown_model


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 10, 12])
    ap.add_argument("--beta", type=float, default=0.05)
    ap.add_argument("--lp-max", type=int, default=12, help="largest N solved by the LP")
    ap.add_argument("--link-sizes", type=int, nargs="+", default=[4, 5, 6])
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    obj = Objective.information_tradeoff(args.beta)
    print(
        f"{'N':>3} {'states':>8} {'lp states':>9} {'enum s':>7} {'build s':>7} {'rvi s':>7} "
        f"{'pi s':>7} {'lp s':>7} {'full lp s':>9} {'objective':>18} {'lp-rvi':>8}"
    )
    solve_lp(unknown_model(system, Channel(0.6, 0.6), 4), obj)  # imports and first calls
    for N in args.sizes:
        t = time.perf_counter()
        belief_set(N, 0.6)
        t_enum = time.perf_counter() - t
        t = time.perf_counter()
        m = unknown_model(system, Channel(0.6, 0.6), N)
        t_build = time.perf_counter() - t
        t = time.perf_counter()
        rvi = solve_rvi(m, obj)
        t_rvi = time.perf_counter() - t
        t = time.perf_counter()
        solve_pi(m, obj)
        t_pi = time.perf_counter() - t
        lp_s, lp_t, full_t, diff = "-", "-", "-", "-"
        if N <= args.lp_max:
            t = time.perf_counter()
            lp = solve_lp(m, obj)
            lp_t = f"{time.perf_counter() - t:.2f}"
            lp_s = lp.solver.stats["lp_states"]
            diff = f"{abs(lp.objective - rvi.objective) / abs(rvi.objective):.1e}"
            t = time.perf_counter()
            full = solve_lp(m, obj, successive=False)
            full_t = f"{time.perf_counter() - t:.2f}"
            if not np.array_equal(full.policy, lp.policy):
                raise SystemExit(f"N = {N}: the full LP's policy differs")
        print(
            f"{N:>3} {m.n_states:>8} {lp_s:>9} {t_enum:>7.3f} {t_build:>7.3f} {t_rvi:>7.3f} "
            f"{t_pi:>7.3f} {lp_t:>7} {full_t:>9} {rvi.objective:>18.15f} {diff:>8}",
            flush=True,
        )
    link_table(system, obj, args.link_sizes)


def link_table(system, obj, sizes):
    """The belief model on a Gilbert-Elliott link (lambda = 0.9, 0.4; lambda_e = 0.6,
    0.2: three symbols, two channel states): build, RVI and the LP, whose Howard steps
    factorise in the model's "rcm" order, beside the same LP in index order."""
    import dataclasses

    link = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.9, 0.4], [0.6, 0.2])
    print()
    print(
        f"{'N':>3} {'states':>8} {'build s':>7} {'rvi s':>7} {'lp s':>7} {'lp, index order s':>18}"
    )
    for N in sizes:
        t = time.perf_counter()
        m = unknown_model(system, link, N)
        t_build = time.perf_counter() - t
        natural = dataclasses.replace(
            m, extensions=(dataclasses.replace(m.extensions[0], lu_ordering="natural"),)
        )
        times = []
        for f, model in ((solve_rvi, m), (solve_lp, m), (solve_lp, natural)):
            t = time.perf_counter()
            f(model, obj)
            times.append(time.perf_counter() - t)
        print(
            f"{N:>3} {m.n_states:>8} {t_build:>7.3f} "
            + " ".join(f"{v:>7.2f}" for v in times[:2])
            + f" {times[2]:>18.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
