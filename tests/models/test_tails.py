"""Untruncated evaluation of extended policies against independent references."""

import math

import mpmath as mp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from secopt import (
    Channel,
    Objective,
    System,
    evaluate_policy,
    evaluate_threshold,
    known_model,
    solve_rvi,
    unknown_model,
)
from secopt.models import tails
from secopt.models.extension import estimation
from secopt.models.tails import untruncated


def _u(model, pol):
    pol = model.deterministic(np.asarray(pol, dtype=int)) if np.ndim(pol) == 1 else pol
    return untruncated(model, pol, evaluate_policy(model, pol), estimation(model).tails)


@pytest.mark.parametrize("lams", [(0.6, 0.6), (0.6, 0.8), (0.9, 0.35)])
@pytest.mark.parametrize("T", [0, 1, 2, 3])
@pytest.mark.parametrize("build, N", [(known_model, 4), (known_model, 12), (unknown_model, 5)])
def test_threshold_policies_equal_the_closed_form(paper_system, lams, T, build, N):
    """ "transmit iff n >= T" extended beyond N is the same threshold policy, whose exact
    metrics are known in closed form (secopt.plant.threshold, an independent derivation by
    matrix generating functions of the lumped receiver chain): equal to 1e-12 at every N,
    and inf exactly where the closed form is."""
    ch = Channel(*lams)
    ex = evaluate_threshold(paper_system, ch, T).metrics
    m = build(paper_system, ch, N)
    u = _u(m, m.layout.coordinate("n") >= T)
    for k, v in ex.items():
        if math.isinf(v):
            assert u.metrics[k] == math.inf and u.status[k] == "inf" and "rho(T)" in u.reasons[k]
        else:
            assert u.metrics[k] == pytest.approx(v, rel=1e-12), k
            assert u.status[k] == "exact"


def _extend(policy_grid, N, N2):
    """The extension rule on a larger truncation: state (n, n_e) of the N2 model takes the
    action of (min(n, N), min(n_e, N))."""
    idx = np.minimum(np.arange(N2 + 1), N)
    return policy_grid[np.ix_(idx, idx)].ravel()


def _survival_radius(m, policy, tail):
    """rho(T_pi) on the recurrent states: the per-step survival of the counter beyond N."""
    W = policy[m.state_of, m.action_of]
    Wm = sp.csr_array((W, (m.state_of, np.arange(m.n_pairs))), shape=(m.n_states, m.n_pairs))
    Tpi = (Wm @ tail.survive).toarray()
    rec = np.flatnonzero(evaluate_policy(m, policy).distribution > 0)
    return max(abs(np.linalg.eigvals(Tpi[np.ix_(rec, rec)])))


@pytest.mark.parametrize("lam_e", [0.85, 0.45])
def test_truncated_values_of_the_extension_converge_at_the_predicted_rate(paper_system, lam_e):
    """The RVI optimum at N = 12 (beta = 0.05, lambda = 0.65), which waits at some boundary
    states, evaluated on models truncated at N2 = 24, 36, 48 by the extension rule. The
    theory: the truncation error of E[tr P_e] behaves like (rho(T) rho(A)^2)^N2, rho(T) the
    survival rate of n_e beyond N. For lambda_e = 0.85 that product is below 1: the
    truncated values converge to the untruncated one, the error shrinking by about the
    predicted factor per 12 steps. For lambda_e = 0.45 it is above 1: the untruncated value
    is inf and the truncated values grow by about that factor."""
    N = 12
    m = known_model(paper_system, Channel(0.65, lam_e), N)
    r = solve_rvi(m, Objective.information_tradeoff(0.05))
    grid = r.grid()
    assert 0 < grid.sum() < grid.size
    u = _u(m, r.policy)
    rate = (
        _survival_radius(m, r.policy, estimation(m).tails[1]) * paper_system.spectral_radius**2
    ) ** 12
    vals = []
    for N2 in (24, 36, 48):
        m2 = known_model(paper_system, Channel(0.65, lam_e), N2)
        ext = _extend(grid, N, N2)
        vals.append(evaluate_policy(m2, ext).metrics)
        u2 = _u(m2, ext.astype(int))  # the same extended policy, seen from a larger model
        for k, v in u.metrics.items():
            assert u2.metrics[k] == pytest.approx(v, rel=1e-12), (N2, k)
    if lam_e == 0.85:
        assert set(u.status.values()) == {"exact"} and rate < 1
        err = [
            {
                k: abs(v[k] - u.metrics[k]) / u.metrics[k]
                for k in ("estimation_error", "eavesdropper_error", "information")
            }
            for v in vals
        ]
        assert err[-1]["estimation_error"] < 1e-9 and err[-1]["information"] < 1e-12
        assert (
            err[2]["eavesdropper_error"]
            < err[1]["eavesdropper_error"]
            < err[0]["eavesdropper_error"]
        )
        ratio = err[2]["eavesdropper_error"] / err[1]["eavesdropper_error"]
        assert rate / 3 < ratio < rate * 3
    else:
        assert u.metrics["eavesdropper_error"] == math.inf and rate > 1
        ratio = vals[2]["eavesdropper_error"] / vals[1]["eavesdropper_error"]
        assert rate / 3 < ratio < rate * 3


