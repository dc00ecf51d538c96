"""Measurement transmission on Markov links and with power levels (Section VI's DP with the
channel state; issue 23, item 2), against an independent recursion over decision trees.

The reference below knows nothing of covariance words, histories or arrays: it is the
Bellman recursion of the partially observed problem written over the matrices
themselves, with the hidden state (P_e, previous channel state, slot channel state) held
as a list of weighted hypotheses and updated by Bayes' rule after each observation (the
receiver's ACK, the eavesdropper's reception when it is known, the next observed state).
"""

import numpy as np
import pytest

from secopt import Channel, InputError, MarkovChannel, Objective, Problem
from secopt.models.measurement import MAX_MEASUREMENT_STATES, measurement_model
from secopt.models.measurement_dp import solve_measurement
from tests.helpers import two_level_link

GE = dict(transition=[[0.9, 0.1], [0.3, 0.7]], reception=[0.9, 0.4], eavesdrop=[0.6, 0.2])


def _maps(system):
    """f, the measurement update and g = f(update), memoised on the matrix's bytes (the
    recursion meets the same covariance on many branches)."""
    memo = {}

    def cached(name, fn):
        def apply(X):
            key = (name, X.tobytes())
            if key not in memo:
                memo[key] = fn(X)
            return memo[key]

        return apply

    f = cached("f", lambda X: system.A @ X @ system.A.T + system.Q)

    def _upd(X):
        S = system.C @ X @ system.C.T + system.R
        return X - X @ system.C.T @ np.linalg.solve(S, system.C @ X)

    upd = cached("u", _upd)
    return f, upd, cached("g", lambda X: f(upd(X)))


def _tree(system, link, weights, K, sees_e):
    """The optimal expected sum of K stage costs by exhaustive recursion (module docstring)."""
    f, upd, g = _maps(system)
    T, C, A = link.transition, link.n_states, link.n_levels + 1
    lam = np.vstack([np.zeros(C), link.reception])
    lam_e = np.vstack([np.zeros(C), link.eavesdrop])
    power = link.power
    current = link.observed == "current"

    def value(k, P, hyps):
        if k > K:
            return 0.0
        best = np.inf
        for a in range(A):
            cost, branches = 0.0, {}
            for w, Pe, _cp, c in hyps:
                r, e = lam[a, c], lam_e[a, c]
                m = {
                    "estimation_error": r * np.trace(g(P)) + (1 - r) * np.trace(f(P)),
                    "eavesdropper_error": e * np.trace(g(Pe)) + (1 - e) * np.trace(f(Pe)),
                    "information": e
                    * 0.5
                    * (np.linalg.slogdet(Pe)[1] - np.linalg.slogdet(upd(Pe))[1]),
                    "transmission_rate": float(a > 0),
                    "energy": power[a],
                }
                cost += w * sum(wt * m[key] for key, wt in weights.items())
                for got in (1, 0):
                    for heard in (1, 0):
                        for c1 in range(C):
                            p = w * (r if got else 1 - r) * (e if heard else 1 - e) * T[c, c1]
                            if p == 0:
                                continue
                            obs = (got, heard if sees_e else None, c1 if current else c)
                            branches.setdefault(obs, []).append(
                                (p, g(Pe) if heard else f(Pe), c, c1)
                            )
            for (got, _, _), hs in branches.items():
                mass = sum(h[0] for h in hs)
                nxt = [(h[0] / mass, *h[1:]) for h in hs]
                cost += mass * value(k + 1, g(P) if got else f(P), nxt)
            best = min(best, cost)
        return best

    P0, o0 = system.P_prior, link.initial_index
    if current:
        start = [(1.0, P0, o0, o0)]
    else:
        start = [(T[o0, c], P0, o0, c) for c in range(C) if T[o0, c] > 0]
    return value(1, P0, start)


