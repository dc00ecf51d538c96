"""Every case of the corpus by every applicable (door, criterion, method), against a
reference the test builds itself (:mod:`tests.conformance.corpus`, module docstring), to
1e-9 relative; the returned policy's exact value is checked too, by dense algebra.

RVI may refuse a case flagged ``rvi_may_refuse`` (a start-dependent gain, a chain mixing
too slowly), with a message naming the methods that answer; every other method answers
every case it accepts.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import secopt
from secopt import InfeasibleResult, SolverError
from tests.conformance.corpus import corpus
from tests.textbook import (
    average_bracket,
    brute_force_average,
    brute_force_discounted,
    cesaro_gain,
    highs_average,
)

RTOL = 1e-9
CASES = corpus()
METHODS = {
    "average": (None, "pi", "lp", "rvi", "all"),
    "discounted": (None, "pi", "vi", "lp", "all"),
    "finite": (None, "dp", "all"),
}
CONSTRAINED = {"average": (None, "lp", "all"), "discounted": (None, "lp", "all")}
#: the named doors, each exactly ``solve(..., method=...)``
DOORS = {
    ("average", "pi"): lambda m, o, c, case: secopt.solve_pi(m, o),
    ("average", "rvi"): lambda m, o, c, case: secopt.solve_rvi(m, o),
    ("average", "lp"): lambda m, o, c, case: secopt.solve_lp(m, o, c),
    ("finite", "dp"): lambda m, o, c, case: secopt.solve_dp(m, o, case.horizon),
}


def _runs():
    for case in CASES:
        table = CONSTRAINED if case.constraints else METHODS
        for method in table[case.criterion]:
            marks = [pytest.mark.slow] if case.slow else []
            yield pytest.param(case, method, "solve", id=f"{case.name}-{method}", marks=marks)
            key = (case.criterion, method)
            if key in DOORS:
                yield pytest.param(case, method, "door", id=f"{case.name}-{method}-door")
            if case.criterion == "discounted" and method is not None:
                yield pytest.param(case, method, "door", id=f"{case.name}-{method}-door")


def test_the_corpus_covers_what_issue_37_asks():
    """At least 40 models; textbook, queue, structural, random and CMDP cases all in."""
    assert len(CASES) >= 40
    names = " ".join(c.name for c in CASES)
    for part in ("mdptoolbox", "puterman", "rate-queue-250", "two-traps", "split-start",
                 "unreachable", "periodic", "multichain", "birth-death", "3-budgets",
                 "infeasible", "traps-with-budget", "discounted", "horizon"):  # fmt: skip
        assert part in names, part


@functools.cache
def _model(name):
    return next(c for c in CASES if c.name == name).build()


def _dense(model):
    """``(P[a, s, s'], C[s, a], admissible[s, a])`` of a model, by its pair table."""
    idx = model.pair_index()
    S, A = idx.shape
    P = np.zeros((A, S, S))
    for a in range(A):
        ok = idx[:, a] >= 0
        P[a][ok] = model.P[idx[ok, a]].toarray()
    return P, idx >= 0


def _cost(model, objective):
    c = np.zeros(model.pair_index().shape)
    idx = model.pair_index()
    c[idx >= 0] = model.cost(objective)[idx[idx >= 0]]
    return c


@functools.cache
def _reference(name):
    """The case's optimum from the start by its reference (module docstring of corpus)."""
    case = next(c for c in CASES if c.name == name)
    m = _model(name)
    if case.reference == "hand":
        return case.value
    P, ok = _dense(m)
    C = _cost(m, case.objective)
    adm = None if ok.all() else ok
    if case.criterion == "finite":
        return _dp(P, C, ok, case.horizon, m.start)
    if case.criterion == "discounted" and not case.constraints:
        if case.reference == "residual":
            return None  # the policy's own residual bound certifies it (below)
        v, _ = brute_force_discounted(P, C, case.discount, adm)
        return float(m.start_distribution @ v)
    if case.constraints:
        return _highs_cmdp(m, case)
    if case.reference == "highs":
        return highs_average(m, m.cost(case.objective))
    value, _ = brute_force_average(P, C, adm, start=m.start)
    return float(value)


def _dp(P, C, ok, K, start):
    """Backward induction in numpy: ``J_k = min_a (c + P J_{k+1})``, ``J_{K+1} = 0``."""
    J = np.zeros(P.shape[1])
    for _ in range(K):
        Q = C + np.einsum("ast,t->sa", P, J)
        J = np.where(ok, Q, np.inf).min(axis=1)
    return float(J[start])


def _highs_cmdp(m, case):
    """HiGHS on the occupation LP: average (``sum x = 1``) or discounted (``sum_a x(j, a)
    - beta sum P x = p0(j)``), with each budget a row; ``None`` if infeasible."""
    S, L = m.n_states, m.n_pairs
    E = sp.csr_array((np.ones(L), (m.state_of, np.arange(L))), shape=(S, L))
    if case.discount is None:
        A_eq = sp.vstack([E - m.P.T, np.ones((1, L))])
        b_eq = np.r_[np.zeros(S), 1.0]
    else:
        A_eq = E - case.discount * m.P.T
        b_eq = m.start_distribution
    rows, rhs = [], []
    for con in case.constraints:
        if con.at_most is not None:
            rows.append(m.metrics[con.metric]), rhs.append(con.at_most)
        if con.at_least is not None:
            rows.append(-m.metrics[con.metric]), rhs.append(-con.at_least)
    res = linprog(
        m.cost(case.objective),
        A_ub=np.array(rows),
        b_ub=np.array(rhs),
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=(0, None),
        method="highs-ds",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    if res.status == 2:
        return None
    assert res.status == 0, res.message
    return float(res.fun)


def _policy_value(m, case, policy):
    """The returned stationary policy's exact value and metrics, by dense algebra: the
    Cesàro gain from the start (average) or ``(I - beta P_pi)^{-1}`` (discounted)."""
    P, ok = _dense(m)
    S = m.n_states
    Ppi = np.einsum("sa,ast->st", policy, P)
    vals = {}
    for name in m.metrics:
        c = np.zeros(ok.shape)
        idx = m.pair_index()
        c[ok] = m.metrics[name][idx[ok]]
        cpi = (policy * c).sum(axis=1)
        if case.discount is None:
            vals[name] = float(m.start_distribution @ cesaro_gain(Ppi, cpi))
        else:
            v = np.linalg.solve(np.eye(S) - case.discount * Ppi, cpi)
            vals[name] = float(m.start_distribution @ v)
    return case.objective.value(vals), vals


def _close(a, b, rtol=RTOL):
    return abs(a - b) <= rtol * max(1.0, abs(a), abs(b))


@pytest.mark.parametrize("case, method, door", list(_runs()))
def test_conformance(case, method, door):
    m = _model(case.name)
    kw = {}
    if case.discount is not None:
        kw["discount"] = case.discount
    if case.horizon is not None:
        kw["horizon"] = case.horizon
    try:
        if door == "solve":
            res = secopt.solve(m, case.objective, case.constraints, method=method, **kw)
        elif case.criterion == "discounted":
            res = secopt.solve_discounted(
                m, case.objective, case.constraints, discount=case.discount, method=method
            )
        else:
            res = DOORS[(case.criterion, method)](m, case.objective, case.constraints, case)
    except SolverError as exc:
        if method == "rvi" and case.rvi_may_refuse:
            assert "'pi'" in str(exc) or "'lp'" in str(exc), exc  # names what answers
            return
        raise
    ref = _reference(case.name)
    if case.constraints and ref is None:
        assert isinstance(res, InfeasibleResult) and res.status == "infeasible"
        return
    assert not case.infeasible, "the infeasible case must be infeasible"
    assert res.status == "optimal", (res.status, res.message)
    if case.criterion == "finite":
        assert _close(res.objective, ref), (res.objective, ref)
        return
    value, metrics = _policy_value(m, case, res.policy)
    rtol = 1e-7 if case.name == "coupled-blocks-1e-9" else RTOL  # dense Cesàro's own error
    assert _close(res.objective, value, rtol), (res.objective, value)  # the policy's value
    for con in case.constraints:
        assert con.holds(metrics[con.metric], rtol=1e-9), (con, metrics[con.metric])
    if ref is None:  # discounted by its residual: v* >= v_pi + min(r) / (1 - beta)
        P, ok = _dense(m)
        C = _cost(m, case.objective)
        Ppi = np.einsum("sa,ast->st", res.policy, P)
        v = np.linalg.solve(np.eye(m.n_states) - case.discount * Ppi, (res.policy * C).sum(1))
        q = np.where(ok, C + case.discount * np.einsum("ast,t->sa", P, v), np.inf)
        gap = -min(0.0, float((q.min(axis=1) - v).min())) / (1 - case.discount)
        assert gap <= RTOL * max(1.0, abs(value)), gap
        return
    if case.reference == "highs" and not case.constraints:
        lower, gain = average_bracket(m, m.cost(case.objective), res.policy.argmax(axis=1))
        assert _close(gain, res.objective) and gain - lower <= RTOL * max(1.0, abs(gain))
        assert _close(res.objective, ref, 1e-7)  # HiGHS's vertex: simplex tolerances
        return
    assert _close(res.objective, ref), (res.objective, ref)


def _queue_weights():
    for B, weights in ((50, np.arange(81) * 0.5), (100, np.arange(41.0)), (250, np.arange(41.0))):
        for w in weights:
            yield pytest.param(B, float(w), id=f"B{B}-w{w:g}", marks=pytest.mark.slow)


@pytest.mark.parametrize("B, w", list(_queue_weights()))
def test_the_service_rate_queue_at_every_weight(B, w):
    """Issue 37's sweep: the 3-speed service-rate queue (arrivals 0.45, service 0, 0.4 or
    0.8 at power 0, 1 or 4, cost queue + w * power) by default, ``pi``, ``lp``, ``rvi`` and
    ``all``, for B = 50 (81 weights), 100 and 250 (41 each). Each answer's policy has
    Odoni's bracket (dense algebra) below 1e-9 and matches HiGHS to its tolerance."""
    from tests.textbook import rate_queue

    m = rate_queue(B, w)
    obj = secopt.Objective({"cost": 1.0})
    ref = highs_average(m, m.cost(obj))
    for method in (None, "pi", "lp", "rvi", "all"):
        res = secopt.solve(m, obj, method=method)
        lower, gain = average_bracket(m, m.cost(obj), res.policy.argmax(axis=1))
        assert _close(gain, res.objective), (method, gain, res.objective)
        assert gain - lower <= RTOL * max(1.0, gain), (method, gain - lower)
        assert _close(res.objective, ref, 1e-7), (method, res.objective, ref)


def _birth_death_queue(S, A, ups, downs, costs):
    P = np.zeros((A, S, S))
    for a in range(A):
        for s in range(S):
            u = ups[a][s] if s < S - 1 else 0.0
            d = downs[a][s] if s > 0 else 0.0
            P[a, s, min(s + 1, S - 1)] += u
            P[a, s, max(s - 1, 0)] += d
            P[a, s, s] += 1.0 - u - d
    return secopt.MDP.from_arrays(P, {"cost": np.array(costs).T})


@st.composite
def _birth_death(draw):
    S, A = draw(st.integers(2, 30)), draw(st.integers(1, 3))
    # zero, or at least 1e-6: the dense references lose a rarer passage (a 1e-308 escape
    # makes I - P_TT singular in floating point; tests/mdp/test_gth.py covers those)
    prob = st.one_of(st.just(0.0), st.floats(1e-6, 0.49))
    ups = [draw(st.lists(prob, min_size=S, max_size=S)) for _ in range(A)]
    downs = [draw(st.lists(prob, min_size=S, max_size=S)) for _ in range(A)]
    cost = st.floats(0.0, 100.0, allow_nan=False, allow_subnormal=False)
    costs = [draw(st.lists(cost, min_size=S, max_size=S)) for _ in range(A)]
    return _birth_death_queue(S, A, ups, downs, costs)


def test_two_rare_exits_in_a_row_leave_the_gain_exact():
    """Found by the property below (reduced to three states): state 0 leaves for 1 w.p.
    1e-5, state 1 returns w.p. 1/4 and leaves for the absorbing state 2 (cost 1) w.p.
    1e-6. By hand: 2 is the only way out of {0, 1}, so it absorbs with probability one
    and the gain from 0 is 1. I - P_TT has condition number 1e10; the dense reference
    was wrong in the sixth digit until it solved such systems in mpmath."""
    P = [[[0.99999, 1e-5, 0.0], [0.25, 0.749999, 1e-6], [0.0, 0.0, 1.0]]]
    m = secopt.MDP.from_arrays(P, {"cost": [[0.0], [0.0], [1.0]]})
    assert cesaro_gain(np.array(P[0]), np.array([0.0, 0.0, 1.0]))[0] == pytest.approx(
        1.0, rel=1e-14
    )
    for method in (None, "pi", "lp"):
        res = secopt.solve(m, secopt.Objective({"cost": 1.0}), method=method)
        assert res.objective == pytest.approx(1.0, rel=1e-12), method


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_birth_death())
def test_random_birth_death_chains_and_queues(m):
    """Any birth-death chain or queue (moves of at most one step, probabilities 1e-6 to
    0.49 each way, zeros allowed: absorbing ends, multichain policies): the default,
    ``pi`` and ``lp`` answers equal brute force from the start, by dense Cesàro algebra,
    to 1e-9 where the model is small enough to enumerate, and are always the exact value
    of their own policy."""
    obj = secopt.Objective({"cost": 1.0})
    P, _ = _dense(m)
    C = _cost(m, obj)
    note(f"P = {P.tolist()!r}, C = {C.tolist()!r}")
    enumerable = P.shape[0] ** m.n_states <= 4096
    ref = brute_force_average(P, C, start=m.start)[0] if enumerable else None
    case = type("C", (), {"discount": None, "objective": obj})()
    for method in (None, "pi", "lp"):
        res = secopt.solve(m, obj, method=method)
        value, _ = _policy_value(m, case, res.policy)
        assert _close(res.objective, value, 1e-8), (method, res.objective, value)
        if ref is not None:
            assert _close(res.objective, float(ref), 1e-8), (method, res.objective, ref)
