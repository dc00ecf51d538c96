"""Markov-modulated links: validation, the slot law, the product form, stability radius."""

import numpy as np
import pytest

from secopt import Channel, InputError
from secopt.plant.link import MarkovChannel

GE = dict(transition=[[0.9, 0.1], [0.3, 0.7]], reception=[0.9, 0.4], eavesdrop=0.5)


@pytest.mark.parametrize(
    "change, message",
    [
        (
            dict(transition=[[0.9, 0.1, 0.0], [0.3, 0.7, 0.0]]),
            "channel.transition must be 2x2, found 2x3",
        ),
        (
            dict(transition=[[0.9, 0.2], [0.3, 0.7]]),
            "channel.transition must be row-stochastic: row 0 sums to 1.1",
        ),
        (
            dict(transition=[[1.1, -0.1], [0.3, 0.7]]),
            "channel.transition[0][0] must be a probability in [0, 1], found 1.1",
        ),
        (
            dict(reception=[0.9, 0.4, 0.2]),
            "channel.reception must be 2 (per channel state), found 3",
        ),
        (
            dict(reception=[0.9, 1.4]),
            "channel.reception[1] must be a probability in [0, 1], found 1.4",
        ),
        (dict(eavesdrop="high"), "channel.eavesdrop must be per channel state probabilities"),
        (dict(observed="sometimes"), "channel.observed must be one of 'current', 'previous'"),
        (dict(states=["good"]), "channel.transition must be 1x1, found 2x2"),
        (dict(states=["a", "a"]), "channel.states must be distinct"),
        (
            dict(initial="ugly", states=["good", "bad"]),
            "channel.initial must be one of 'good', 'bad'",
        ),
        (dict(powers=[1.0, 2.0]), "power.reception must be 2x2 ([level][channel state]), found 2"),
        (dict(powers=[1.0, -2.0]), "power.levels[1] must be a finite number > 0, found -2.0"),
        (dict(powers=[]), "power.levels must have at least one level"),
    ],
)
def test_bad_links_are_named(change, message):
    with pytest.raises(InputError) as err:
        MarkovChannel(**(GE | change))
    assert message in str(err.value)


def test_rows_summing_to_one_in_decimal_are_accepted_and_normalised():
    """0.1 + 0.2 + 0.7 is 0.9999999999999999 in binary: within the scale-aware tolerance."""
    ch = MarkovChannel([[0.1, 0.2, 0.7], [0.2, 0.2, 0.6], [1, 0, 0]], 0.5, 0.5)
    assert np.allclose(ch.transition.sum(axis=1), 1.0, rtol=0, atol=1e-16)


def test_effective_probabilities_follow_the_observation():
    """Hand derivation: observing the current state, lambda_bar(o) = lambda(o); observing the
    previous one, lambda_bar(o) = sum_c T[o, c] lambda(c) = 0.9*0.9 + 0.1*0.4 = 0.85 and
    0.3*0.9 + 0.7*0.4 = 0.55."""
    cur = MarkovChannel(**GE)
    prev = MarkovChannel(**(GE | dict(observed="previous")))
    assert cur.effective()[1].tolist() == [0.9, 0.4]
    assert np.allclose(prev.effective()[1], [0.85, 0.55], rtol=0, atol=1e-15)
    assert cur.effective()[0].tolist() == [0.0, 0.0]  # waiting sends nothing


@pytest.mark.parametrize("observed", ["current", "previous"])
def test_outcome_kernels_sum_to_the_channel_law(observed):
    """The four outcomes of a slot exhaust it: their kernels sum to D E = T."""
    ch = MarkovChannel(**(GE | dict(observed=observed)))
    K = ch.outcome_kernels(1)
    assert np.allclose(K.sum(axis=0), ch.transition, rtol=0, atol=1e-15)


def test_product_of_independent_links():
    """The product chain is the Kronecker product; each party's probability depends only on
    its own coordinate."""
    ch = MarkovChannel.product(
        (["g", "b"], [[0.9, 0.1], [0.3, 0.7]], [0.9, 0.2]),
        (["near", "far"], [[0.5, 0.5], [0.2, 0.8]], [0.6, 0.1]),
    )
    assert ch.states == ("g|near", "g|far", "b|near", "b|far")
    assert ch.transition[1, 2] == pytest.approx(0.1 * 0.2)  # (g, far) -> (b, near)
    assert ch.reception.tolist() == [[0.9, 0.9, 0.2, 0.2]]
    assert ch.eavesdrop.tolist() == [[0.6, 0.1, 0.6, 0.1]]


