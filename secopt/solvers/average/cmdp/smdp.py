r"""A basic constrained optimum: the design LP restricted to a few states, as a semi-Markov LP.

Given a deterministic *base* policy and a small set :math:`T` of states with candidate
actions, consider the policies that follow the base outside :math:`T` and may randomize
inside it. Watched only at its visits to :math:`T`, such a chain is semi-Markov: from a pair
:math:`(s, a)`, :math:`s \in T`, it takes one step and then follows the base policy on
:math:`H = T^c` until it returns to :math:`T`. With the base chain :math:`P_b` on :math:`H`,

.. math::
    (I - P_{b,HH})\,t = 1, \qquad (I - P_{b,HH})\,u_m = m_{b,H}, \qquad (I - P_{b,HH})\,Z = P_{b,HT}

give, for each candidate pair, the expected sojourn :math:`\tau(s,a) = 1 + P(s,a)_H\, t`,
the expected metric accumulated until the return :math:`R_m(s,a) = m(s,a) + P(s,a)_H\, u_m`
and the law of the next state of :math:`T`,
:math:`Q(s,a,\cdot) = P(s,a)_T + P(s,a)_H\, Z` (one sparse LU, hub states last, in the scaled
unknowns :math:`u/w` of :mod:`secopt.mdp.bias`). The long-run value of metric :math:`m` is
:math:`\sum R_m y` for the visit rates :math:`y(s,a) \ge 0` of the LP

.. math::
    \min_y R_c^T y \quad\text{s.t.}\quad \sum_a y(s',a) = \sum_{(s,a)} Q(s,a,s')\,y(s,a)\;\;(s' \in T),
    \qquad \tau^T y = 1, \qquad \sigma_k R_k^T y \le \sigma_k b_k,

which has :math:`|T|` + 1 + K rows. HiGHS's dual simplex returns a vertex: at most
:math:`|T|` + K variables are positive, so the policy :math:`\pi(a|s) = y(s,a)/\sum_a y(s,a)`
randomizes in at most as many states as there are tight bounds. Its row duals are the
multipliers. The randomization is then polished on the exact evaluation (:func:`polish`)
so that every tight bound holds to about 1e-13: by Newton's method in the randomized
states' log-odds :math:`\log(\pi(a_1|s)/\pi(a_0|s))`, with finite differences of
:data:`ODDS_STEP` (relative to the odds: a mixing probability of 1e-9 is resolved as well
as one of 0.5, where a step of 1e-7 in the probability left such a vertex 30-100 % off its
bounds), and where one state randomizes for one tight bound first by the Möbius fit of
:mod:`secopt.solvers.average.cmdp.mobius` (the metric is a ratio of affine functions of that state's
odds), which needs no step at all.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base.errors import SolverError
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, evaluate_policy
from secopt.mdp.linalg import scaled_m_matrix, solve_m_matrix
from secopt.mdp.objective import BoundRow, Objective
from secopt.solvers.average.cmdp.mobius import fit_odds

__all__ = ["RestrictedSolution", "restricted_optimum", "polish"]

#: HiGHS tolerances for the restricted LP
LP_TOL = 1e-10


@dataclasses.dataclass(frozen=True, eq=False)
class RestrictedSolution:
    """The restricted LP's vertex as a policy, its row multipliers and tight rows."""

    policy: np.ndarray
    mu: np.ndarray
    tight: np.ndarray
    randomized: np.ndarray


