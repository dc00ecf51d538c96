"""A user's model from arrays: MDP.from_arrays / MDP.from_pairs and their checks."""

import numpy as np
import pytest
import scipy.sparse as sp

from secopt import MDP, InputError, StateLayout
from secopt.models.extension import estimation

KEEP = [[0.5, 0.5], [0.0, 1.0]]
REPAIR = [[1.0, 0.0], [1.0, 0.0]]
COSTS = {"cost": [[0.0, 3.0], [2.0, 3.0]]}


def test_dense_sparse_and_pairs_forms_give_the_same_model():
    a = MDP.from_arrays([KEEP, REPAIR], COSTS)
    b = MDP.from_arrays(np.array([KEEP, REPAIR]), COSTS)
    c = MDP.from_arrays([sp.csr_array(KEEP), sp.coo_array(REPAIR)], COSTS)
    d = MDP.from_pairs(
        [1, 0, 1, 0], [1, 1, 0, 0], [REPAIR[1], REPAIR[0], KEEP[1], KEEP[0]], {"cost": [3, 3, 2, 0]}
    )
    for m in (b, c, d):
        np.testing.assert_array_equal(m.P.toarray(), a.P.toarray())
        np.testing.assert_array_equal(m.metrics["cost"], a.metrics["cost"])
        assert m.state_of.tolist() == [0, 0, 1, 1] and m.action_of.tolist() == [0, 1, 0, 1]
    assert a.actions == ("0", "1") and a.layout.names == ("state",) and estimation(a) is None


def test_admissible_mask_layout_and_start_distribution():
    lay = StateLayout(("wear",), (2,))
    m = MDP.from_arrays(
        [KEEP, REPAIR],
        COSTS,
        admissible=np.array([[True, False], [True, True]]),
        actions=("keep", "repair"),
        layout=lay,
        start=[0.25, 0.75],
    )
    assert m.n_pairs == 3 and not m.regular
    assert m.start == 1 and m.start_distribution.tolist() == [0.25, 0.75]
    assert m.layout.label(1) == "wear 1"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"P": [[[0.5, 0.4], [0, 1]], REPAIR]},
            r"P\[0\]\[0\] .action 0 in state 0. must sum to 1, found 0.9",
        ),
        ({"P": [KEEP, [[1.0, 0.0, 0.0]]]}, r"P\[1\] must have shape \(2, 2\)"),
        ({"P": np.eye(2)}, "found shape"),
        ({"P": [[[np.nan, 1.0], [0, 1]], REPAIR]}, "finite"),
        ({"P": [[["a", "b"], [0, 1]], REPAIR]}, r"P\[0\] must be an array of real numbers"),
        ({"costs": {"cost": [[0.0, 3.0]]}}, r"costs\['cost'\] must have shape \(2, 2\)"),
        ({"costs": {"cost": [[0.0, np.inf], [1, 1]]}}, "finite"),
        ({"costs": [1, 2]}, "costs"),
        ({"start": 2}, r"start must be .*<= 1"),
        ({"start": [0.5, 0.6]}, "distribution"),
        ({"admissible": [[1, 0], [1, 1]]}, "boolean array of shape"),
        ({"admissible": np.array([[True, True], [False, False]])}, "state 1 has no admissible"),
        ({"actions": ("a",)}, "actions must name 2"),
    ],
)
def test_bad_arrays_name_the_argument(kwargs, message):
    args = {"P": [KEEP, REPAIR], "costs": COSTS} | kwargs
    with pytest.raises(InputError, match=message):
        MDP.from_arrays(args.pop("P"), args.pop("costs"), **args)


def test_bad_pairs_name_the_argument():
    with pytest.raises(InputError, match="pair .state 0, action 0. twice"):
        MDP.from_pairs([0, 0], [0, 0], [[1.0], [1.0]], {"c": [1, 2]})
    with pytest.raises(InputError, match="s_indices must be a non-empty 1-D array of integers"):
        MDP.from_pairs([0.5], [0], [[1.0]], {"c": [1]})
    with pytest.raises(InputError, match=r"costs\['c'\] must have shape \(1,\)"):
        MDP.from_pairs([0], [0], [[1.0]], {"c": [1, 2]})


