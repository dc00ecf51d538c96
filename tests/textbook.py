"""Other people's models, built from their published definitions, and brute-force references.

Each builder cites where the model comes from; every reference value a test asserts is
computed here by enumeration (all deterministic policies, dense linear algebra) or derived
by hand in the test's docstring, never taken from secopt.
"""

import itertools

import numpy as np

from secopt import MDP


def mdptoolbox_small():
    """pymdptoolbox's ``example.small()``: 2 states, 2 actions, rewards ``R[s, a]``.

    ``P[0] = [[.5, .5], [.8, .2]]``, ``P[1] = [[0, 1], [.1, .9]]``, ``R = [[5, 10], [-1, 2]]``.
    secopt minimises, so the metric ``reward`` is maximised through the weight -1."""
    P = np.array([[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]])
    R = np.array([[5.0, 10.0], [-1.0, 2.0]])
    return MDP.from_arrays(P, {"reward": R}), P, R


def mdptoolbox_forest(S=3, r1=4.0, r2=2.0, p=0.1):
    """pymdptoolbox's ``example.forest()``: action 0 waits (the forest ages; a fire with
    probability ``p`` resets it to age 0), action 1 cuts (back to age 0). Rewards: waiting
    in the oldest state ``r1``, cutting the oldest ``r2``, cutting any other older than 0
    gives 1."""
    P = np.zeros((2, S, S))
    P[0, :, 0] = p
    for s in range(S):
        P[0, s, min(s + 1, S - 1)] += 1 - p
    P[1, :, 0] = 1.0
    R = np.zeros((S, 2))
    R[S - 1, 0] = r1
    R[1:, 1] = 1.0
    R[S - 1, 1] = r2
    return MDP.from_arrays(P, {"reward": R}), P, R


def mdptoolbox_rand(S, A, seed):
    """A random dense model in the manner of pymdptoolbox's ``example.rand(S, A)``: each
    row a random probability vector, rewards uniform in [0, 1)."""
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S))
    P /= P.sum(axis=2, keepdims=True)
    R = rng.random((S, A))
    return MDP.from_arrays(P, {"reward": R}), P, R


def random_sparse(S, A=4, k=6, seed=0):
    """A random sparse MDP in pair form: ``k`` random successors per pair with random
    probabilities, and costs uniform in [0, 1); ``(P (S*A, S) CSR, cost (S*A,), A)``."""
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    L = S * A
    cols = rng.integers(0, S, (L, k))
    vals = rng.random((L, k))
    vals /= vals.sum(axis=1, keepdims=True)
    P = sp.csr_array((vals.ravel(), cols.ravel(), np.arange(0, L * k + 1, k)), shape=(L, S))
    P.sum_duplicates()
    return P, rng.random(L), A


def puterman_inventory():
    """Puterman (1994) §3.2 / §4.6.1, single-product stochastic inventory control, in
    QuantEcon's state-action form: stock 0..3, order a with s + a <= 3 (per-state action
    sets), rewards ``R`` per pair, transitions ``Q`` per pair."""
    s_idx = [0, 0, 0, 0, 1, 1, 1, 2, 2, 3]
    a_idx = [0, 1, 2, 3, 0, 1, 2, 0, 1, 0]
    R = [0.0, -1.0, -2.0, -5.0, 5.0, 0.0, -3.0, 6.0, -1.0, 5.0]
    Q = [
        [1.0, 0.0, 0.0, 0.0],
        [0.75, 0.25, 0.0, 0.0],
        [0.25, 0.5, 0.25, 0.0],
        [0.0, 0.25, 0.5, 0.25],
        [0.75, 0.25, 0.0, 0.0],
        [0.25, 0.5, 0.25, 0.0],
        [0.0, 0.25, 0.5, 0.25],
        [0.25, 0.5, 0.25, 0.0],
        [0.0, 0.25, 0.5, 0.25],
        [0.0, 0.25, 0.5, 0.25],
    ]
    return MDP.from_pairs(s_idx, a_idx, Q, {"reward": R}), s_idx, a_idx, np.array(Q), np.array(R)