def _semi_markov(
    model: MDP, base: np.ndarray, T: np.ndarray, pairs: np.ndarray, metrics: dict, weight
):
    """Sojourns, accumulated metrics and return laws of the candidate ``pairs`` (module docstring)."""
    S = model.n_states
    inT = np.zeros(S, dtype=bool)
    inT[T] = True
    Pb = model.policy_matrix(model.deterministic(base))
    H = np.flatnonzero(~inT)
    # H states from which T is reached under the base policy (reverse search from T)
    rev = sp.csr_array(Pb.T)
    reach = np.zeros(S, dtype=bool)
    for s in T:
        reach[csg.breadth_first_order(rev, int(s), directed=True, return_predecessors=False)] = True
    Hr = H[reach[H]]
    pos = -np.ones(S, dtype=np.int64)
    pos[Hr] = np.arange(Hr.size)
    tpos = -np.ones(S, dtype=np.int64)
    tpos[T] = np.arange(T.size)
    PH = sp.csr_array(Pb[Hr][:, Hr])
    w = weight[Hr]
    M = scaled_m_matrix(PH, 1.0 / w, w)
    pol_b = model.deterministic(base)
    rhs = [np.ones(Hr.size)] + [model.policy_average(pol_b, v)[Hr] for v in metrics.values()]
    rhs.append(sp.csr_array(Pb[Hr][:, T]).toarray())
    # probability of ever leaving to an H state that never returns to T
    lost = np.flatnonzero(~inT & ~reach)
    rhs.append(np.asarray(sp.csr_array(Pb[Hr][:, lost]).sum(axis=1)).ravel())
    B = np.column_stack([r if r.ndim == 2 else r[:, None] for r in rhs])
    X = solve_m_matrix(M, B / w[:, None]) * w[:, None] if Hr.size else np.zeros((0, B.shape[1]))
    nm = len(metrics)
    t, U, Z, ell = X[:, 0], X[:, 1 : 1 + nm], X[:, 1 + nm : -1], X[:, -1]
    rows = sp.csr_array(model.P[pairs])
    to_H = sp.csr_array(rows[:, Hr])
    leak = (
        np.asarray(rows.sum(axis=1)).ravel()
        - np.asarray(to_H.sum(axis=1)).ravel()
        - np.asarray(sp.csr_array(rows[:, T]).sum(axis=1)).ravel()
    )
    # pairs that may move, at once or through H, to states that never return to T are dropped
    ok = leak + to_H @ ell <= 1e-12
    tau = 1.0 + to_H @ t
    R = {m: v[pairs] + to_H @ U[:, i] for i, (m, v) in enumerate(metrics.items())}
    Q = sp.csr_array(rows[:, T]).toarray() + to_H @ Z
    return ok, tau, R, Q


def restricted_optimum(
    model: MDP,
    objective: Objective,
    rows: Sequence[BoundRow],
    base: np.ndarray,
    T: np.ndarray,
    candidates: dict,
) -> RestrictedSolution:
    """Vertex of the design LP over the policies that follow ``base`` outside ``T`` and
    choose among ``candidates[s]`` inside it (module docstring)."""
    T = np.asarray(sorted(int(s) for s in T), dtype=np.int64)
    pidx = model.pair_index()
    pairs, owner = [], []
    for j, s in enumerate(T):
        for a in sorted(candidates[int(s)]):
            if pidx[s, a] >= 0:
                pairs.append(pidx[s, a])
                owner.append(j)
    pairs, owner = np.array(pairs, dtype=np.int64), np.array(owner, dtype=np.int64)
    needed = {"__objective__": model.cost(objective)}
    for r in rows:
        needed[r.metric] = model.metrics[r.metric]
    weight = model.magnitude(objective, tuple(rows))
    ok, tau, R, Q = _semi_markov(model, base, T, pairs, needed, weight)
    P = pairs.size
    E = np.zeros((T.size, P))
    E[owner, np.arange(P)] = 1.0
    A_eq = np.vstack([(E - Q.T)[1:], tau[None, :]]) if T.size else tau[None, :]
    b_eq = np.r_[np.zeros(max(T.size - 1, 0)), 1.0]
    scales = np.array([max(1.0, abs(r.bound)) for r in rows])
    A_ub = np.array([r.sign * R[r.metric] / s for r, s in zip(rows, scales, strict=True)]).reshape(
        len(rows), P
    )
    b_ub = np.array([r.sign * r.bound / s for r, s in zip(rows, scales, strict=True)])
    cost = R["__objective__"]
    cscale = max(float(np.max(np.abs(cost))), 1e-300)
    from scipy.optimize import linprog  # HiGHS; imported when needed (about 0.15 s)

    bounds = [(0.0, None if good else 0.0) for good in ok]
    res = linprog(
        cost / cscale,
        A_ub=A_ub if len(rows) else None,
        b_ub=b_ub if len(rows) else None,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs-ds",
        options={"primal_feasibility_tolerance": LP_TOL, "dual_feasibility_tolerance": LP_TOL},
    )
    if res.status != 0:
        raise SolverError(f"restricted design LP on {T.size} states failed: {res.message}")
    y = np.maximum(res.x, 0.0)
    mu = (
        np.maximum(-np.asarray(res.ineqlin.marginals), 0.0) * cscale / scales
        if len(rows)
        else np.zeros(0)
    )
    slack = b_ub - A_ub @ y if len(rows) else np.zeros(0)
    tight = slack <= 1e-9
    pol = model.deterministic(base)
    visits = np.bincount(owner, weights=y, minlength=T.size)
    randomized = []
    for j, s in enumerate(T):
        if visits[j] <= 1e-14:
            continue
        share = np.zeros(model.n_actions)
        mine = owner == j
        share[model.action_of[pairs[mine]]] = y[mine] / visits[j]
        share[share < 1e-12] = 0.0
        pol[s] = share / share.sum()
        if np.count_nonzero(share) > 1:
            randomized.append(int(s))
    return RestrictedSolution(pol, mu, tight, np.array(randomized, dtype=np.int64))


