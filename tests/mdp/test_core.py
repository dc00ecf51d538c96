"""The generic state-action core: invariants the vectorised code relies on, and StateLayout."""

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, InputError, Objective, StateLayout


def _mdp(**change):
    """Two states; state 0 has actions a, b, c; state 1 has only a (L = 4 pairs)."""
    base = dict(
        n_states=2,
        state_of=np.array([0, 0, 0, 1]),
        action_of=np.array([0, 1, 2, 0]),
        P=sp.csr_array(np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [1.0, 0.0]])),
        metrics={"cost": np.array([1.0, 2.0, 3.0, 4.0])},
        start=0,
        layout=StateLayout(("n",), (2,)),
        actions=("a", "b", "c"),
    )
    return MDP(**(base | change))


def test_general_state_action_form():
    m = _mdp()
    assert m.n_actions == 3 and not m.regular
    np.testing.assert_array_equal(m.pair_index(), [[0, 1, 2], [3, -1, -1]])
    np.testing.assert_array_equal(m.state_min(np.array([5.0, 1.0, 3.0, 2.0])), [1.0, 2.0])
    np.testing.assert_array_equal(m.greedy_pairs(np.array([5.0, 1.0, 1.0, 2.0])), [1, 3])
    pol = np.array([[0.5, 0.25, 0.25], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(m.policy_matrix(pol).toarray(), [[0.625, 0.375], [1.0, 0.0]])
    np.testing.assert_allclose(m.policy_average(pol, m.metrics["cost"]), [1.75, 4.0])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(state_of=np.array([0, 1, 0, 1])), "sorted by state"),
        (dict(action_of=np.array([0, 0, 2, 0])), "strictly by action"),
        (
            dict(
                n_states=3,
                state_of=np.array([0, 0, 0, 2]),
                P=sp.csr_array(np.eye(3)[[0, 1, 2, 0]]),
                layout=StateLayout(("n",), (3,)),
            ),
            "has no admissible action",
        ),
        (dict(P=sp.csr_array(np.ones((4, 2)))), "sums to"),
        (dict(P=sp.csr_array(np.ones((3, 2)) / 2)), "shape"),
        (dict(metrics={"cost": np.array([1.0, np.inf, 0.0, 0.0])}), "finite"),
        (dict(layout=StateLayout(("n",), (3,))), "layout covers 3 states"),
        (dict(start=2), "MDP.start"),
    ],
)
def test_invariants_are_checked(change, message):
    with pytest.raises(InputError, match=message):
        _mdp(**change)


def test_cost_names_a_missing_metric():
    with pytest.raises(InputError, match="no metric 'information'"):
        _mdp().cost(Objective({"information": 1.0}))


def test_state_layout_coordinates_labels_and_grids():
    lay = StateLayout(("n", "belief"), (3, 4), {"belief": lambda b: f"b{b}"})
    assert lay.n_states == 12
    assert lay.coordinates(7) == {"n": 1, "belief": 3}
    assert lay.index(n=2, belief=1) == 9
    assert lay.label(7) == "(n, belief) = (1, b3)"
    np.testing.assert_array_equal(lay.coordinate("n"), np.repeat([0, 1, 2], 4))
    assert lay.grid(np.arange(12)).shape == (3, 4)
    assert lay.grid(np.zeros((12, 2))).shape == (3, 4, 2)
    with pytest.raises(InputError, match="12 rows"):
        lay.grid(np.zeros(5))
    with pytest.raises(InputError, match="coordinate must be one of n, belief"):
        lay.coordinate("n_e")
    with pytest.raises(InputError, match="state"):
        lay.coordinates(12)


def test_a_subnormal_probability_is_refused_naming_its_row():
    """5e-324 has no significant digits left, and the expected time to take it (1e323)
    overflows: refused at the boundary (hypothesis found it breaking the class solves)."""
    P = np.array([[[1.0, 5e-324], [0.0, 1.0]]])
    found = r"P\[0\]\[0\] \(action 0 in state 0\) has a probability 5e-324 below the smallest"
    with pytest.raises(InputError, match=found):
        MDP.from_arrays(P, {"c": [[0.0], [0.0]]})
    with pytest.raises(InputError, match=r"row 0 has a probability 5e-324 below the smallest"):
        MDP.from_pairs([0, 1], [0, 0], sp.csr_array(P[0]), {"c": [0.0, 0.0]})  # sparse: MDP.P
    ok = np.array([[[1.0 - 1e-300, 1e-300], [0.0, 1.0]]])  # normal: kept
    assert MDP.from_arrays(ok, {"c": [[0.0], [0.0]]}).P.nnz == 3


def test_a_negative_probability_is_refused_naming_its_pair():
    """A row summing to 1 with a negative entry is no distribution: the dense build
    names the pair (action 1 in state 1), the sparse one the row of ``MDP.P``."""
    P = np.array([[[0.5, 0.5], [0.5, 0.5]], [[0.5, 0.5], [1.5, -0.5]]])
    with pytest.raises(
        InputError, match=r"P\[1\]\[1\] \(action 1 in state 1\) has a negative probability -0.5"
    ):
        MDP.from_arrays(P, {"c": np.zeros((2, 2))})
    with pytest.raises(InputError, match=r"MDP.P row 3 has a negative probability -0.5"):
        MDP.from_arrays([sp.csr_array(m) for m in P], {"c": np.zeros((2, 2))})


@pytest.mark.parametrize("start_cost", [1e-38, 2.2250738585072014e-308])
def test_a_negligible_start_cost_does_not_scale_the_model_to_overflow(start_cost):
    """The scaling divides each metric by its start state's value; a start cost below
    the unit roundoff times the typical one is treated as 0 (the median scales instead).
    By hand: state 0 (cost ``start_cost``) moves to the absorbing state 1 (cost 1) w.p.
    1/4 a step, so every policy's gain from 0 is 1 (hypothesis found the LP infeasible
    and the scaling weights infinite here)."""
    from secopt import Objective, solve

    P = np.array([[[0.75, 0.25, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    m = MDP.from_arrays(P, {"cost": [[start_cost], [1.0], [4.0]]})
    assert np.all(np.isfinite(m.magnitude(Objective({"cost": 1.0}))))
    for method in (None, "pi", "lp"):
        assert solve(m, Objective({"cost": 1.0}), method=method).objective == pytest.approx(
            1.0, rel=1e-12
        )
