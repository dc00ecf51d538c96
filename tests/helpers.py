"""References built independently of secopt, shared by several test modules (no tests here)."""

import itertools
import math
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from secopt import Channel, InputError, Objective, System, known_model

ROOT = Path(__file__).resolve().parents[1]
FORMULATIONS = ROOT / "formulations"


def random_problem(seed: int):
    """A random 1-D or 2-D system with rho(A) in [0.8, 1.3], a reception above the
    critical one, and one of three objectives (none rewards an unbounded metric).
    Returns ``(model, objective)`` or ``None`` when the draw is not a valid system."""
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 3))
    A = rng.normal(size=(d, d))
    A *= rng.uniform(0.8, 1.3) / max(abs(np.linalg.eigvals(A)))
    try:
        s = System(
            A=A,
            C=rng.normal(size=(1, d)),
            Q=np.eye(d) * rng.uniform(0.2, 2),
            R=[[rng.uniform(0.2, 2)]],
        )
    except InputError:
        return None
    lo = max(0.05, s.critical_reception() + 0.05) if s.is_unstable else 0.05
    if lo >= 0.95:
        return None
    ch = Channel(rng.uniform(lo, 0.95), rng.uniform(0.05, 0.95))
    obj = [
        Objective.information_tradeoff(rng.uniform(0.01, 0.9)),
        Objective({"estimation_error": 1.0, "transmission_rate": rng.uniform(0.1, 5)}),
        Objective({"information": 1.0, "transmission_rate": rng.uniform(0.01, 1)}),
    ][int(rng.integers(0, 3))]
    return known_model(s, ch, int(rng.choice([10, 20, 30]))), obj


def geometric_trace(system, lam):
    """Closed form of E[tr f^j(P_bar)] for j ~ Geometric: P(j) = lam (1-lam)^j, j >= 0.

    With q = 1 - lam and vec(A X A') = (A kron A) vec X,
    sum_j lam q^j A^j P A^j' = lam (I - q A kron A)^-1 vec P and
    sum_j lam q^j sum_{m<j} A^m Q A^m' = sum_m q^(m+1) A^m Q A^m' = q (I - q A kron A)^-1 vec Q.
    """
    A, Q, P = system.A, system.Q, system.P_bar
    q = 1 - lam
    K = np.eye(A.size) - q * np.kron(A, A)
    v = np.linalg.solve(K, lam * P.reshape(-1) + q * Q.reshape(-1))
    return float(np.trace(v.reshape(A.shape)))


def brute_force_known(system, lam, lam_e, N, weights):
    """Best deterministic stationary policy on {0..N}^2, built independently of secopt:
    transitions from eq. (24) (Bellman_eqn) with clipped counters, costs from
    docs/conventions.md with f^n(P_bar) by direct recursion and numpy slogdet (exact
    enough for n <= 3), and the long-run distribution from the start as a row of
    ((I + P)/2)^(2^30), renormalised after each squaring (the lazy chain has no
    periodicity; 2^30 steps is far past mixing)."""
    X = [system.P_bar]
    for _ in range(N):
        X.append(system.A @ X[-1] @ system.A.T + system.Q)
    tr = [np.trace(x) for x in X]
    ld = [np.linalg.slogdet(x)[1] for x in X]
    S = (N + 1) ** 2
    c = lambda k: min(k + 1, N)  # noqa: E731
    idx = lambda n, e: n * (N + 1) + e  # noqa: E731
    P = np.zeros((2, S, S))
    cost = np.zeros((2, S))
    for n in range(N + 1):
        for e in range(N + 1):
            s = idx(n, e)
            P[0, s, idx(c(n), c(e))] = 1
            for (rn, re), p in (
                ((0, 0), lam * lam_e),
                ((0, c(e)), lam * (1 - lam_e)),
                ((c(n), 0), (1 - lam) * lam_e),
                ((c(n), c(e)), (1 - lam) * (1 - lam_e)),
            ):
                P[1, s, idx(rn, re)] += p
            for nu in (0, 1):
                m = {
                    "estimation_error": nu * lam * tr[0] + (1 - nu * lam) * tr[c(n)],
                    "eavesdropper_error": nu * lam_e * tr[0] + (1 - nu * lam_e) * tr[c(e)],
                    "information": nu * lam_e * 0.5 * (ld[c(e)] - ld[0]),
                    "transmission_rate": nu,
                }
                cost[nu, s] = sum(w * m[k] for k, w in weights.items())
    best = np.inf
    for acts in itertools.product((0, 1), repeat=S):
        a = np.array(acts)
        Pp = P[a, np.arange(S)]
        M = (np.eye(S) + Pp) / 2
        for _ in range(30):
            M = M @ M
            M /= M.sum(axis=1, keepdims=True)
        best = min(best, float(M[0] @ cost[a, np.arange(S)]))
    return best