def machine_replacement(wear=4, repair=6.0):
    """Machine replacement (Puterman §4.7.5-style): wear 0..wear-1; "keep" costs the wear
    level and wears the machine by one with probability 1/2 (the last level stays);
    "repair" costs ``repair`` and restores wear 0. Two metrics: ``cost`` and ``downtime``
    (1 when repairing)."""
    S = wear
    keep = np.zeros((S, S))
    for s in range(S):
        keep[s, s] += 0.5
        keep[s, min(s + 1, S - 1)] += 0.5
    rep = np.zeros((S, S))
    rep[:, 0] = 1.0
    cost = np.column_stack([np.arange(S, dtype=float) ** 2, np.full(S, repair)])
    down = np.column_stack([np.zeros(S), np.ones(S)])
    return MDP.from_arrays(
        [keep, rep], {"cost": cost, "downtime": down}, actions=("keep", "repair")
    )


def service_queue(n=51, rates=(0.2, 0.5, 0.8), power=(0.0, 1.0, 3.0), arrival=0.4, w=5.0):
    """A discrete-time queue with buffer ``n - 1``: an arrival with probability
    ``arrival``, a departure with the chosen service rate; cost ``q + w * power``."""
    A = len(rates)
    P = np.zeros((A, n, n))
    cost = np.zeros((n, A))
    for a, (mu, pw) in enumerate(zip(rates, power, strict=True)):
        for q in range(n):
            up = arrival * (1 - mu) if q < n - 1 else 0.0
            down = mu * (1 - arrival) if q > 0 else 0.0
            P[a, q, min(q + 1, n - 1)] += up
            P[a, q, max(q - 1, 0)] += down
            P[a, q, q] += 1 - up - down
            cost[q, a] = q + w * pw
    queue = np.repeat(np.arange(n, dtype=float)[:, None], A, axis=1)
    return MDP.from_arrays(P, {"cost": cost, "queue": queue, "power": np.tile(power, (n, 1))})


def two_traps(swap=False, start=0):
    """State 0 chooses between two absorbing traps: state 1 (cost 3 per step) and state 2
    (cost 1 per step). ``swap`` exchanges the action labels."""
    P = np.zeros((2, 3, 3))
    P[0, 0, 1] = P[1, 0, 2] = 1.0
    P[:, 1, 1] = P[:, 2, 2] = 1.0
    c = np.array([[0.0, 0.0], [3.0, 3.0], [1.0, 1.0]])
    if swap:
        P, c = P[::-1].copy(), c[:, ::-1].copy()
    return MDP.from_arrays(P, {"cost": c}, start=start)


def brute_force_average(P, C, admissible=None, start=0):
    """The least long-run average of ``C`` from ``start`` over all deterministic policies
    (one of them is optimal, Puterman Theorem 9.1.8), each evaluated by :func:`cesaro_gain`.
    Returns ``(value, policy)``."""
    A, S, _ = P.shape
    choices = [[a for a in range(A) if admissible is None or admissible[s][a]] for s in range(S)]
    if admissible is None and np.all(P > 0):  # every policy irreducible: batched solves
        pols = np.array(list(itertools.product(*choices)))
        Ppi = P[pols, np.arange(S)]  # (n_policies, S, S)
        M = np.swapaxes(Ppi, 1, 2) - np.eye(S)
        M[:, -1, :] = 1.0
        rhs = np.zeros(S)
        rhs[-1] = 1.0
        p = np.linalg.solve(M, np.broadcast_to(rhs, (len(pols), S))[..., None])[..., 0]
        g = np.einsum("ks,ks->k", p, C[np.arange(S), pols])
        k = int(np.argmin(g))
        return g[k], tuple(int(a) for a in pols[k])
    best = (np.inf, None)
    for pol in itertools.product(*choices):
        Ppi = P[list(pol), np.arange(S)]
        c = C[np.arange(S), list(pol)]
        g = cesaro_gain(Ppi, c)[start]
        if g < best[0] - 1e-12:
            best = (g, pol)
    return best