@pytest.mark.parametrize(
    "pattern, observed, K",
    [("known", "current", 4), ("known", "previous", 4), ("unknown", "current", 5),
     ("unknown", "previous", 5),
     pytest.param("known", "previous", 5, marks=pytest.mark.slow),
     pytest.param("unknown", "previous", 6, marks=pytest.mark.slow)],
)  # fmt: skip
def test_dp_on_a_gilbert_elliott_link_matches_the_tree_recursion(
    paper_system, pattern, observed, K
):
    link = MarkovChannel(**GE, observed=observed)
    weights = {"estimation_error": 0.6, "eavesdropper_error": -0.3, "information": 0.4}
    res = solve_measurement(measurement_model(paper_system, link, K, pattern), Objective(weights))
    ref = _tree(paper_system, link, weights, K, sees_e=pattern == "known")
    assert res.objective == pytest.approx(ref, rel=1e-12)
    assert res.forward_objective == pytest.approx(res.objective, rel=1e-12)


@pytest.mark.parametrize("pattern", ["known", "unknown"])
def test_power_levels_match_the_tree_recursion(paper_system, pattern):
    """Two levels with energy on a two-state link learnt one slot late (four symbols)."""
    link = two_level_link()
    weights = {"estimation_error": 0.5, "information": 0.5, "energy": 0.3}
    res = solve_measurement(measurement_model(paper_system, link, 4, pattern), Objective(weights))
    assert res.objective == pytest.approx(
        _tree(paper_system, link, weights, 4, sees_e=pattern == "known"), rel=1e-12
    )
    assert set(res.metrics) >= {"energy"} and res.decisions[-1].max() == 2


@pytest.mark.parametrize("pattern", ["known", "unknown"])
def test_one_state_chain_is_the_iid_case(paper_system, channel, pattern):
    """A one-state chain gives the i.i.d. DP's value, metrics and decisions."""
    obj = Objective({"estimation_error": 0.7, "eavesdropper_error": -0.3})
    iid = solve_measurement(measurement_model(paper_system, channel, 7, pattern), obj)
    one = MarkovChannel([[1.0]], [channel.reception], [channel.eavesdrop])
    link = solve_measurement(measurement_model(paper_system, one, 7, pattern), obj)
    assert link.objective == pytest.approx(iid.objective, rel=1e-13)
    for m, v in iid.metrics.items():
        assert link.metrics[m] == pytest.approx(v, rel=1e-12)
    for a, b in zip(iid.decisions, link.decisions, strict=True):
        assert np.array_equal(a, b[..., 0])


@pytest.mark.parametrize("seed", range(3))
def test_unknown_is_never_better_than_known(paper_system, seed):
    rng = np.random.default_rng(seed)
    link = MarkovChannel(
        rng.dirichlet([1, 1], size=2),
        rng.uniform(0.2, 0.95, 2),
        rng.uniform(0.1, 0.9, 2),
        observed=("current", "previous")[seed % 2],
    )
    obj = Objective.trace_tradeoff(0.6)
    k = solve_measurement(measurement_model(paper_system, link, 7), obj).objective
    u = solve_measurement(measurement_model(paper_system, link, 7, "unknown"), obj).objective
    assert u >= k - 1e-12 * max(1.0, abs(k))


def test_structure_check_runs_per_channel_state_and_the_size_guard(paper_system):
    """On the paper's system (C = [1, 1]) part (i) counts per stage add over the channel
    states; a horizon whose last stage exceeds the limit is refused with its size."""
    link = MarkovChannel(**GE)
    p = Problem(paper_system, link, Objective.trace_tradeoff(0.5), sends="measurement", horizon=6)
    res = p.solve()
    assert res.link is link and len(res.reachable) == 6
    d = res.to_dict()
    assert d["policy"]["channel_states"] == ["0", "1"]
    assert len(d["structure_violations"]["i"]) == 6
    # 2^11 receiver words x 2^11 eavesdropper words x 2 states at K = 12
    assert 2**11 * 2**11 * 2 > MAX_MEASUREMENT_STATES
    with pytest.raises(InputError, match="8,388,608 states at the last stage"):
        measurement_model(paper_system, link, 12)
    # unknown: 2^9 words x 3^9 symbol histories x 2 states = 20,155,392 at K = 10
    with pytest.raises(InputError, match="20,155,392 states.*lower model.horizon"):
        measurement_model(paper_system, link, 10, "unknown")
    iid = measurement_model(paper_system, Channel(0.6, 0.5), 12)  # the i.i.d. limit holds
    assert iid.horizon == 12
