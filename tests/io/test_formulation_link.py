"""The [channel] and [power] forms of a formulation (docs/formulations.md, "Markov channels
and power levels"): joint, product, i.i.d. with levels, and mixtures rejected by name."""

import numpy as np
import pytest

from secopt import Channel, InputError
from secopt.io.formulation import parse, to_problem
from secopt.plant.link import MarkovChannel

BASE = """
[system]
A = [[1.2, 0.2], [0.3, 0.8]]
C = [[1.0, 1.0]]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]

[objective]
minimize = { estimation_error = 0.1, information = 0.9 }
"""

JOINT = """
[channel]
states = ["good", "bad"]
transition = [[0.9, 0.1], [0.3, 0.7]]
reception = [0.9, 0.4]
eavesdrop = 0.5
"""

POWER = """
[power]
levels = [1.0, 3.0]
reception = [[0.7, 0.3], [0.95, 0.7]]
eavesdrop = [[0.4, 0.1], [0.8, 0.4]]
"""


def problem(text: str):
    return to_problem(parse(BASE + text))


def test_iid_form_is_unchanged():
    p = problem("[channel]\nreception = 0.6\neavesdrop = 0.5\n")
    assert p.channel == Channel(0.6, 0.5) and not p.markov


def test_joint_form():
    ch = problem(JOINT + 'observed = "previous"\ninitial = "bad"\n').channel
    assert isinstance(ch, MarkovChannel)
    assert ch.states == ("good", "bad") and ch.observed == "previous" and ch.initial == "bad"
    assert ch.eavesdrop.tolist() == [[0.5, 0.5]]  # a scalar: the same in every state
    assert ch.n_levels == 1 and not ch.has_energy


def test_joint_form_with_power_levels():
    ch = problem(
        "[channel]\nstates = ['good', 'bad']\ntransition = [[0.9, 0.1], [0.3, 0.7]]\n" + POWER
    ).channel
    assert ch.n_levels == 2 and ch.has_energy
    assert ch.reception.tolist() == [[0.7, 0.3], [0.95, 0.7]]


def test_power_on_an_iid_link_needs_no_channel_table():
    ch = problem(
        "[power]\nlevels = [1, 2]\nreception = [0.6, 0.9]\neavesdrop = [0.3, 0.5]\n"
    ).channel
    assert ch.n_states == 1 and ch.n_levels == 2
    assert ch.power.tolist() == [0.0, 1.0, 2.0]


def test_product_form():
    text = """
[channel]
observed = "current"
[channel.receiver]
states = ["good", "bad"]
transition = [[0.9, 0.1], [0.3, 0.7]]
reception = [0.9, 0.4]
[channel.eavesdropper]
states = ["near", "far"]
transition = [[0.8, 0.2], [0.5, 0.5]]
eavesdrop = [0.6, 0.1]
"""
    ch = problem(text).channel
    assert ch.states == ("good|near", "good|far", "bad|near", "bad|far")
    assert np.allclose(ch.transition, np.kron([[0.9, 0.1], [0.3, 0.7]], [[0.8, 0.2], [0.5, 0.5]]))


@pytest.mark.parametrize(
    "text, message",
    [
        (
            JOINT.replace("[[0.9, 0.1], [0.3, 0.7]]", "[[0.9, 0.1, 0.0], [0.3, 0.7, 0.0]]"),
            "channel.transition must be 2x2, found 2x3",
        ),
        (
            JOINT.replace("[[0.9, 0.1], [0.3, 0.7]]", "[[0.9, 0.2], [0.3, 0.7]]"),
            "channel.transition must be row-stochastic",
        ),
        (
            JOINT.replace("[0.9, 0.4]", "[0.9, 0.4, 0.1]"),
            r"channel.reception must be 2 \(per channel state\), found 3",
        ),
        (
            JOINT.replace("[0.9, 0.4]", "[0.9, -0.4]"),
            r"channel.reception\[1\] must be a probability in \[0, 1\]",
        ),
        (
            "[channel]\nreception = [0.9, 0.4]\neavesdrop = 0.5\n",
            "channel.reception is a list .* channel.transition is missing",
        ),
        (JOINT + POWER, "channel.reception and power.reception both give reception probabilities"),
        (
            JOINT + "[channel.receiver]\ntransition = [[1.0]]\nreception = 0.5\n",
            "cannot be combined with channel.receiver",
        ),
        (
            "[channel]\nreception = 0.6\neavesdrop = 0.5\nobserved = 'current'\n",
            "channel.observed applies to a Markov channel",
        ),
        (JOINT + "colour = 1\n", "unknown key 'channel.colour'"),
        (POWER + "levels_extra = 1\n", "unknown key 'power.levels_extra'"),
        (
            POWER.replace("levels = [1.0, 3.0]", "levels = [1.0, 0.0]"),
            r"power.levels\[1\] must be a finite number > 0",
        ),
        (
            "[power]\nlevels = [1, 2]\nreception = [0.7]\neavesdrop = [0.4, 0.8]\n",
            "power.reception must have 2 entries",
        ),
        (
            "[channel]\nstates = ['a', 'b']\ntransition = [[0.9, 0.1], [0.3, 0.7]]\n"
            + POWER.replace("[[0.7, 0.3], [0.95, 0.7]]", "[[0.7, 0.3, 0.1], [0.95, 0.7, 0.1]]"),
            r"power.reception must be 2x2 \(\[level\]\[channel state\]\), found 2x3",
        ),
        (
            JOINT + "[[constraint]]\nmetric = 'energy'\nat_most = 1.0\n",
            "metric 'energy' needs power levels",
        ),
    ],
)
def test_bad_links_name_the_key(text, message):
    with pytest.raises(InputError, match=message):
        problem(text)


def test_the_unknown_eavesdropper_on_a_link_builds_its_belief_model():
    """eavesdropper = 'unknown' with a [channel] transition or a [power] table is the belief
    model over (n, belief[, c]) (secopt.models.unknown); sends = 'measurement' the word
    model with the link (secopt.models.measurement)."""
    p = problem(JOINT + "[model]\neavesdropper = 'unknown'\ntruncation = 3\n")
    assert p.model().layout.names == ("n", "belief", "c") and p.state_count() == 4 * 15 * 2
    iid_levels = "[power]\nlevels = [1, 2]\nreception = [0.7, 0.9]\neavesdrop = [0.4, 0.8]\n"
    p = problem(iid_levels + "[model]\neavesdropper = 'unknown'\ntruncation = 3\n")
    assert p.model().layout.names == ("n", "belief") and p.model().actions[2] == "level 2"
    p = problem(JOINT + "[model]\neavesdropper = 'unknown'\nsends = 'measurement'\nhorizon = 4\n")
    assert p.model().link is p.channel and p.model().symbol.shape == (2, 2)