def cesaro_gain(Ppi, c):
    """Gain of every state, ``P* c``, with ``P* = lim_K (1/K) sum_k P^k``, by dense algebra.

    Reachability is the boolean transitive closure (repeated squaring, exact); a state is
    recurrent iff every state it reaches reaches it back. On each closed class the gain is
    the stationary average (dense least squares on ``[P_C^T - I; 1] p = e``); on the
    transient states ``g_T = (I - P_TT)^{-1} P_TR g_R``. Where ``I - P_TT`` is
    ill-conditioned (two rare exits in a row, 1e-5 then 1e-6: a condition number of 1e10,
    and the double solve wrong in the sixth digit, which the conformance property found)
    it is solved again in 50-digit mpmath, each diagonal entry ``1 - P_ss`` taken as the
    sum of the row's other entries: the chain the doubles stand for is stochastic, and
    ``1 - 0.749999`` in doubles exceeds ``0.25 + 1e-6`` by 3e-17, which that condition
    number turns into 1e-6. Multichain and periodic chains included; independent of
    secopt's sparse solves."""
    S = len(c)
    reach = (np.eye(S) + Ppi) > 0
    for _ in range(int(np.ceil(np.log2(S))) + 1):
        reach = (reach.astype(int) @ reach.astype(int)) > 0
    recurrent = np.array([np.all(reach[reach[i]][:, i]) for i in range(S)])
    g = np.zeros(S)
    done = np.zeros(S, dtype=bool)
    for i in np.flatnonzero(recurrent):
        if done[i]:
            continue
        cls = np.flatnonzero(reach[i] & reach[:, i])
        Pc = Ppi[np.ix_(cls, cls)]
        M = np.vstack([Pc.T - np.eye(cls.size), np.ones((1, cls.size))])
        p = np.linalg.lstsq(M, np.r_[np.zeros(cls.size), 1.0], rcond=None)[0]
        g[cls] = p @ c[cls]
        done[cls] = True
    T, R = np.flatnonzero(~recurrent), np.flatnonzero(recurrent)
    if T.size:
        A, b = np.eye(T.size) - Ppi[np.ix_(T, T)], Ppi[np.ix_(T, R)] @ g[R]
        if np.linalg.cond(A) < 1e6:
            g[T] = np.linalg.solve(A, b)
        else:
            g[T] = _transient_mp(Ppi, T, R, g[R])
    return g


def _transient_mp(Ppi: np.ndarray, T: np.ndarray, R: np.ndarray, g_R: np.ndarray) -> np.ndarray:
    """``(I - P_TT) g_T = P_TR g_R`` in 50-digit arithmetic from the doubles given, the
    diagonal of ``I - P_TT`` the sum of each row's entries off the diagonal."""
    import mpmath as mp

    with mp.workdps(50):
        n = T.size
        A = mp.matrix(n, n)
        b = mp.matrix(n, 1)
        for i, s in enumerate(T):
            row = [mp.mpf(float(x)) for x in Ppi[s]]
            A[i, i] = mp.fsum(row[j] for j in range(len(row)) if j != s)
            for k, t in enumerate(T):
                if t != s:
                    A[i, k] = -row[t]
            b[i] = mp.fsum(row[r] * mp.mpf(float(gr)) for r, gr in zip(R, g_R, strict=True))
        x = mp.lu_solve(A, b)
        return np.array([float(v) for v in x])


def brute_force_discounted(P, C, beta, admissible=None):
    """The least discounted value vector over all deterministic policies (it is optimal in
    every state at once, Puterman Theorem 6.2.10): ``(values, policy)``."""
    A, S, _ = P.shape
    choices = [[a for a in range(A) if admissible is None or admissible[s][a]] for s in range(S)]
    best = (None, None)
    for pol in itertools.product(*choices):
        Ppi = P[list(pol), np.arange(S)]
        v = np.linalg.solve(np.eye(S) - beta * Ppi, C[np.arange(S), list(pol)])
        if best[0] is None or v.sum() < best[0].sum() - 1e-12:
            best = (v, pol)
    return best


