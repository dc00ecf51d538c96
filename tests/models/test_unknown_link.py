"""The unknown eavesdropper on Markov links and with power levels (secopt.models.unknown,
"Markov links and power levels"; issue 23, item 1).

References, each independent of the model builder: the i.i.d. builder's model (a
one-state chain, a chain of identical states, one power level), a brute-force belief MDP
built here over the *joint* hidden state (n_e, previous channel state, slot channel
state) with Bayes' rule and floating-point deduplication (it does not assume the
factorisation the builder rests on), and the known eavesdropper's optimum (never worse).
"""

import itertools
import warnings

import numpy as np
import pytest

from secopt import (
    MDP,
    Channel,
    InputError,
    MarkovChannel,
    Objective,
    Problem,
    TruncationWarning,
    known_model,
    solve,
    solve_rvi,
    unknown_model,
)
from secopt.models.extension import estimation
from secopt.models.unknown import belief_set, eavesdrop_alphabet, unknown_state_count
from tests.helpers import two_level_link

GE = dict(transition=[[0.9, 0.1], [0.3, 0.7]], reception=[0.9, 0.4], eavesdrop=[0.6, 0.2])
OBJECTIVES = [
    Objective({"estimation_error": 0.3, "information": 0.7}),
    Objective({"estimation_error": 0.5, "eavesdropper_error": -0.5}),
]


def _quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        return fn(*args, **kw)


def _phi(p, q):
    """Phi^N_q of Remark 4.1 written out: shift with absorption at N, then reset w.p. q."""
    out = np.zeros_like(p)
    out[1:] = p[:-1]
    out[-1] += p[-1]
    out = (1 - q) * out
    out[0] += q
    return out


def test_alphabet_and_beliefs_by_independent_bfs():
    """BFS from e_0 over the three symbols of a two-state link (wait, 0.2, 0.6), with
    rounding as deduplication, finds (3^(N+1) - 1)/2 distinct beliefs: the enumeration's
    count, vectors and next-index table."""
    alphabet, symbol = eavesdrop_alphabet(MarkovChannel(**GE))
    assert alphabet.tolist() == [0.0, 0.2, 0.6] and symbol.tolist() == [[0, 0], [2, 1]]
    N = 4
    start = np.eye(N + 1)[0]
    seen, frontier = {tuple(np.round(start, 12))}, [start]
    while frontier:
        nxt = []
        for p in frontier:
            for q in alphabet:
                key = tuple(np.round(_phi(p, q), 12))
                if key not in seen:
                    seen.add(key)
                    nxt.append(_phi(p, q))
        frontier = nxt
    bs = belief_set(N, alphabet)
    assert len(seen) == bs.vectors.shape[0] == (3 ** (N + 1) - 1) // 2
    assert {tuple(np.round(v, 12)) for v in bs.vectors} == seen
    for k, q in enumerate(alphabet):
        for b in range(bs.vectors.shape[0]):
            np.testing.assert_allclose(
                bs.vectors[bs.next[b, k]], _phi(bs.vectors[b], q), atol=1e-15
            )
    # a history names its symbols oldest first: two waits then a transmission in state "bad"
    b = bs.next[bs.next[bs.next[0, 0], 0], 1]
    assert bs.history(b) == "001"


def test_one_state_chain_is_the_iid_model(paper_system, channel):
    """A one-state Markov chain builds the i.i.d. model itself: same transitions, metrics,
    tails and boundary weights, bit for bit."""
    iid = unknown_model(paper_system, channel, 6)
    one = unknown_model(
        paper_system, MarkovChannel([[1.0]], [channel.reception], [channel.eavesdrop]), 6
    )
    assert (iid.P != one.P).nnz == 0 and iid.layout.shape == one.layout.shape
    for m in iid.metrics:
        assert np.array_equal(iid.metrics[m], one.metrics[m])
    assert np.array_equal(estimation(iid).boundary, estimation(one).boundary)
    for a, b in zip(estimation(iid).tails, estimation(one).tails, strict=True):
        assert np.array_equal(a.entry, b.entry) and abs(a.survive - b.survive).max() == 0


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_identical_channel_states_give_the_iid_optimum(paper_system, channel, observed):
    """Two channel states with the same probabilities are one i.i.d. link however the
    chain moves: the optimum (truncated and untruncated) is the i.i.d. one."""
    link = MarkovChannel(
        [[0.7, 0.3], [0.4, 0.6]],
        [channel.reception] * 2,
        [channel.eavesdrop] * 2,
        observed=observed,
    )
    for obj in OBJECTIVES:
        ref = _quiet(solve_rvi, unknown_model(paper_system, channel, 6), obj)
        got = _quiet(solve_rvi, unknown_model(paper_system, link, 6), obj)
        assert got.truncated.objective == pytest.approx(ref.truncated.objective, rel=1e-10)
        assert got.objective == pytest.approx(ref.objective, rel=1e-9)


