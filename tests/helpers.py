"""References built independently of secopt, shared by several test modules (no tests here)."""

import itertools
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


def highs_occupation_lp(model, objective, bounds=()):
    """The constrained occupation-measure LP built directly from the model and solved by
    scipy's HiGHS (plain, unscaled: accurate on small truncations only).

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