def test_unknown_model_extension_converges(paper_system):
    """The unknown model at N = 4 against the same policy on models with N2 = 5, 7, 9, 11:
    state (n, b) of the larger model takes the action of (min(n, 4), the belief of the last
    4 decisions of b's history). Two independent checks: (i) the untruncated evaluation on
    every larger model (a different state space, other tails) equals the N = 4 one to
    1e-12; (ii) the truncated values tend to it, the error of E[tr P_e] shrinking by
    (rho(T) rho(A)^2)^2 per two steps; this policy always transmits, so the eavesdropper's
    counter survives a step with probability rho(T) = 1 - lambda_e = 0.5."""
    ch = Channel(0.7, 0.5)
    N = 4
    m = unknown_model(paper_system, ch, N)
    r = solve_rvi(m, Objective.information_tradeoff(0.2))
    u = _u(m, r.policy)
    bsN = estimation(m).params.beliefs
    errs = []
    for N2 in (5, 7, 9, 11):
        m2 = unknown_model(paper_system, ch, N2)
        bs = estimation(m2).params.beliefs
        L = np.minimum(bs.length, N)
        small = (2**L - 1) + (bs.bits & ((1 << L) - 1))
        assert np.all(bsN.length[small] == L)
        n2, b2 = m2.layout.coordinate("n"), m2.layout.coordinate("belief")
        src = m.layout.grid(r.transmit_probability)[np.minimum(n2, N), small[b2]]
        u2 = _u(m2, src.astype(int))
        for k, v in u.metrics.items():
            assert u2.metrics[k] == pytest.approx(v, rel=1e-12), (N2, k)
        t = evaluate_policy(m2, src).metrics
        errs.append(u.metrics["eavesdropper_error"] - t["eavesdropper_error"])
    rate = ((1 - ch.eavesdrop) * paper_system.spectral_radius**2) ** 2
    assert all(e > 0 for e in errs)
    for a, b in zip(errs[:-1], errs[1:], strict=True):
        assert b / a == pytest.approx(rate, rel=0.05)