def test_one_power_level_is_the_iid_link_with_energy(paper_system, channel):
    """One level of power 2: energy is twice the transmission rate, so weighting energy by
    w is weighting transmissions by 2w on the i.i.d. link."""
    link = MarkovChannel.iid([channel.reception], [channel.eavesdrop], powers=[2.0])
    model = unknown_model(paper_system, link, 6)
    assert np.array_equal(model.metrics["energy"], 2 * model.metrics["transmission_rate"])
    w = {"estimation_error": 0.4, "information": 0.6}
    got = _quiet(solve_rvi, model, Objective({**w, "energy": 0.05}))
    ref = _quiet(
        solve_rvi,
        unknown_model(paper_system, channel, 6),
        Objective({**w, "transmission_rate": 0.1}),
    )
    assert got.truncated.objective == pytest.approx(ref.truncated.objective, rel=1e-10)


def _brute_force_belief_mdp(system, link, N):
    """The POMDP over the full state (n, n_e, c_prev, c_slot) as a belief MDP.

    The sensor sees n and (c_slot if observed == "current" else c_prev); the belief is
    over the hidden (n_e, c_prev, c_slot), updated by Bayes' rule after each slot; both
    counters are clipped at N (f^{N+1} merged into f^N, as Phi^N does). Reachable beliefs
    are found by breadth-first search with rounding as deduplication. Stage costs are the
    belief expectations of the full-information costs (eqs. (7), (20)).
    """
    chain = system.chain(N)
    tr = chain.trace
    half = 0.5 * np.concatenate([[0.0], np.cumsum(chain.logdet_increment)])
    T, C, L = link.transition, link.n_states, link.n_levels
    lam = np.vstack([np.zeros(C), link.reception])
    lam_e = np.vstack([np.zeros(C), link.eavesdrop])
    current = link.observed == "current"
    c0 = link.initial_index
    b0 = np.zeros((N + 1, C, C))
    if current:
        b0[0, c0, c0] = 1.0  # c_prev is never used; put it at the initial state
    else:
        b0[0, c0, :] = T[c0]
    key = lambda n, o, b: (n, o, tuple(np.round(b.ravel(), 11)))  # noqa: E731
    states, index, frontier = [], {}, [(0, c0, b0)]
    index[key(*frontier[0])] = 0
    states.append(frontier[0])
    trans, costs = {}, {}
    while frontier:
        nxt = []
        for n, o, b in frontier:
            s = index[key(n, o, b)]
            for a in range(L + 1):
                cost = dict.fromkeys(
                    ("estimation_error", "eavesdropper_error", "information", "transmission_rate"),
                    0.0,
                )
                outcomes = {}
                for ne, cp, c in itertools.product(range(N + 1), range(C), range(C)):
                    w = b[ne, cp, c]
                    if w == 0:
                        continue
                    r, e = lam[a, c], lam_e[a, c]
                    cost["estimation_error"] += w * (r * tr[0] + (1 - r) * tr[min(n + 1, N)])
                    cost["eavesdropper_error"] += w * (e * tr[0] + (1 - e) * tr[min(ne + 1, N)])
                    cost["information"] += w * e * half[min(ne + 1, N)]
                    cost["transmission_rate"] += w * (a > 0)
                    for got, heard, c1 in itertools.product((1, 0), (1, 0), range(C)):
                        p = w * (r if got else 1 - r) * (e if heard else 1 - e) * T[c, c1]
                        if p == 0:
                            continue
                        n1 = 0 if got else min(n + 1, N)
                        o1 = c1 if current else c
                        nb = outcomes.setdefault((n1, o1), np.zeros((N + 1, C, C)))
                        nb[0 if heard else min(ne + 1, N), c, c1] += p
                costs[s, a] = cost
                for (n1, o1), nb in outcomes.items():
                    mass = nb.sum()
                    nb = nb / mass
                    k = key(n1, o1, nb)
                    if k not in index:
                        index[k] = len(states)
                        states.append((n1, o1, nb))
                        nxt.append((n1, o1, nb))
                    trans[s, a, index[k]] = trans.get((s, a, index[k]), 0.0) + mass
        frontier = nxt
    S = len(states)
    P = np.zeros((L + 1, S, S))
    for (s, a, t), p in trans.items():
        P[a, s, t] += p
    tables = {
        m: np.array([[costs[s, a][m] for a in range(L + 1)] for s in range(S)]) for m in costs[0, 0]
    }
    return MDP.from_arrays(P, tables, start=0)


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_against_a_brute_force_belief_mdp(paper_system, observed):
    """N = 3 on a Gilbert-Elliott link: the truncated optimum of the builder's model equals
    the brute-force belief MDP's, for two objectives; and so does a horizon K = 3 DP, where
    N = K makes both exact."""
    link = MarkovChannel(**GE, observed=observed)
    brute = _brute_force_belief_mdp(paper_system, link, 3)
    model = unknown_model(paper_system, link, 3)
    for obj in OBJECTIVES:
        ref = solve(brute, obj, method="lp")
        got = _quiet(solve_rvi, model, obj)
        assert got.truncated.objective == pytest.approx(float(ref.objective), rel=1e-9)
        p = Problem(paper_system, link, obj, eavesdropper="unknown", horizon=3)
        assert p.solve().objective == pytest.approx(
            solve(brute, obj, horizon=3).objective, rel=1e-12
        )


