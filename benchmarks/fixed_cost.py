"""The fixed cost of a small solve (what a sweep pays per point): solve_rvi, solve_pi and
solve_lp on a prebuilt known-eavesdropper model, with the finisher's parts timed apart.

python benchmarks/fixed_cost.py [--sizes 10 20] [--beta 0.7] [--repeat 30]

Each time is the median of ``--repeat`` solves in this process (the first one, which
imports and warms caches, is dropped). "finish" is the estimation domain's finisher (the
paper's statuses, the untruncated tails and, for a boundary-mass answer, the convergence
check at 2N); "check 2N" is that check alone; "hand RVI" is a bare sparse RVI loop on the
same model to the same span tolerance, the floor any wrapper pays on top of.
"""

import argparse
import statistics
import time
import warnings

import numpy as np

from secopt import Channel, Objective, System, known_model, solve_lp, solve_pi, solve_rvi
from secopt.base.tolerances import RVI_TOL
from secopt.models.annotate import _settled
from secopt.solvers.finish import inner


def _median(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _hand_rvi(model, cost, tol=RVI_TOL, tau=0.1):
    P, A, h = (1 - tau) * model.P, model.n_actions, np.zeros(model.n_states)
    while True:
        q = P @ h + cost
        Th = q.reshape(-1, A).min(axis=1) + tau * h
        d = Th - h
        if d.max() - d.min() <= tol * max(1.0, abs(d.max())):
            return Th
        h = Th - Th[model.start]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20])
    ap.add_argument("--beta", type=float, default=0.7)
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    obj = Objective.information_tradeoff(args.beta)
    print(
        f"{'N':>4} {'states':>6} {'hand RVI':>9} {'rvi':>8} {'rvi bare':>9} {'pi':>8} "
        f"{'lp':>8} {'check 2N':>9}  (ms, medians of {args.repeat})"
    )
    for N in args.sizes:
        row = _row(known_model(system, Channel(0.6, 0.6), N), obj, args.repeat)
        cells = [f"{1e3 * v:>{w}.2f}" for v, w in zip(row, (9, 8, 9, 8, 8, 9), strict=True)]
        print(f"{N:>4} {(N + 1) ** 2:>6} " + " ".join(cells))


def _row(model, obj, repeat: int) -> list[float]:
    cost = model.cost(obj)
    ext = model.extensions[0]
    res = solve_rvi(model, obj)

    def bare():
        with inner():  # the solve without the domain's finisher
            solve_rvi(model, obj)

    return [
        _median(lambda: _hand_rvi(model, cost), repeat),
        _median(lambda: solve_rvi(model, obj), repeat),
        _median(bare, repeat),
        _median(lambda: solve_pi(model, obj), repeat),
        _median(lambda: solve_lp(model, obj), max(5, repeat // 3)),
        _median(lambda: _settled(ext, model, res, obj, ()), repeat),
    ]


if __name__ == "__main__":
    main()