def test_high_precision_reference(paper_system):
    """50-digit mpmath, from scratch: the truncated chain's stationary law (dense solve),
    then the level process of n_e summed term by term with tr f^m recomputed in mpmath,
    for a policy that waits at some boundary states (N = 5, lambda = 0.7, lambda_e = 0.8)."""
    N, lam, lam_e = 5, 0.7, 0.8
    m = known_model(paper_system, Channel(lam, lam_e), N)
    act = np.ones(m.n_states, dtype=int)
    act[[m.layout.index(n=1, n_e=N), m.layout.index(n=0, n_e=N), m.layout.index(n=2, n_e=3)]] = 0
    u = _u(m, act)
    mp.mp.dps = 50
    S = m.n_states
    pol = m.deterministic(act)
    P = mp.matrix(m.policy_matrix(pol).toarray().tolist())
    M = mp.eye(S) - P.T
    for j in range(S):
        M[S - 1, j] = 1
    rhs = mp.matrix([0] * (S - 1) + [1])
    p = mp.lu_solve(M, rhs)
    A = mp.matrix(paper_system.A.tolist())
    X = mp.matrix(paper_system.P_bar.tolist())
    tr = []
    for _ in range(400):
        tr.append(X[0, 0] + X[1, 1])
        X = A * X * A.T + mp.eye(2)
    ne = m.layout.coordinate("n_e")
    cost = [
        lam_e * tr[0] + (1 - lam_e) * tr[min(ne[s] + 1, N)] if act[s] else tr[min(ne[s] + 1, N)]
        for s in range(S)
    ]
    truncated = mp.fsum(p[s] * cost[s] for s in range(S))
    assert float(truncated) == pytest.approx(
        evaluate_policy(m, pol).metrics["eavesdropper_error"], rel=1e-13
    )
    # level process on the boundary column n_e = N: no eavesdrop success keeps n_e growing
    surv = [(1 - lam_e) if act[s] else mp.mpf(1) for s in range(S)]
    q = [mp.mpf(0)] * S
    for s in range(S):
        if ne[s] == N - 1:
            for t in range(S):
                if ne[t] == N:
                    q[t] += p[s] * P[s, t]
    corr = mp.mpf(0)
    for ell in range(380):
        corr += mp.fsum(q[s] * surv[s] * (tr[N + ell + 1] - tr[N]) for s in range(S) if ne[s] == N)
        q = [
            mp.fsum(q[s] * P[s, t] for s in range(S) if ne[s] == N) if ne[t] == N else 0
            for t in range(S)
        ]
    assert u.metrics["eavesdropper_error"] == pytest.approx(float(truncated + corr), rel=1e-12)
    assert u.status["eavesdropper_error"] == "exact"


def test_never_transmitting_reaches_the_lyapunov_limit():
    """Stable A, never transmit: both counters grow forever, so E[tr P] = tr P_inf with
    P_inf = A P_inf A' + Q (scipy's Lyapunov solver, independent), and information is 0."""
    s = System([[0.8, 0.3], [0.0, 0.5]], [[1.0, 0.0]], np.eye(2), [[1.0]])
    m = known_model(s, Channel(0.6, 0.5), 6)
    u = _u(m, np.zeros(m.n_states))
    ref = np.trace(sla.solve_discrete_lyapunov(s.A, s.Q))
    assert u.metrics["estimation_error"] == pytest.approx(ref, rel=1e-12)
    assert u.metrics["eavesdropper_error"] == pytest.approx(ref, rel=1e-12)
    assert u.metrics["information"] == 0.0 and u.status["estimation_error"] == "exact"


def test_never_transmitting_unstable_is_infinite(paper_system, channel):
    m = known_model(paper_system, channel, 6)
    u = _u(m, np.zeros(m.n_states))
    assert (
        u.metrics["estimation_error"] == math.inf
        and "never resets" in u.reasons["estimation_error"]
    )


def test_too_large_tail_is_marked_truncation_driven(paper_system, channel, monkeypatch):
    monkeypatch.setattr(tails, "MAX_KRONECKER_UNKNOWNS", 3)
    m = known_model(paper_system, channel, 6)
    pol = np.ones(m.n_states)
    u = _u(m, pol)
    ev = evaluate_policy(m, pol)
    assert u.status["estimation_error"] == "truncation-driven"
    assert u.metrics["estimation_error"] == ev.metrics["estimation_error"]
    assert "unknowns" in u.reasons["estimation_error"]