@pytest.mark.parametrize("seed", range(6))
def test_the_dense_build_skips_no_check_the_full_one_makes(seed):
    """An (A, S, S) array is checked once, in ``from_arrays`` (its rows gathered at once),
    and the model skips ``MDP.__post_init__``'s second pass. The same model through the
    checked route (a list of sparse matrices) and re-checked field by field must be the
    same, bit for bit, with a canonical CSR (sorted, no stored zeros), dense rows or not."""
    rng = np.random.default_rng(seed)
    A, S = 3, 7
    P = rng.random((A, S, S)) * (rng.random((A, S, S)) < (1.0 if seed % 2 else 0.4))
    P[:, np.arange(S), np.arange(S)] += 0.1  # every row has mass
    P /= P.sum(axis=2, keepdims=True)
    mask = rng.random((S, A)) < 0.7
    mask[:, 0] = True
    costs = {"cost": rng.random((S, A)), "d": rng.random((S, A))}
    fast = MDP.from_arrays(P, costs, admissible=mask)
    slow = MDP.from_arrays([sp.csr_array(m) for m in P], costs, admissible=mask)
    again = MDP(fast.n_states, fast.state_of, fast.action_of, fast.P, fast.metrics, 0, fast.actions)
    for m in (slow, again):
        assert m.P.has_canonical_format and np.all(m.P.data != 0)
        for name in ("data", "indices", "indptr"):
            np.testing.assert_array_equal(getattr(fast.P, name), getattr(m.P, name))
        np.testing.assert_array_equal(fast.state_of, m.state_of)
        np.testing.assert_array_equal(fast.action_of, m.action_of)
        for k in costs:
            np.testing.assert_array_equal(fast.metrics[k], m.metrics[k])


@pytest.mark.parametrize("seed", range(4))
def test_per_state_reductions_match_a_loop_over_states(seed):
    """``per_state`` and ``first_minimisers`` (strided and ``argmin`` on a regular grid,
    ``reduceat`` otherwise) against a Python loop over each state's pairs, with ties
    (values drawn from three levels): the minimum, the maximum and the first minimiser."""
    from secopt.mdp.arrays import first_minimisers, per_state

    rng = np.random.default_rng(seed)
    S, A = 6, 3
    for regular in (True, False):
        counts = np.full(S, A) if regular else rng.integers(1, A + 1, S)
        state_of = np.repeat(np.arange(S), counts)
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        q = rng.integers(0, 3, state_of.size).astype(float)
        pairs = [np.flatnonzero(state_of == s) for s in range(S)]
        assert per_state(np.minimum, q, starts, regular).tolist() == [q[p].min() for p in pairs]
        assert per_state(np.maximum, q, starts, regular).tolist() == [q[p].max() for p in pairs]
        first = [int(p[np.flatnonzero(q[p] == q[p].min())[0]]) for p in pairs]
        assert first_minimisers(q, state_of, starts, regular).tolist() == first


def test_models_of_one_size_share_their_default_layout():
    """The default layout (one coordinate ``"state"``) is immutable, so models of one size
    share one object; a given layout is the model's own."""
    P = np.full((1, 3, 3), 1 / 3)
    a, b = MDP.from_arrays(P, {"c": np.ones((3, 1))}), MDP.from_arrays(P, {"c": np.zeros((3, 1))})
    assert a.layout is b.layout and a.layout.names == ("state",) and a.layout.shape == (3,)
    own = StateLayout(("n",), (3,))
    assert MDP.from_arrays(P, {"c": np.ones((3, 1))}, layout=own).layout is own


def test_a_small_dense_model_builds_its_sparse_p_on_first_use():
    """A model from an ``(A, S, S)`` array of at most ``DENSE_MAX_STATES`` states keeps the
    dense rows and builds ``P`` only when read: its small solves never read it. ``P`` is
    then the CSR of the sparse route, bit for bit; a copy, a pickle round trip and
    ``dataclasses.replace`` keep the model; a larger model holds ``P`` from the start."""
    import dataclasses
    import pickle

    from secopt import Objective, solve
    from secopt.mdp.dense import DENSE_MAX_STATES

    rng = np.random.default_rng(3)
    P = rng.random((2, 5, 5)) * (rng.random((2, 5, 5)) < 0.6) + np.eye(5)
    P /= P.sum(axis=2, keepdims=True)
    costs = {"cost": rng.random((5, 2))}
    m = MDP.from_arrays(P, costs)
    solve(m, Objective({"cost": 1.0}))
    solve(m, Objective({"cost": 1.0}), discount=0.9)
    assert "P" not in vars(m)  # not read by either solve
    again = pickle.loads(pickle.dumps(m))
    ref = MDP.from_arrays([sp.csr_array(a) for a in P], costs).P
    for model in (m, again, dataclasses.replace(m, start=1)):
        for name in ("data", "indices", "indptr"):
            np.testing.assert_array_equal(getattr(model.P, name), getattr(ref, name))
    assert "P" in vars(m) and m.P is m.P  # built once
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        assert not hasattr(m, "nothing") and m.nothing
    S = DENSE_MAX_STATES + 1
    big = MDP.from_arrays(np.full((1, S, S), 1.0 / S), {"c": np.ones((S, 1))})
    assert "P" in vars(big) and big.P.nnz == S * S