def test_iid_link_with_levels():
    ch = MarkovChannel.iid([0.6, 0.9], [0.3, 0.5], powers=[1, 3])
    assert ch.n_states == 1 and ch.n_levels == 2
    assert ch.power.tolist() == [0.0, 1.0, 3.0]
    assert ch.action_names == ("wait", "level 1", "level 2")
    with pytest.raises(InputError, match="power.reception must have 2 entries"):
        MarkovChannel.iid([0.6], [0.3, 0.5], powers=[1, 3])
    assert MarkovChannel.iid(Channel(0.6, 0.5)).reception.tolist() == [[0.6]]


def test_stationary_law_and_closed_classes():
    """GE: pi = (0.3, 0.1)/0.4 = (0.75, 0.25). A transient first state is not a class."""
    ge = MarkovChannel(**GE)
    assert np.allclose(ge.stationary(), [0.75, 0.25])
    tr = MarkovChannel([[0.5, 0.5, 0], [0, 0.9, 0.1], [0, 0.2, 0.8]], 0.5, 0.5)
    assert [c.tolist() for c in tr.closed_classes()] == [[1, 2]]


def _direct_decay(ch: MarkovChannel, which: str, rule, m: int = 3000) -> float:
    """Decay rate of P(no success for m slots) under "always transmit at rule[o]",
    computed by propagating the joint law of (observed state, no success yet) slot by slot
    from the slot semantics (not from the failure kernel)."""
    probs = ch.reception if which == "reception" else ch.eavesdrop
    T = ch.transition
    M = ch.n_states
    v = ch.stationary()
    prev = None
    for _ in range(m):
        nxt = np.zeros(M)
        for o in range(M):
            lev = rule[o] - 1
            if ch.observed == "current":
                nxt += v[o] * (1 - probs[lev, o]) * T[o]
            else:
                for c in range(M):
                    nxt[c] += v[o] * T[o, c] * (1 - probs[lev, c])
        total = nxt.sum()
        prev, v = total, nxt / total
    return prev


@pytest.mark.parametrize("seed", range(8))
def test_failure_radius_is_the_decay_rate_of_failure_runs(seed):
    """Random irreducible chains with 2-4 states and one or two levels: the lower spectral
    radius equals the decay rate of long failure runs, computed directly, under the rule
    it returns, and no other rule decays faster."""
    rng = np.random.default_rng(seed)
    M = int(rng.integers(2, 5))
    L = int(rng.integers(1, 3))
    T = rng.uniform(0.05, 1, size=(M, M))
    T /= T.sum(axis=1, keepdims=True)
    rec = rng.uniform(0, 0.9, size=(L, M))
    observed = ["current", "previous"][seed % 2]
    ch = MarkovChannel(T, rec, rng.uniform(0, 1, size=(L, M)), observed=observed, powers=[1.0] * L)
    radius, rule = ch.failure_radius()
    assert _direct_decay(ch, "reception", rule) == pytest.approx(radius, rel=1e-9)
    for other in np.ndindex(*(L,) * M):
        r = tuple(int(x) + 1 for x in other)
        assert _direct_decay(ch, "reception", r) >= radius * (1 - 1e-9)


def test_failure_radius_of_one_state_is_eq_13():
    """(1 - lambda) for one state: eq. (13) (stability_condition) reads (1-lambda) rho^2 < 1."""
    ch = MarkovChannel.iid(Channel(0.6, 0.3))
    assert ch.failure_radius()[0] == pytest.approx(0.4, rel=1e-14)
    assert ch.failure_radius("eavesdrop")[0] == pytest.approx(0.7, rel=1e-14)


def test_failure_radius_is_kept_per_link_and_per_party(monkeypatch):
    """The second call returns the first answer without recomputing; the other party and a
    replaced link (new probabilities) compute their own (against eq. (13), one state)."""
    import dataclasses

    ch = MarkovChannel.iid(Channel(0.6, 0.3))
    first = ch.failure_radius()
    calls = []
    real = MarkovChannel._failure_radius
    monkeypatch.setattr(
        MarkovChannel, "_failure_radius", lambda self, w: calls.append(w) or real(self, w)
    )
    assert ch.failure_radius() == first and calls == []
    assert ch.failure_radius("eavesdrop")[0] == pytest.approx(0.7, rel=1e-14)
    other = dataclasses.replace(ch, reception=[[0.9]])
    assert other.failure_radius()[0] == pytest.approx(0.1, rel=1e-14)
    assert calls == ["eavesdrop", "reception"]