def test_a_policy_evaluated_again_gets_the_same_answer_in_its_own_dictionaries(paper_system):
    """The per-model cache returns what a fresh evaluation gives (computed here with the
    cache bypassed), to the bit; a caller's changes to one answer do not reach the next;
    another policy is not served the first one's answer."""
    m = known_model(paper_system, Channel(0.6, 0.8), 12)
    n = m.layout.coordinate("n")
    pol = m.deterministic((n >= 2).astype(int))
    first = _u(m, pol)
    first.metrics["estimation_error"] = -1.0
    ts = estimation(m).tails
    again = untruncated(m, pol.copy(), evaluate_policy(m, pol), ts)
    fresh = tails._untruncated(m, pol, evaluate_policy(m, pol), ts)
    assert again.metrics == fresh.metrics and again.status == fresh.status
    other = _u(m, m.deterministic((n >= 3).astype(int)))
    assert other.metrics["estimation_error"] != again.metrics["estimation_error"]


def test_a_cross_check_pays_for_each_policys_tails_once(paper_system, monkeypatch):
    """``method = "all"`` runs LP, RVI and PI, which return the same policy here: its
    untruncated evaluation is computed once per (model, policy), not once per method."""
    from secopt import Problem

    seen = []
    inner = tails._untruncated

    def counted(model, policy, evaluation, tails_):
        seen.append((id(model), tails._policy_key(policy)))
        return inner(model, policy, evaluation, tails_)

    monkeypatch.setattr(tails, "_untruncated", counted)
    p = Problem(paper_system, Channel(0.6, 0.6), Objective.information_tradeoff(0.3), truncation=20)
    r = p.replace(method="all").solve()
    assert r.crosscheck is not None and seen
    assert len(seen) == len(set(seen)), seen


def _rare_corner_policy(m, N, eps):
    """Transmit everywhere but the corner (N, N), where transmit with probability ``eps``:
    the policy the rate-constrained design returns on the paper's corner case (issue 40)."""
    pol = np.zeros((m.n_states, 2))
    pol[:, 1] = 1.0
    corner = m.layout.index(n=N, n_e=N)
    pol[corner] = [1.0 - eps, eps]
    return pol