def admission_control(B=10, arrival=0.5, service=0.6):
    """Admission control (Altman 1999, ch. 5 style): queue 0..B, an arrival with
    probability ``arrival`` is admitted or rejected, a service completes with probability
    ``service``. Metrics: ``queue`` (the length) and ``throughput`` (arrival admitted)."""
    S = B + 1
    P = np.zeros((2, S, S))
    thr = np.zeros((S, 2))
    for q in range(S):
        for a in (0, 1):  # 0 reject, 1 admit
            admit = arrival if (a == 1 and q < B) else 0.0
            dep = service if q > 0 else 0.0
            # arrival and departure independent within the step
            up = admit * (1 - dep)
            down = dep * (1 - admit)
            P[a, q, min(q + 1, B)] += up
            P[a, q, max(q - 1, 0)] += down
            P[a, q, q] += 1 - up - down
            thr[q, a] = admit
    queue = np.repeat(np.arange(S, dtype=float)[:, None], 2, axis=1)
    return MDP.from_arrays(P, {"queue": queue, "throughput": thr}, actions=("reject", "admit"))


def rate_queue(B, w, arrival=0.45, rates=(0.0, 0.4, 0.8), power=(0.0, 1.0, 4.0)):
    """The service-rate queue of issue 37: buffer 0..B, an arrival with probability
    ``arrival``, a service completion with the chosen rate (0, 0.4 or 0.8 at power 0, 1
    or 4), arrival and service independent within a step; cost ``queue + w * power``.
    The greedy start "never serve" drains into the full buffer through B transient
    states (Bertsekas 2012, §5.6.1-style service-rate control)."""
    return service_queue(n=B + 1, rates=rates, power=power, arrival=arrival, w=w)


def highs_average(model, cost):
    """The optimal gain by the unichain occupation-measure LP, solved by HiGHS's dual
    simplex (scipy), tight tolerances: ``min c x, sum_a x(j, a) = sum P(j | s, a)
    x(s, a), sum x = 1, x >= 0``. Its value is accurate to the simplex tolerances (about
    1e-7 relative on the queues: a vertex cannot resolve masses of 1e-9 that move the
    gain by 3e-7), so it checks an exact answer loosely; :func:`average_bracket` checks
    it tightly. Communicating models (the LP's value is then the optimum from every
    start)."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    S, L = model.n_states, model.n_pairs
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    res = linprog(
        cost,
        A_eq=sp.vstack([E - model.P.T, np.ones((1, L))]),
        b_eq=np.r_[np.zeros(S), 1.0],
        bounds=(0, None),
        method="highs-ds",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    assert res.status == 0, res.message
    return float(res.fun)


def average_bracket(model, cost, policy):
    """Odoni's bracket on the optimal gain from a deterministic ``policy`` (a vector of
    actions), by dense algebra independent of secopt's sparse solves: the policy's bias
    ``h`` (``(I - P_pi) h = c_pi - g``, ``h`` zero at its recurrent class's first state)
    and ``D = min_a (c + P h) - h``; then ``min D <= g* <= g`` where the optimal gain is
    constant (a weakly communicating model; Puterman Theorem 8.5.5). Returns
    ``(lower, gain)``: the policy is optimal to ``gain - lower``. Unichain policies."""
    S = model.n_states
    pair = model.pair_index()[np.arange(S), policy]
    Ppi = model.P[pair].toarray()
    g = cesaro_gain(Ppi, cost[pair])
    ref = int(np.argmax(np.abs(np.linalg.svd(np.eye(S) - Ppi.T)[2][-1])))
    M = np.eye(S) - Ppi
    M[ref] = 0.0
    M[ref, ref] = 1.0
    rhs = cost[pair] - g
    rhs[ref] = 0.0
    h = np.linalg.solve(M, rhs)
    q = cost + model.P @ h
    D = np.minimum.reduceat(q, model.state_starts) - h
    return float(D.min()), float(g[model.start])


def birth_death(n, up, down):
    """A dense birth-death chain on ``0..n-1``: up with probability ``up``, down with
    ``down``, else stay (reflecting ends). Its law is ``p(k) ~ (up / down)^k`` (detailed
    balance)."""
    P = np.zeros((n, n))
    k = np.arange(n)
    P[k[:-1], k[1:]] = up
    P[k[1:], k[:-1]] = down
    P[k, k] = 1.0 - P.sum(axis=1)
    return P