def highs_occupation_lp(model, objective, bounds=(), tight=False):
    """The constrained occupation-measure LP built directly from the model and solved by
    scipy's HiGHS (plain, unscaled: accurate on small truncations only; ``tight`` sets the
    feasibility tolerances to 1e-10, which large costs such as tr f^20 need).

    ``bounds`` are ``(metric, "<=" or ">=", value)``. Returns the optimal value, or
    ``None`` if HiGHS reports infeasibility."""
    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    A_eq = sp.vstack([E - model.P.T, sp.csr_array(np.ones((1, L)))]).tocsr()
    b_eq = np.r_[np.zeros(S), 1.0]
    rows, rhs = [], []
    for metric, sense, b in bounds:
        sign = 1.0 if sense == "<=" else -1.0
        rows.append(sign * model.metrics[metric])
        rhs.append(sign * b)
    r = linprog(
        model.cost(objective),
        A_ub=np.array(rows) if rows else None,
        b_ub=np.array(rhs) if rhs else None,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=(0, None),
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
        if tight
        else {},
    )
    if r.status == 2:
        return None
    assert r.status == 0, r.message
    return r.fun


def dense_metrics(model, transmit):
    """Independent evaluation of a (randomized) two-action policy: dense chain, left null
    vector by least squares."""
    S = model.n_states
    P = model.P.toarray()
    Ppi = (1 - transmit)[:, None] * P[0::2] + transmit[:, None] * P[1::2]
    A = np.vstack([Ppi.T - np.eye(S), np.ones((1, S))])
    pi = np.linalg.lstsq(A, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    return {
        k: float(pi @ ((1 - transmit) * v[0::2] + transmit * v[1::2]))
        for k, v in model.metrics.items()
    }


def reference_markov(system, T, rec, eav, N, observed="current", powers=None, initial=0):
    """The known-eavesdropper model on a Markov link, built state by state from the model's
    description (docs/conventions.md, "Markov channels"), independently of secopt's builder.

    ``rec``/``eav`` are ``[level][channel state]``. In slot k with observed state o the
    slot's channel c is o ("current") or drawn from T[o] ("previous"); waiting sends
    nothing; level l reaches the receiver w.p. rec[l][c] and the eavesdropper w.p.
    eav[l][c], independently; the next observed state is drawn from T[c] ("current") or
    is c ("previous"). Counters are clipped at N; costs are the post-decision
    covariances' traces, f^n by direct recursion and log-dets by numpy slogdet (fine for
    N <= 8). Returns ``(P, metrics, start)`` with P[a] an (S, S) array, metrics[name] an
    (A, S) array and states indexed (n, n_e, o) in C order."""
    T, rec, eav = np.asarray(T, float), np.atleast_2d(rec), np.atleast_2d(eav)
    M, L = T.shape[0], rec.shape[0]
    X = [system.P_bar]
    for _ in range(N + 1):
        X.append(system.A @ X[-1] @ system.A.T + system.Q)
    tr = [float(np.trace(x)) for x in X]
    ld = [np.linalg.slogdet(x)[1] for x in X]
    clip = lambda k: min(k + 1, N)  # noqa: E731
    idx = lambda n, e, o: (n * (N + 1) + e) * M + o  # noqa: E731
    S = (N + 1) ** 2 * M
    P = np.zeros((L + 1, S, S))
    names = ["estimation_error", "eavesdropper_error", "information", "transmission_rate"]
    if powers is not None:
        names.append("energy")
    met = {k: np.zeros((L + 1, S)) for k in names}
    for n, e, o in itertools.product(range(N + 1), range(N + 1), range(M)):
        s = idx(n, e, o)
        slot = [(o, 1.0)] if observed == "current" else [(c, T[o, c]) for c in range(M)]
        for a in range(L + 1):
            for c, pc in slot:
                if pc == 0:
                    continue
                lam = 0.0 if a == 0 else rec[a - 1, c]
                lam_e = 0.0 if a == 0 else eav[a - 1, c]
                for r, er in itertools.product((0, 1), (0, 1)):
                    p = pc * (lam if r else 1 - lam) * (lam_e if er else 1 - lam_e)
                    if p == 0:
                        continue
                    n2 = 0 if r else clip(n)
                    e2 = 0 if er else clip(e)
                    nxt = (
                        [(c2, T[c, c2]) for c2 in range(M)] if observed == "current" else [(c, 1.0)]
                    )
                    for o2, po in nxt:
                        P[a, s, idx(n2, e2, o2)] += p * po
                    met["estimation_error"][a, s] += p * (tr[0] if r else tr[clip(n)])
                    met["eavesdropper_error"][a, s] += p * (tr[0] if er else tr[clip(e)])
                    met["information"][a, s] += p * er * 0.5 * (ld[clip(e)] - ld[0])
            met["transmission_rate"][a, s] = float(a > 0)
            if powers is not None:
                met["energy"][a, s] = 0.0 if a == 0 else powers[a - 1]
    return P, met, idx(0, 0, initial)


def dense_policy_iteration(P, cost, start):
    """Howard's policy iteration on a dense unichain model (P[a] (S, S), cost (A, S)):
    evaluation g + h = c + P h with h[start] = 0 by a dense solve, improvement keeping the
    current action unless another is better by 1e-12 (relative). Returns (g, actions)."""
    A, S, _ = P.shape
    act = np.ones(S, dtype=int) if A > 1 else np.zeros(S, dtype=int)
    rows = np.arange(S)
    for _ in range(200):
        Pp, cp = P[act, rows], cost[act, rows]
        # unknowns (g, h) with h[start] = 0: [1, I - P] [g; h] = c
        K = np.hstack([np.ones((S, 1)), np.eye(S) - Pp])
        K = np.delete(K, 1 + start, axis=1)
        sol = np.linalg.lstsq(K, cp, rcond=None)[0]
        g = sol[0]
        h = np.insert(sol[1:], start, 0.0)
        q = cost + P @ h  # (A, S)
        best = q.min(axis=0)
        keep = q[act, rows] <= best + 1e-12 * np.maximum(1.0, np.abs(best))
        new = np.where(keep, act, q.argmin(axis=0))
        if np.array_equal(new, act):
            return float(g), act
        act = new
    raise AssertionError("dense policy iteration did not converge")


def dense_occupation_lp(P, cost, bounds=()):
    """min sum x c over occupation measures x(a, s) >= 0 of a dense model (balance,
    sum x = 1, and ``bounds`` = (values (A, S), "<=" or ">=", b)), by scipy's HiGHS."""
    A, S, _ = P.shape
    # balance: sum_a x(a, s') - sum_{a, s} P[a, s, s'] x(a, s) = 0
    E = np.tile(np.eye(S), (1, A))
    Pt = np.hstack([P[a].T for a in range(A)])
    A_eq = np.vstack([E - Pt, np.ones((1, A * S))])
    b_eq = np.r_[np.zeros(S), 1.0]
    ub, rhs = [], []
    for vals, sense, b in bounds:
        sign = 1.0 if sense == "<=" else -1.0
        ub.append(sign * np.asarray(vals).ravel())
        rhs.append(sign * b)
    r = linprog(
        np.asarray(cost).ravel(),
        A_ub=np.array(ub) if ub else None,
        b_ub=np.array(rhs) if rhs else None,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=(0, None),
        method="highs",
    )
    assert r.status == 0, r.message
    return r.fun


def lumped_threshold_reference(system, channel, T):
    """Metrics of "transmit iff n >= T" by the lumped receiver chain Z = 0..T-1, >=T
    (secopt's algorithm before the closed forms in T): E[tr P_e] from the (T+1) d^2
    Kronecker system Y_z' = a(z') I + sum_z Pbar(z, z') Y_z X, the information summed term
    by term with the row vector a Pbar^j. Costs grow like T^3: small T only."""
    from secopt.plant.threshold import _aug, _trace_of

    lam, lam_e = channel.reception, channel.eavesdrop
    rho2 = system.spectral_radius**2
    X, v = _aug(system)
    q = 1.0 - lam
    pi0 = lam / (1.0 + lam * T)
    out = {"transmission_rate": 1.0 / (1.0 + lam * T)}
    if q * rho2 >= 1.0:
        out["estimation_error"] = math.inf
    else:
        Xp = [v]
        for _ in range(T):
            Xp.append(X @ Xp[-1])
        head = sum(_trace_of(system, y) for y in Xp)
        tail = np.linalg.solve(np.eye(X.shape[0]) - q * X, q * (X @ Xp[-1]))
        out["estimation_error"] = pi0 * (head + _trace_of(system, tail))
    nz = T + 1
    Pz = np.zeros((nz, nz))
    for z in range(T):
        Pz[z, z + 1] = 1.0
    Pz[T, 0] += lam
    Pz[T, T] += 1.0 - lam
    piz = np.full(nz, pi0)
    piz[T] = pi0 / lam
    succ = np.zeros(nz)
    succ[T] = lam_e
    Pbar = (1.0 - succ)[:, None] * Pz
    a = (piz * succ) @ Pz
    rho_bar = float(np.max(np.abs(np.linalg.eigvals(Pbar))))
    if rho_bar * rho2 >= 1.0:
        out["eavesdropper_error"] = math.inf
    else:
        d1 = X.shape[0]
        M = np.eye(nz * d1 * d1) - np.kron(Pbar.T, np.kron(np.eye(d1), X.T))
        rhs = np.kron(a, np.eye(d1).reshape(-1))
        Y = np.linalg.solve(M, rhs).reshape(nz, d1, d1)
        out["eavesdropper_error"] = _trace_of(system, Y.sum(axis=0) @ v)
    chain = system.chain(min(system.largest_counter or 4000, 4000))
    half = 0.5 * (chain.logdet - chain.logdet[0])
    total, p = 0.0, a.copy()
    for j in range(half.size - 1):
        total += p[T] * half[j + 1]
        p = p @ Pbar
    out["information"] = float(lam_e * total)
    return out


def two_level_link():
    """Two power levels on a two-state link learnt one slot late, whose eavesdrop
    probabilities repeat one value (0.3 at level 1 in state 0 and at level 2 in state 1):
    three distinct values, four belief symbols with waiting."""
    from secopt import MarkovChannel

    return MarkovChannel(
        [[0.8, 0.2], [0.4, 0.6]],
        [[0.6, 0.2], [0.9, 0.5]],
        [[0.3, 0.1], [0.7, 0.3]],
        observed="previous",
        powers=[1.0, 2.5],
    )