@pytest.mark.parametrize(
    "eps",
    [pytest.param(e, marks=pytest.mark.slow) for e in (3.62092717e-18, 1e-30, 1e-8)],
)
def test_a_reset_rarer_than_rounding_keeps_the_information_finite(paper_system, eps):
    """The paper's system with lambda = 0.7523, lambda_e = 0.8928, N = 11, and the corner
    left with probability ``eps`` (3.6e-18 is what the LP returns, test below): the rows
    of T_pi are one to rounding, yet information is charged on the resets themselves, so
    its tail is finite. Reference, independent of secopt's solves: 50-digit mpmath from
    the model's pair data (each row normalised) and the policy, the truncated chain's
    stationary law p by a
    dense solve, then the level process of n_e in closed form,

        Delta = sum_j d_{N+j} q0 T^j (I - T)^{-1} kappa
              = d_inf q0 (I - T)^{-2} kappa + sum_j (d_{N+j} - d_inf) q0 T^j (I - T)^{-1} kappa

    (phi(N + l + 1) - phi(N) = sum_{j <= l} d_{N+j}, the order of summation swapped), with
    d_m = phi(m + 1) - phi(m) from log det f^m(P_bar) recomputed in mpmath and d_inf the log
    of the unstable eigenvalue (1 + sqrt(0.1), here of A as stored)."""
    N, lam, lam_e = 11, 0.7523, 0.8928
    m = known_model(paper_system, Channel(lam, lam_e), N)
    pol = _rare_corner_policy(m, N, eps)
    u = _u(m, pol)
    assert u.status["information"] == "exact" and math.isfinite(u.metrics["information"])
    mp.mp.dps = 50
    S = m.n_states
    Pd = m.P.toarray()
    # the policy's rows as stored, [1.0, eps], sum to 1 + eps: normalised in mpmath too
    w = [
        [
            mp.mpf(float(pol[m.state_of[l], m.action_of[l]]))
            / mp.fsum(map(mp.mpf, pol[m.state_of[l]]))
        ]
        for l in range(m.n_pairs)
    ]
    Ppi = mp.matrix(S, S)
    for l in range(m.n_pairs):
        s, succ = int(m.state_of[l]), np.flatnonzero(Pd[l])
        # each pair's row as stored sums to one within 1e-16, a leak far above eps: the
        # chain the data mean has the rows normalised, in mpmath
        row = [mp.mpf(float(Pd[l, t])) for t in succ]
        total = mp.fsum(row)
        for t, v in zip(succ, row, strict=True):
            Ppi[s, int(t)] += w[l][0] * v / total
    M = mp.eye(S) - Ppi.T
    for j in range(S):
        M[S - 1, j] = 1
    p = mp.lu_solve(M, mp.matrix([0] * (S - 1) + [1]))
    info = m.metrics["information"]
    truncated = mp.fsum(
        p[int(m.state_of[l])] * w[l][0] * mp.mpf(float(info[l])) for l in range(m.n_pairs)
    )
    ne = m.layout.coordinate("n_e")
    B = [int(s) for s in np.flatnonzero(ne == N)]
    q0 = mp.matrix(1, len(B))
    for i, t in enumerate(B):
        q0[0, i] = mp.fsum(p[int(s)] * Ppi[int(s), t] for s in np.flatnonzero(ne == N - 1))
    T = mp.matrix(len(B), len(B))
    for i, s in enumerate(B):
        for j, t in enumerate(B):
            T[i, j] = Ppi[s, t]
    pair = m.pair_index()
    kappa = mp.matrix([w[pair[s, 1]][0] * mp.mpf(lam_e) for s in B])
    IT = mp.eye(len(B)) - T
    h = mp.lu_solve(IT, kappa)
    h2 = mp.lu_solve(IT, h)
    with mp.workdps(150):  # det f^m(P_bar) cancels ~m log10(1.73) digits
        A = mp.matrix(paper_system.A.tolist())
        X = mp.matrix(paper_system.P_bar.tolist())
        logdet = []
        for _ in range(N + 130):
            logdet.append(mp.log(mp.det(X)))
            X = A * X * A.T + mp.matrix(paper_system.Q.tolist())
        increments = [(b - a) / 2 for a, b in zip(logdet[N:-1], logdet[N + 1 :], strict=True)]
        # the float A's unstable eigenvalue (1 + sqrt(0.1) for the decimal entries)
        d_inf = mp.fsum(mp.log(abs(e)) for e in mp.eig(A)[0] if abs(e) > 1)
    assert abs(increments[-1] - d_inf) < mp.mpf(10) ** -30  # the rest: far below 1e-12
    delta = d_inf * (q0 * h2)[0, 0]
    q = q0
    for d in increments:
        delta += (d - d_inf) * (q * h)[0, 0]
        q = q * T
    assert u.metrics["information"] == pytest.approx(float(truncated + delta), rel=1e-12)


def test_the_papers_corner_case_reports_a_finite_information(paper_system):
    """The rate-constrained design on the paper's corner case (issue 40): the LP leaves the
    corner with probability 3.6e-18 to meet transmission_rate >= 0.438994. Its reported
    information is the untruncated value of the returned policy (reference: the mpmath
    test above, at the same eps), finite and exact; the trace metrics are inf, with their
    growth rate as the reason."""
    from secopt import Constraint, Problem

    prob = Problem(
        system=paper_system,
        channel=Channel(0.7523, 0.8928),
        truncation=11,
        objective=Objective({"information": 1.0}),
        constraints=(Constraint("transmission_rate", at_least=0.438994),),
    )
    with pytest.warns(Warning):
        res = prob.solve("lp")
    m = prob.model()
    corner = res.policy[m.layout.index(n=11, n_e=11)]
    assert 0.0 < corner[1] < 1e-12
    ref = _u(m, res.policy)
    assert res.metrics["information"] == ref.metrics["information"]
    assert math.isfinite(res.metrics["information"]) and res.metric_status["information"] == "exact"
    assert res.metrics["estimation_error"] == math.inf
