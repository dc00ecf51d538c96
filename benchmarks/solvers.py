"""Speed and accuracy of secopt's LP and RVI against the peers a user would pick instead.

Prints one table row per truncation N on the paper's information objective (beta given):
model build time, secopt LP (scaled dual, Clarabel, + crossover), secopt RVI (iterations
only; "rvi+eval" adds the exact evaluation of its policy), and when installed
pymdptoolbox's RelativeValueIteration and scipy's HiGHS on the plain occupation LP, with
their relative errors against secopt's exact value and the time ratio peer / secopt.

A second table, all in the same process and run, puts every method beside a minimal hand
RVI (sparse numpy, the same span rule: the floor of what any Python RVI can cost) and
mdpsolver (C++, average reward; modified policy iteration "mpi" and policy iteration
"pi", tolerance 1e-6: at 1e-10 it does not stop on these models), each as a ratio to the
hand RVI; a peer's error is that of the exact value of the policy it returns.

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


def hand_rvi(model, cost, tol=1e-11, tau=0.1, max_iter=200_000):
    """Minimal relative value iteration: the aperiodicity transform, the span rule with each
    state allowed its own rounding error (as secopt's RVI: far states' values reach 1e47,
    and a plain span rule never holds there). Returns its greedy policy (one action index
    per state) and the time of the iterations alone."""
    S = model.n_states
    starts = np.flatnonzero(np.r_[True, np.diff(model.state_of) != 0])
    P = sp.csr_array(model.P)
    h = np.zeros(S)
    t = time.perf_counter()
    for _ in range(max_iter):
        q = cost + P @ h
        Th = np.minimum.reduceat(q, starts)
        Th = tau * h + (1 - tau) * Th
        d = Th - h
        slack = 64 * np.finfo(float).eps * (np.abs(Th) + np.abs(h))  # each state's rounding
        h = Th - Th[0]
        if (d - slack).max() - (d + slack).min() <= tol * max(1.0, abs(d.max())):
            break
    elapsed = time.perf_counter() - t
    q = cost + P @ h
    order = np.lexsort((q, model.state_of))  # by state, then by Q-value
    first = order[np.r_[0, np.flatnonzero(np.diff(model.state_of[order])) + 1]]
    best = first - starts  # the least Q-value's action in each state
    return best, elapsed


MDPSOLVER_TOLERANCE = 1e-6  # at 1e-10 its average-reward MPI never stops on these models
MDPSOLVER_TIMEOUT_S = 120.0


def _mdpsolver_child(queue, probs, cols, rewards, algorithm) -> None:
    import mdpsolver

    mdl = mdpsolver.model()
    mdl.mdp(discount=0.99, rewards=rewards, tranMatProbs=probs, tranMatColumns=cols)
    t = time.perf_counter()
    mdl.solve(
        algorithm=algorithm, criterion="average", tolerance=MDPSOLVER_TOLERANCE, verbose=False
    )
    queue.put((list(mdl.getPolicy()), time.perf_counter() - t))


def mdpsolver_average(model, cost, algorithm):
    """mdpsolver's average-reward solve (rewards = -cost), sparse input, in a forked child
    so that a solve that does not stop is cut at MDPSOLVER_TIMEOUT_S; returns its policy and
    the time of its solve (the model's Python lists built beforehand), or raises
    TimeoutError."""
    import multiprocessing

    import mdpsolver  # noqa: F401  (ImportError here: not installed)

    S = model.n_states
    P = sp.csr_array(model.P)
    probs, cols, rewards = [[] for _ in range(S)], [[] for _ in range(S)], [[] for _ in range(S)]
    for l, s in enumerate(model.state_of):
        row = slice(P.indptr[l], P.indptr[l + 1])
        probs[s].append(P.data[row].tolist())
        cols[s].append(P.indices[row].tolist())
        rewards[s].append(-float(cost[l]))
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_mdpsolver_child, args=(queue, probs, cols, rewards, algorithm))
    child.start()
    child.join(MDPSOLVER_TIMEOUT_S)
    if child.is_alive():
        child.terminate()
        child.join()
        raise TimeoutError(f"no answer in {MDPSOLVER_TIMEOUT_S:g} s")
    policy, elapsed = queue.get(timeout=10)
    return np.asarray(policy, dtype=int), elapsed


def ratios(args, system, obj) -> None:
    """The second table: everything against the hand RVI, in one process."""
    from secopt import evaluate_policy, solve_pi

    print()
    print("ratios to a hand RVI (sparse numpy, same span rule), same process and run")
    hdr = (
        f"{'N':>4} {'hand':>8} | {'lp':>6} {'rvi':>6} {'pi':>6} | "
        f"{'mdps-mpi':>8} {'err':>8} | {'mdps-pi':>8} {'err':>8}"
    )
    print(hdr)
    print("-" * len(hdr))
    for N in args.sizes:
        m = known_model(system, Channel(0.6, 0.6), N)
        c = m.cost(obj)
        _, t_hand = hand_rvi(m, c)
        times = {}
        for name, solve in (("lp", solve_lp), ("rvi", solve_rvi), ("pi", solve_pi)):
            t = time.perf_counter()
            r = solve(m, obj)
            times[name] = time.perf_counter() - t
        exact = r.truncated.objective
        row = f"{N:>4} {t_hand:>8.4f} |" + "".join(f" {times[k] / t_hand:>6.1f}" for k in times)
        row += " |"
        for algorithm in ("mpi", "pi"):
            if args.no_peers or N > args.peer_max_n:
                row += f" {'':>8} {'':>8} |"
                continue
            try:
                policy, tt = mdpsolver_average(m, c, algorithm)
                onehot = np.zeros((m.n_states, 2))
                onehot[np.arange(m.n_states), policy] = 1.0
                value = evaluate_policy(m, onehot, obj).value(obj)
                err = abs(value - exact) / abs(exact)
                row += f" {tt / t_hand:>8.1f} {err:>8.1e} |"
            except ImportError:
                row += f" {'n/a':>8} {'':>8} |"
            except TimeoutError:
                row += f" {'>' + format(MDPSOLVER_TIMEOUT_S, 'g') + 's':>8} {'':>8} |"
            except Exception as exc:  # a peer's failure is data, not a crash
                row += f" {'fail':>8} {type(exc).__name__[:8]:>8} |"
        print(row, flush=True)
    print("lp, rvi, pi: whole solve (crossover, exact evaluation, untruncated tails) / hand RVI;")
    print("mdps: mdpsolver's solve time / hand RVI; err: its policy's exact value vs the optimum")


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
    ratios(args, system, obj)


if __name__ == "__main__":
    main()
