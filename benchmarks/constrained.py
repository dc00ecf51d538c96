"""Time of constrained designs with one and with two active budgets (known eavesdropper).

Minimise E[tr P] subject to E[I_e] <= 0.5 nats (one budget), then also to a transmission
rate 0.1-2% below that optimum's (two budgets, both active; the factor is the first of
0.999, 0.998, 0.995, 0.99, 0.98 that keeps both active). Prints build, LP
(warm start), dual ascent + restricted simplex and certificate times, the number of
randomized states, the duality gap and the oracle calls.

    python benchmarks/constrained.py [--sizes 60 100]
"""

import argparse
import time
import warnings

import numpy as np

from secopt import Channel, Constraint, Objective, System, known_model, solve_lp
from secopt.solvers.average.cmdp import dual_ascent


def _timed(f, *a, **k):
    t = time.perf_counter()
    out = f(*a, **k)
    return out, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[60, 100])
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    obj = Objective({"estimation_error": 1.0})
    calls = {"n": 0}
    real = dual_ascent._oracle

    def counting(*a, **k):
        calls["n"] += 1
        return real(*a, **k)

    dual_ascent._oracle = counting
    print(
        f"{'N':>4} {'budgets':>7} {'active':>6} {'total s':>8} {'LP s':>6} {'oracles':>7} {'randomized':>10} {'gap':>8}"
    )
    for N in args.sizes:
        m, t_build = _timed(known_model, system, Channel(0.6, 0.6), N)
        one = [Constraint("information", at_most=0.5)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            calls["n"] = 0
            r1, t1 = _timed(solve_lp, m, obj, one)
            n1 = calls["n"]
            rate = r1.truncated.metrics["transmission_rate"]
            for factor in (0.999, 0.998, 0.995, 0.99, 0.98):  # binds, and keeps both active
                two = one + [Constraint("transmission_rate", at_most=factor * rate)]
                calls["n"] = 0
                r2, t2 = _timed(solve_lp, m, obj, two)
                n2 = calls["n"]
                if all(b.active for b in r2.bounds):
                    break
        for k, r, t, n in ((1, r1, t1, n1), (2, r2, t2, n2)):
            lp = r.solver.stats.get("total_time_s", 0.0)
            active = sum(b.active for b in r.bounds)
            print(
                f"{N:>4} {k:>7} {active:>6} {t + t_build:>8.2f} {lp:>6.2f} {n:>7} "
                f"{r.randomized_states:>10} {r.certificate.gap:>8.1e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