def polish(
    model: MDP,
    policy: np.ndarray,
    randomized: np.ndarray,
    rows: Sequence[BoundRow],
    tight: np.ndarray,
    max_iter: int = 8,
) -> tuple[np.ndarray, Evaluation]:
    """Newton's method on the randomized states' log-odds so that the tight bounds hold
    exactly on the exact evaluation (a square system when the vertex randomizes in as
    many states as there are distinct tight bounds; otherwise the policy is kept). One
    state and one bound start from the Möbius fit (module docstring)."""
    pol = np.array(policy, dtype=float)
    ev = evaluate_policy(model, pol)
    eqs, seen = [], set()
    for r, t in zip(rows, tight, strict=True):
        if t and (r.metric, r.bound) not in seen:
            seen.add((r.metric, r.bound))
            eqs.append(r)
    mixed_pairs = []  # (state, action increased, action decreased)
    for s in randomized:
        acts = np.flatnonzero(pol[s] > 0)
        mixed_pairs.append((int(s), int(acts[1]), int(acts[0])))
    if not mixed_pairs or len(mixed_pairs) != len(eqs):
        return pol, ev

    def residual(p_ev):
        return np.array([(p_ev.metrics[r.metric] - r.bound) / max(1.0, abs(r.bound)) for r in eqs])

    res = residual(ev)
    if len(mixed_pairs) == 1 and np.max(np.abs(res)) > POLISH_RTOL:  # the Möbius fit (mobius.py)
        fitted = _fitted_polish(model, pol, mixed_pairs[0], eqs[0])
        if fitted is not None and abs(residual(fitted[1])[0]) <= abs(res[0]):
            pol, ev = fitted
            res = residual(ev)
    for _ in range(max_iter):
        if np.max(np.abs(res)) <= POLISH_RTOL:
            break
        J = np.empty((len(eqs), len(mixed_pairs)))  # d residual / d log-odds, by differences
        for i, param in enumerate(mixed_pairs):
            trial = _at_log_odds(pol, [param], [ODDS_STEP])
            J[:, i] = (residual(evaluate_policy(model, trial)) - res) / ODDS_STEP
        try:
            delta = np.linalg.solve(J, -res)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(delta)):
            break
        new = _at_log_odds(pol, mixed_pairs, np.clip(delta, -MAX_ODDS_MOVE, MAX_ODDS_MOVE))
        new_ev = evaluate_policy(model, new)
        new_res = residual(new_ev)
        if np.max(np.abs(new_res)) >= np.max(np.abs(res)):
            break
        pol, ev, res = new, new_ev, new_res
    return pol, ev


#: the polish stops when every tight bound holds to this (relative to ``max(1, abs(bound))``)
POLISH_RTOL = 1e-15
#: the polish's finite-difference step in a randomized state's log-odds (relative to the
#: odds, so a mixing probability of 1e-9 is resolved as well as one of 0.5)
ODDS_STEP = 1e-6
#: the most a Newton step moves a log-odds (a factor e^20 in the odds)
MAX_ODDS_MOVE = 20.0


def _at_log_odds(pol: np.ndarray, mixed_pairs, moves) -> np.ndarray:
    """``pol`` with each ``(state, up, down)`` pair's log-odds ``log(p_up / p_down)`` moved
    by ``moves``, their total probability kept; each probability is formed without a
    subtraction, ``x/(1+x)`` and ``1/(1+x)``."""
    out = pol.copy()
    for (s, up, down), move in zip(mixed_pairs, moves, strict=True):
        total = pol[s, up] + pol[s, down]
        odds = pol[s, up] / pol[s, down] * float(np.exp(move))
        out[s, up], out[s, down] = total * odds / (1.0 + odds), total / (1.0 + odds)
    return out


def _fitted_polish(model: MDP, pol: np.ndarray, param: tuple[int, int, int], row: BoundRow):
    """The one randomized state's odds fitted to exact evaluations so that ``row`` holds
    with equality (:func:`secopt.solvers.average.cmdp.mobius.fit_odds`), or ``None``."""
    s, up, down = param
    base = pol.argmax(axis=1)
    a0, a1 = base.copy(), base.copy()
    a0[s], a1[s] = down, up
    ends = (
        evaluate_policy(model, model.deterministic(a0)),
        evaluate_policy(model, model.deterministic(a1)),
    )
    return fit_odds(model, row, a0, s, a0, a1, ends, float(pol[s, up] / pol[s, down]))
