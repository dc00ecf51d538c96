"""Speed and agreement on Markov channels and power levels, beside the i.i.d. model.

For each link (the paper's i.i.d. link; a two-state Gilbert-Elliott link observed
currently and with one step's delay; the same link with three power levels), at N = 100
and the information trade-off with beta in {0.01, 0.05, 0.3, 0.7} (objective plus 0.01 x
energy with levels): the model build, the LP (build + solve + crossover), RVI, the
relative LP - RVI difference and the states where their policies differ.

    python benchmarks/channels.py [--N 100] [--betas 0.01 0.05 0.3 0.7]
"""

import argparse
import time

import numpy as np

from secopt import Channel, Objective, System, known_model, solve_lp, solve_rvi
from secopt.plant.link import MarkovChannel

GE_T = [[0.9, 0.1], [0.3, 0.7]]


def links():
    yield "i.i.d. (paper)", Channel(0.6, 0.6)
    for obs in ("current", "previous"):
        yield f"Gilbert-Elliott, {obs}", MarkovChannel(GE_T, [0.95, 0.3], [0.7, 0.1], observed=obs)
    yield (
        "Gilbert-Elliott, 3 levels",
        MarkovChannel(
            GE_T,
            [[0.6, 0.1], [0.8, 0.3], [0.95, 0.5]],
            [[0.3, 0.05], [0.5, 0.1], [0.7, 0.2]],
            powers=[1.0, 2.0, 4.0],
        ),
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=100)
    ap.add_argument("--betas", type=float, nargs="+", default=[0.01, 0.05, 0.3, 0.7])
    args = ap.parse_args()
    import cvxpy  # noqa: F401  (its first import, about 1 s, is not the LP's time)

    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    betas = "/".join(f"{b:g}" for b in args.betas)
    print(f"LP and RVI times are per beta = {betas}")
    print(
        f"{'link':<27} {'states':>7} {'build s':>8} {'LP s':>24} "
        f"{'RVI s':>24} {'max |LP-RVI|/|LP|':>18} {'mismatches':>10}"
    )
    for name, link in links():
        t = time.perf_counter()
        model = known_model(system, link, args.N)
        t_build = time.perf_counter() - t
        lp_t, rvi_t, diffs, mism = [], [], [], 0
        for beta in args.betas:
            w = {"estimation_error": beta, "information": 1 - beta}
            if "energy" in model.metrics:
                w["energy"] = 0.01
            obj = Objective(w)
            t = time.perf_counter()
            lp = solve_lp(known_model(system, link, args.N), obj)
            lp_t.append(time.perf_counter() - t)
            t = time.perf_counter()
            rvi = solve_rvi(model, obj)
            rvi_t.append(time.perf_counter() - t)
            a, b = lp.truncated.objective, rvi.truncated.objective
            diffs.append(abs(a - b) / abs(a))
            on = lp.distribution > 0
            mism += int(np.sum(lp.policy.argmax(1)[on] != rvi.policy.argmax(1)[on]))
        lp_s = "/".join(f"{v:.2f}" for v in lp_t)
        rvi_s = "/".join(f"{v:.3f}" for v in rvi_t)
        print(
            f"{name:<27} {model.n_states:>7,} {t_build:>8.3f} {lp_s:>24} {rvi_s:>24} "
            f"{max(diffs):>18.1e} {mism:>10d}"
        )


if __name__ == "__main__":
    main()
