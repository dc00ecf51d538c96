"""Your own MDP and CMDP with secopt: machine replacement and admission control.

Run: python examples/own_cmdp.py

1. Machine replacement (4 wear levels, keep or repair) with the metrics "cost" and
   "downtime": average cost by policy iteration, the LP and RVI (they agree), the
   discounted criterion, a finite horizon, and a budget on the downtime.
2. Admission control: minimise the mean queue length subject to a throughput of at least
   0.45; the optimum randomizes at one queue length (Altman 1999, ch. 5), and the
   multiplier is the price of throughput.

The page docs/own-models.md walks through the same code.
"""

import numpy as np

from secopt import MDP, Constraint, Objective, solve


def machine_replacement(wear: int = 4, repair: float = 6.0) -> MDP:
    """Wear 0..wear-1; keeping costs wear^2 and wears the machine by one with probability
    1/2; repairing costs ``repair`` and restores wear 0 (a step of downtime)."""
    keep = np.zeros((wear, wear))
    for s in range(wear):
        keep[s, s] += 0.5
        keep[s, min(s + 1, wear - 1)] += 0.5
    repair_to_new = np.zeros((wear, wear))
    repair_to_new[:, 0] = 1.0
    cost = np.column_stack([np.arange(wear) ** 2.0, np.full(wear, repair)])
    downtime = np.column_stack([np.zeros(wear), np.ones(wear)])
    return MDP.from_arrays(
        [keep, repair_to_new], {"cost": cost, "downtime": downtime}, actions=("keep", "repair")
    )


def admission_control(B: int = 10, arrival: float = 0.5, service: float = 0.6) -> MDP:
    """Queue 0..B; an arrival (probability ``arrival``) is admitted or rejected, a service
    completes with probability ``service``."""
    S = B + 1
    P = np.zeros((2, S, S))
    throughput = np.zeros((S, 2))
    for q in range(S):
        for a in (0, 1):
            admit = arrival if (a == 1 and q < B) else 0.0
            dep = service if q > 0 else 0.0
            P[a, q, min(q + 1, B)] += admit * (1 - dep)
            P[a, q, max(q - 1, 0)] += dep * (1 - admit)
            P[a, q, q] += 1 - admit * (1 - dep) - dep * (1 - admit)
            throughput[q, a] = admit
    queue = np.repeat(np.arange(S, dtype=float)[:, None], 2, axis=1)
    return MDP.from_arrays(
        P, {"queue": queue, "throughput": throughput}, actions=("reject", "admit")
    )


def main() -> None:
    m = machine_replacement()
    cost = Objective({"cost": 1.0})
    print("== machine replacement, average cost: every method")
    for method in ("pi", "lp", "rvi"):
        r = solve(m, cost, method=method)
        print(f"  {method:>3s}: gain {r.objective:.15g}")
    print(solve(m, cost).summary())

    print("\n== discounted (beta = 0.9) and a 5-step horizon")
    d = solve(m, cost, discount=0.9)
    print("  values:", np.round(d.values, 6).tolist())
    f = solve(m, cost, horizon=5)
    print("  5-step total from new:", round(f.objective, 6))

    print("\n== a budget: downtime at most 0.1 per step")
    b = solve(m, cost, Constraint("downtime", at_most=0.1))
    print(b.summary())

    print("\n== admission control: min E[queue] s.t. throughput >= 0.45")
    q = solve(
        admission_control(), Objective({"queue": 1.0}), Constraint("throughput", at_least=0.45)
    )
    print(q.summary())


if __name__ == "__main__":
    main()
