"""A small design table: budget -> optimal schedule, metrics and shadow price.

For budgets on E[tr P], minimise the information leaked to the eavesdropper (known
eavesdropper, paper's example, N = 60). Each row is an exact constrained optimum: a basic
policy randomizing in one state, its metrics, the multiplier (shadow price of the
budget) and the duality gap certified by policy iteration on the Lagrangian.

    python examples/constrained_design.py [--budgets 4.6 5 6 8 12]
"""

import argparse
import warnings

import numpy as np

from secopt import Channel, Constraint, Objective, Problem, System, TruncationWarning


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budgets", type=float, nargs="+", default=[4.6, 5.0, 6.0, 8.0, 12.0])
    ap.add_argument("--truncation", type=int, default=60)
    args = ap.parse_args()
    system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]])
    base = Problem(
        system, Channel(0.6, 0.6), Objective({"information": 1.0}), truncation=args.truncation
    )
    print(
        f"{'E[tr P] <=':>10} {'E[I_e]':>12} {'E[tr P]':>12} {'E[nu]':>8} {'multiplier':>11} "
        f"{'randomized at, transmit probability':>40} {'wait states':>11} {'duality gap':>11}"
    )
    for b in args.budgets:
        p = base.replace(constraints=(Constraint("estimation_error", at_most=b),))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TruncationWarning)
            r = p.solve()
        lay = r.model.layout
        rnd = (
            "; ".join(
                f"{lay.label(s)}, {r.transmit_probability[s]:.6f}" for s in r.basis.randomized
            )
            or "deterministic"
        )
        visited = r.distribution > 0
        waits = int(np.sum(visited & (r.transmit_probability < 0.5)))
        mu = r.bounds[0].multiplier
        print(
            f"{b:>10g} {r.metrics['information']:>12.8f} {r.metrics['estimation_error']:>12.8f} "
            f"{r.metrics['transmission_rate']:>8.5f} {mu:>11.6f} {rnd:>40} {waits:>11d} "
            f"{r.certificate.gap:>11.1e}"
        )


if __name__ == "__main__":
    main()