def test_power_levels_against_a_brute_force_belief_mdp(paper_system):
    """Two power levels on a Gilbert-Elliott link, sensor one slot behind: three distinct
    eavesdrop probabilities (0.3 at level 1 in state 0 and at level 2 in state 1) and
    waiting give four symbols; the truncated optimum matches brute force."""
    link = two_level_link()
    brute = _brute_force_belief_mdp(paper_system, link, 2)
    model = unknown_model(paper_system, link, 2)
    assert estimation(model).params.beliefs.alphabet.tolist() == [0.0, 0.1, 0.3, 0.7]
    obj = Objective({"estimation_error": 0.5, "eavesdropper_error": -0.5, "transmission_rate": 1.0})
    ref = solve(brute, obj, method="lp")
    assert _quiet(solve_rvi, model, obj).truncated.objective == pytest.approx(
        float(ref.objective), rel=1e-9
    )


@pytest.mark.parametrize("seed", range(4))
def test_unknown_is_never_better_than_known(paper_system, seed):
    """Knowing n_e can only help: on random two-state links the unknown pattern's truncated
    optimum is at least the known pattern's (both N = 4, RVI)."""
    rng = np.random.default_rng(seed)
    T = rng.dirichlet([1, 1], size=2)
    link = MarkovChannel(
        T,
        rng.uniform(0.2, 0.95, 2),
        rng.uniform(0.1, 0.9, 2),
        observed=("current", "previous")[seed % 2],
    )
    obj = OBJECTIVES[seed % 2]
    u = _quiet(solve_rvi, unknown_model(paper_system, link, 4), obj).truncated.objective
    k = _quiet(solve_rvi, known_model(paper_system, link, 4), obj).truncated.objective
    assert u >= k - 1e-10 * max(1.0, abs(k))


def test_compare_known_and_the_size_guard(paper_system):
    """Problem.compare_known on a Markov link reports a value of information >= 0, and a
    model too large is refused before it is built, with its predicted size."""
    link = MarkovChannel(**GE)
    p = Problem(paper_system, link, OBJECTIVES[1], eavesdropper="unknown", truncation=3)
    assert _quiet(p.compare_known, "rvi").value_of_information >= 0
    assert p.state_count() == unknown_state_count(3, link) == 4 * 40 * 2
    # (13+1) counters x (3^14 - 1)/2 = 2,391,484 beliefs x 2 channel states
    predicted = r"\(13\+1\)\(\(3\^\(13\+1\)-1\)/2\)\(2 channel states\) = 66,961,552 states"
    with pytest.raises(InputError, match=predicted + ".*lower model.truncation"):
        unknown_model(paper_system, link, 13)
    assert unknown_state_count(10) == 11 * (2**11 - 1)
    assert unknown_state_count(10, Channel(0.6, 0.5)) == 11 * (2**11 - 1)
