"""secopt's defaults against lean hand-written solvers and the peers, in one run and one table.

Run: python benchmarks/peers.py [--sizes 1000,10000,100000] [--quick]

Models (seeded; S states):

- ``tiny``: 5 states x 2 actions, dense random, built *and* solved per call (the cell is
  the time per call, milliseconds);
- ``dense``: dense random rows (pymdptoolbox's ``rand``), S = 1,000, 3 actions;
- ``queue``: a buffer of S - 1 places, arrivals 0.4, service rates 0.2/0.5/0.8 at powers
  0/1/3, cost ``queue + 5 power`` (tridiagonal);
- ``grid``: a k x k grid world (S = k^2), four moves that slip sideways with probability
  0.2, cost 1 per step, the corner goal sends back to the start at cost 0;
- ``sparse``: six random successors per pair, 4 actions, costs in [0, 1);
- ``lp``: the sparse model (S = 1,000), unconstrained, by ``method="lp"`` (Clarabel, then
  the HiGHS adapter);
- ``cmdp``: the sparse model (S = 1,000) with one and with three budgets.

Each model is solved for the average cost and discounted at 0.99 (``dense``: 0.95), with
``secopt.solve(model, objective)`` and no options. Columns: secopt's process CPU time
and method; the fastest lean hand baseline in the same run (relative value iteration with
the span rule, policy iteration by sparse LU, value iteration to a Bellman residual of
1e-12 (1 - beta)) and secopt's ratio to it; the peers: pymdptoolbox (RVI for the average,
PI discounted: its VI stops early by its own epsilon rule), QuantEcon's ``DiscreteDP`` (the fastest of PI and
modified PI, discounted only), mdpsolver (C++ modified PI, discounted; where installed),
HiGHS (``scipy.optimize.linprog``) on the occupation LP for the CMDP rows; and the largest
relative difference of any answer from secopt's (``acc``). A peer is skipped (``-``) where
it would take hours (pymdptoolbox past 1,000 states on queues and grids, 10,000 elsewhere;
QuantEcon's sparse LU past 10,000 random states). secopt and its hand baselines are timed
in interleaved rounds (the median of 5 up to 10,000 states, else one; the tiny model's
200 calls against QuantEcon's, median of 7), after one warming solve: this machine's
speed varies within minutes, and a slow spell then falls on both sides of a ratio;
QuantEcon, the discounted target's peer, runs in the same rounds, the other peers once. Not
a test: numbers depend on the machine. README quotes the table.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from secopt import MDP, Constraint, Objective, solve  # noqa: E402
from tests.textbook import random_sparse  # noqa: E402

O = Objective({"cost": 1.0})
HAND_SWEEPS = 200_000
#: a hand loop gives up (and shows '-') after this many CPU seconds
HAND_BUDGET_S = 60.0
#: a peer's method that takes longer than this is timed once, not in secopt's rounds
ROUNDS_MAX_S = 2.0


def cpu(fn, rounds=1):
    """Median process CPU time of ``rounds`` calls, and the last answer."""
    times, out = [], None
    for _ in range(rounds):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return float(np.median(times)), out


def interleaved(fns, rounds):
    """``cpu`` of each of ``fns`` (a hand baseline wrapped in :func:`attempt`), the rounds
    interleaved: each round calls every function once in turn, so a slow spell of the
    machine (this one's speed varies by 2x within minutes) falls on secopt and its
    baselines alike and their ratio holds. A function that failed is not called again."""
    times, outs = [[] for _ in fns], [None] * len(fns)
    for r in range(rounds):
        for k, fn in enumerate(fns):
            if r and outs[k] is None:
                continue
            t0 = time.process_time()
            outs[k] = fn()
            times[k].append(time.process_time() - t0)
    return [(float(np.median(t)), out) for t, out in zip(times, outs, strict=True)]


# ----------------------------------------------------------------------------- models


def pair_model(P, c, A):
    S = P.shape[1]
    return MDP.from_pairs(np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": c})


def dense_random(S, A, seed):
    rng = np.random.default_rng(seed)
    P = rng.random((S * A, S))
    P /= P.sum(axis=1, keepdims=True)
    return sp.csr_array(P), rng.random(S * A), A


def queue(S, arrival=0.4, rates=(0.2, 0.5, 0.8), power=(0.0, 1.0, 3.0), w=5.0):
    A = len(rates)
    q = np.repeat(np.arange(S), A)
    mu = np.tile(rates, S)
    up = np.where(q < S - 1, arrival * (1 - mu), 0.0)
    down = np.where(q > 0, mu * (1 - arrival), 0.0)
    rows = np.arange(S * A)
    data = np.r_[up, down, 1 - up - down]
    cols = np.r_[np.minimum(q + 1, S - 1), np.maximum(q - 1, 0), q]
    P = sp.csr_array((data, (np.r_[rows, rows, rows], cols)), shape=(S * A, S))
    P.sum_duplicates()
    P.eliminate_zeros()
    return P, q + w * np.tile(power, S), A


def grid(S, slip=0.2):
    k = int(round(np.sqrt(S)))
    S = k * k
    x, y = np.divmod(np.arange(S), k)
    moves = [(1, 0), (0, 1), (-1, 0), (0, -1)]

    def target(dx, dy):
        return np.clip(x + dx, 0, k - 1) * k + np.clip(y + dy, 0, k - 1)

    rows, cols, vals = [], [], []
    for a, (dx, dy) in enumerate(moves):
        side = moves[(a + 1) % 4], moves[(a + 3) % 4]
        pair = np.arange(S) * 4 + a
        for (ddx, ddy), p in (((dx, dy), 1 - slip), (side[0], slip / 2), (side[1], slip / 2)):
            rows.append(pair), cols.append(target(ddx, ddy)), vals.append(np.full(S, p))
    rows, cols, vals = map(np.concatenate, (rows, cols, vals))
    goal = S - 1
    at_goal = rows // 4 == goal
    cols = np.where(at_goal, 0, cols)  # the goal sends back to the start
    P = sp.csr_array((vals, (rows, cols)), shape=(S * 4, S))
    P.sum_duplicates()
    cost = np.ones(S * 4)
    cost[goal * 4 : goal * 4 + 4] = 0.0
    return P, cost, 4


# -------------------------------------------------------------------- hand baselines


def hand_rvi(P, c, A, tau=0.1, tol=1e-12):
    S = P.shape[1]
    Pa = (1 - tau) * P
    h = np.zeros(S)
    t0 = time.process_time()
    for it in range(HAND_SWEEPS):
        if it % 100 == 0 and time.process_time() - t0 > HAND_BUDGET_S:
            return None
        Th = (c + Pa @ h).reshape(S, A).min(axis=1) + tau * h
        D = Th - h
        if D.max() - D.min() < tol * max(1.0, abs(D.max())):
            return 0.5 * (D.max() + D.min())
        h = Th - Th[0]
    return None


def hand_pi(P, c, A, beta=None, max_steps=100):
    """Howard PI by sparse LU (average: gain and bias with h(0) = 0)."""
    S = P.shape[1]
    a = (c.reshape(S, A)).argmin(axis=1)
    for _ in range(max_steps):
        rows = np.arange(S) * A + a
        Pp, cp = P[rows], c[rows]
        if beta is None:
            M = sp.lil_array(sp.eye_array(S) - Pp)
            M[:, 0] = 1.0  # unknowns (g, h(1..)), h(0) = 0
            z = spla.spsolve(sp.csc_array(M), cp)
            g, h = z[0], np.r_[0.0, z[1:]]
            q = (c + P @ h).reshape(S, A)
        else:
            v = spla.spsolve(sp.csc_array(sp.eye_array(S) - beta * Pp), cp)
            q = (c + beta * (P @ v)).reshape(S, A)
        new = q.argmin(axis=1)
        cur = q[np.arange(S), a]
        keep = q[np.arange(S), new] >= cur - 1e-12 * np.maximum(1.0, np.abs(cur))
        new[keep] = a[keep]
        if np.array_equal(new, a):
            return g if beta is None else v[0]
        a = new
    return None


def hand_vi(P, c, A, beta, tol=1e-12):
    S = P.shape[1]
    v = np.zeros(S)
    t0 = time.process_time()
    for it in range(HAND_SWEEPS):
        if it % 100 == 0 and time.process_time() - t0 > HAND_BUDGET_S:
            return None
        new = (c + beta * (P @ v)).reshape(S, A).min(axis=1)
        if np.max(np.abs(new - v)) < tol * (1 - beta) * max(1.0, np.max(np.abs(new))):
            return new[0]
        v = new
    return None


# ---------------------------------------------------------------------------- peers


def mdptoolbox_lists(P, c, A):
    S = P.shape[1]
    return [sp.csr_matrix(P[np.arange(S) * A + a]) for a in range(A)], -c.reshape(S, A)


def peer_mdptoolbox(P, c, A, beta):
    import mdptoolbox.mdp as mdp

    Ps, R = mdptoolbox_lists(P, c, A)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if beta is None:
            r = mdp.RelativeValueIteration(Ps, R, epsilon=1e-12, max_iter=HAND_SWEEPS)
            r.run()
            return -float(r.average_reward)
        r = mdp.PolicyIteration(Ps, R, beta)  # its VI stops by its own epsilon rule, early
        r.run()
        return -float(r.V[0])


def peer_quantecon(P, c, A, beta):
    from quantecon.markov import DiscreteDP

    S = P.shape[1]
    ddp = DiscreteDP(-c, P, beta, np.repeat(np.arange(S), A), np.tile(np.arange(A), S))
    return -float(ddp.solve(method="policy_iteration").v[0])


def peer_quantecon_mpi(P, c, A, beta):
    from quantecon.markov import DiscreteDP

    S = P.shape[1]
    ddp = DiscreteDP(-c, P, beta, np.repeat(np.arange(S), A), np.tile(np.arange(A), S))
    return -float(ddp.solve(method="modified_policy_iteration", epsilon=1e-10).v[0])


def peer_mdpsolver(P, c, A, beta):
    import mdpsolver

    S = P.shape[1]
    Pc = sp.csr_array(P)
    probs = [
        [list(Pc.data[Pc.indptr[s * A + a] : Pc.indptr[s * A + a + 1]]) for a in range(A)]
        for s in range(S)
    ]
    cols = [[list(map(int, Pc.indices[Pc.indptr[s * A + a] : Pc.indptr[s * A + a + 1]])) for a in range(A)] for s in range(S)]  # fmt: skip
    m = mdpsolver.model()
    m.mdp(
        discount=beta, rewards=(-c.reshape(S, A)).tolist(), tranMatProbs=probs, tranMatColumns=cols
    )
    m.solve(algorithm="mpi", tolerance=1e-10, update="standard", verbose=False)
    return -float(m.getValueVector()[0])


def highs_occupation(P, c, A, rows):
    from scipy.optimize import linprog

    S = P.shape[1]
    L = S * A
    E = sp.csr_array((np.ones(L), (np.repeat(np.arange(S), A), np.arange(L))), shape=(S, L))
    A_ub = np.array([d for d, _ in rows]) if rows else None
    b_ub = np.array([b for _, b in rows]) if rows else None
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=sp.vstack([E - P.T, np.ones((1, L))]),
                  b_eq=np.r_[np.zeros(S), 1.0], bounds=(0, None), method="highs")  # fmt: skip
    return float(res.fun) if res.status == 0 else None


# ------------------------------------------------------------------------------ runs


def fmt_t(t):
    return "-" if t is None else (f"{t * 1e3:.2f}ms" if t < 0.1 else f"{t:.2f}s")


def rel(v, ours):
    return abs(v - ours) / max(1.0, abs(ours))


def row(name, S, crit, t_s, method, hands, peers, ours):
    """One line: secopt, the fastest hand baseline (its ratio and accuracy), each peer."""
    timed_hands = [(n, t, v) for n, t, v in hands if v is not None]
    best = min(timed_hands, key=lambda x: x[1]) if timed_hands else ("-", None, None)
    ratio = f"{t_s / best[1]:.2f}" if best[1] else "-"
    acc = f"{rel(best[2], ours):.0e}" if best[2] is not None else "-"
    cells = "  ".join(
        f"{n} {fmt_t(t)} ({t_s / t:.2g}x" + (f", {rel(v, ours):.0e})" if v is not None else ")")
        if t
        else f"{n} -"
        for n, t, v in peers
    )
    print(f"{name:<7} {S:>9,} {crit:<10} {fmt_t(t_s):>9} {method:<4} {best[0]:>4} {fmt_t(best[1]):>9} "
          f"{ratio:>6} {acc:>6}  {cells}", flush=True)  # fmt: skip


def attempt(fn):
    try:
        return fn()
    except Exception:  # noqa: BLE001 - a peer that fails is reported as '-'
        return None


def timed(fn, rounds=1):
    t, v = cpu(lambda: attempt(fn), rounds)
    return (t, v) if v is not None else (None, None)


def run_model(name, S, build, criteria):
    P, c, A = build(S)
    S = P.shape[1]
    m = pair_model(P, c, A)
    rounds = 5 if S <= 10_000 else 1
    for crit, beta in criteria:
        kw = {} if beta is None else {"discount": beta}
        solve(m, O, **kw)  # the first call imports and warms what the route uses
        names = ["rvi" if beta is None else "vi"]
        fns = [functools.partial(hand_rvi, P, c, A) if beta is None else
               functools.partial(hand_vi, P, c, A, beta)]  # fmt: skip
        if name in ("queue", "grid") or S <= 2_000:
            names.append("pi")
            fns.append(functools.partial(hand_pi, P, c, A, beta))
        # QuantEcon (the discounted target's peer) runs in the same rounds, each of its
        # methods that takes under ROUNDS_MAX_S (its policy iteration factors I - beta P
        # by a sparse LU that fills in on random graphs: a minute at 10,000 states)
        quantecon = beta is not None and (name != "sparse" or S <= 10_000)
        once = []
        for f in (peer_quantecon, peer_quantecon_mpi) if quantecon else ():
            t, v = timed(functools.partial(f, P, c, A, beta))
            if t is not None and t <= ROUNDS_MAX_S:
                fns.append(functools.partial(f, P, c, A, beta))
            elif t is not None:
                once.append((t, v))
        runs = interleaved(
            [functools.partial(solve, m, O, **kw)] + [functools.partial(attempt, f) for f in fns],
            rounds,
        )
        (t_s, res), timed_hands = runs[0], runs[1 : 1 + len(names)]
        ours = res.objective if beta is None else float(res.values[0])
        hands = [
            (n, t, v) if v is not None else (n, None, None)
            for n, (t, v) in zip(names, timed_hands, strict=True)
        ]
        peers = []
        # pymdptoolbox's RVI takes 13 s on the 1,000-state queue and a minute on the grid
        # discounted; past these sizes it would take hours (or 74 GiB at 100,000 states)
        if S <= (1_000 if name in ("queue", "grid") else 10_000):
            peers.append(("mdptoolbox", *timed(functools.partial(peer_mdptoolbox, P, c, A, beta))))
        if quantecon:
            qe = [x for x in runs[1 + len(names) :] + once if x[1] is not None]
            peers.append(("quantecon", *(min(qe) if qe else (None, None))))
            if S <= 10_000:
                peers.append(
                    ("mdpsolver", *timed(functools.partial(peer_mdpsolver, P, c, A, beta)))
                )
        row(name, S, crit, t_s, res.method, hands, [(n, t, v) for n, t, v in peers], ours)


def run_tiny():
    rng = np.random.default_rng(0)
    P = rng.random((2, 5, 5))
    P /= P.sum(axis=2, keepdims=True)
    C = rng.random((5, 2))
    n = 200

    def ours(**kw):
        for _ in range(n):
            solve(MDP.from_arrays(P, {"cost": C}), O, **kw)

    def quantecon():
        from quantecon.markov import DiscreteDP

        for _ in range(n):
            DiscreteDP(-C, P.transpose(1, 0, 2), 0.95).solve()

    quantecon()  # warm
    for crit, kw in (("average", {}), ("disc 0.95", {"discount": 0.95})):
        ours(**kw)  # warm
        (t_s, _), (t_q, _) = interleaved([functools.partial(ours, **kw), quantecon], 7)
        row("tiny", 5, crit, t_s / n, "pi", [], [("quantecon", t_q / n, None)], 0.0)


def run_cmdp(S=1000):
    P, c, A = random_sparse(S, seed=7)
    rng = np.random.default_rng(8)
    extra = {f"d{k}": rng.random(S * A) for k in range(3)}
    m = MDP.from_pairs(
        np.repeat(np.arange(S), A), np.tile(np.arange(A), S), P, {"cost": c, **extra}
    )
    for K in (1, 3):
        bounds = [(extra[f"d{k}"], 0.48) for k in range(K)]
        cons = [Constraint(f"d{k}", at_most=0.48) for k in range(K)]
        t_s, res = cpu(lambda cons=cons: solve(m, O, cons))
        t_h, v = cpu(lambda bounds=bounds: highs_occupation(P, c, A, bounds))
        row("cmdp", S, f"{K} budget", t_s, res.method, [], [("highs", t_h, v)], res.objective)


def run_lp(S=1000):
    """``method="lp"`` (Clarabel, and the HiGHS adapter) against HiGHS on the plain
    occupation LP of the same random sparse model."""
    P, c, A = random_sparse(S, seed=7)
    m = pair_model(P, c, A)
    t_h, v = cpu(lambda: highs_occupation(P, c, A, []))
    for solver in ("CLARABEL", "HIGHS"):
        t_s, res = cpu(lambda solver=solver: solve(m, O, method="lp", solver=solver))
        row("lp", S, solver.lower(), t_s, "lp", [], [("highs", t_h, v)], res.objective)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--quick", action="store_true", help="1,000 states only")
    args = ap.parse_args(argv)
    sizes = [1000] if args.quick else [int(s) for s in args.sizes.split(",")]
    print(f"{'model':<7} {'states':>9} {'criterion':<10} {'secopt':>9} {'meth':<4} {'hand':>4} "
          f"{'hand t':>9} {'ratio':>6} {'acc':>6}  peers (time, secopt's ratio to it, accuracy)")  # fmt: skip
    run_tiny()
    avg_disc = (("average", None), ("disc 0.99", 0.99))
    run_model(
        "dense", 1000, lambda S: dense_random(S, 3, 1), (("average", None), ("disc 0.95", 0.95))
    )
    for S in sizes:
        run_model("queue", S, queue, avg_disc)
        run_model("grid", S, grid, avg_disc)
        run_model("sparse", S, lambda S: random_sparse(S), avg_disc)
    run_lp()
    run_cmdp()


if __name__ == "__main__":
    main()
