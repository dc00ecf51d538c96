"""Speed and accuracy of secopt's LP and RVI against the peers a user would pick instead.

Prints one table row per truncation N on the paper's information objective (beta given):
model build time, secopt LP (scaled dual, Clarabel, + crossover), secopt RVI (iterations
only; "rvi+eval" adds the exact evaluation of its policy), and when installed
pymdptoolbox's RelativeValueIteration and scipy's HiGHS on the plain occupation LP, with
their relative errors against secopt's exact value and the time ratio peer / secopt.

    python benchmarks/solvers.py [--beta 0.05] [--sizes 10 30 60 100 200] [--no-peers]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import scipy.sparse as sp

from secopt import Channel, Objective, System, known_model, solve_lp, solve_rvi


def plain_highs(model, cost):
    from scipy.optimize import linprog

    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    A_eq = sp.vstack([E - model.P.T, sp.csr_array(np.ones((1, L)))]).tocsr()
    b_eq = np.r_[np.zeros(S), 1.0]
    t = time.perf_counter()
    r = linprog(cost, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return (r.fun if r.status == 0 else np.nan), time.perf_counter() - t, r.message.split(".")[0]


def mdptoolbox_rvi(model, cost):
    import mdptoolbox.mdp

    S = model.n_states
    P = [sp.csr_matrix(model.P[a::2]) for a in range(2)]
    R = -cost.reshape(S, 2)
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = mdptoolbox.mdp.RelativeValueIteration(P, R, epsilon=1e-10, max_iter=20_000)
        r.run()
    return -float(r.average_reward), time.perf_counter() - t, f"{r.iter} it"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--beta", type=float, default=0.05)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 60, 100, 200])
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument(
        "--peer-max-n",
        type=int,
        default=100,
        help="largest N for the peers (pymdptoolbox takes minutes beyond 100)",
    )
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    obj = Objective.information_tradeoff(args.beta)
    print(f"paper example, information objective beta={args.beta}, lambda=lambda_e=0.6")
    hdr = (
        f"{'N':>4} {'states':>7} {'build':>7} {'lp':>7} {'lp_solve':>8} {'rvi':>7} "
        f"{'rvi+eval':>8} {'lp-rvi':>8} | {'highs':>7} {'err':>8} {'x':>6} | {'mdptb':>7} {'err':>8} {'x':>6}"
    )
    print(hdr)
    print("-" * len(hdr))
    for N in args.sizes:
        t = time.perf_counter()
        m = known_model(system, Channel(0.6, 0.6), N)
        t_build = time.perf_counter() - t
        t = time.perf_counter()
        lp = solve_lp(m, obj)
        t_lp = time.perf_counter() - t + t_build
        t = time.perf_counter()
        rvi = solve_rvi(m, obj)
        t_rvi_all = time.perf_counter() - t
        t_rvi = rvi.solver.solve_time_s
        exact = rvi.objective
        rel = abs(lp.objective - exact) / abs(exact)
        row = (
            f"{N:>4} {m.n_states:>7} {t_build:>7.3f} {t_lp:>7.3f} {lp.solver.solve_time_s:>8.3f} "
            f"{t_rvi:>7.4f} {t_rvi_all:>8.4f} {rel:>8.1e} |"
        )
        if args.no_peers or N > args.peer_max_n:
            print(row)
            continue
        c = m.cost(obj)
        try:
            v, tt, msg = plain_highs(m, c)
            row += f" {tt:>7.3f} {abs(v - exact) / abs(exact):>8.1e} {tt / t_lp:>6.1f} |"
        except Exception as exc:  # peer failure is data, not a crash
            row += f" {'fail':>7} {type(exc).__name__[:8]:>8} {'':>6} |"
        try:
            v, tt, msg = mdptoolbox_rvi(m, c)
            row += f" {tt:>7.3f} {abs(v - exact) / abs(exact):>8.1e} {tt / t_rvi:>6.1f}"
        except ImportError:
            row += f" {'n/a':>7}"
        except Exception as exc:
            row += f" {'fail':>7} {type(exc).__name__[:8]:>8}"
        print(row, flush=True)
    print(
        "times in seconds; lp = build + scaled LP + crossover + exact evaluation; rvi = iterations;"
    )
    print("err = relative error against secopt's exact value; x = peer time / secopt time")


if __name__ == "__main__":
    main()
