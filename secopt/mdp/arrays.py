"""Array preparation for a user's MDP: per-action matrices or QuantEcon pairs to pair form.

:meth:`secopt.mdp.core.MDP.from_arrays` and :meth:`~secopt.mdp.core.MDP.from_pairs` call
these; they return the keyword arguments of :class:`~secopt.mdp.core.MDP` (pairs sorted by
state, then action, as the vectorised solvers need). Every check names the argument, the
expected and the found.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.tolerances import ROW_SUM_ATOL
from secopt.mdp.layout import StateLayout

__all__ = [
    "from_arrays",
    "from_pairs",
    "checked_fields",
    "checked_transitions",
    "checked_labels",
    "checked_initial",
    "first_bad_probability",
    "per_state",
    "csr_of_dense",
    "first_minimisers",
    "SMALLEST_PROBABILITY",
]

#: the least positive transition probability a model may hold: the smallest normal double
#: (a subnormal one, 5e-324, has no digits left, and the expected time to take it, 1e323,
#: overflows with the first cost it multiplies)
SMALLEST_PROBABILITY = float(np.finfo(float).tiny)


def from_arrays(P, costs: Mapping, start, admissible, actions, layout) -> dict:
    """``MDP`` fields from ``P`` (A, S, S) and ``(S, A)`` metric tables (``MDP.from_arrays``)."""
    dense = _dense_stack(P)  # one (A, S, S) array: its pairs' rows gathered at once
    mats = _action_matrices(P) if dense is None else None
    A, S = (len(mats), mats[0].shape[0]) if dense is None else dense.shape[:2]
    if admissible is None:
        mask = np.ones((S, A), dtype=bool)
    else:
        mask = np.asarray(admissible)
        if mask.shape != (S, A) or mask.dtype != bool:
            raise InputError(
                f"admissible must be a boolean array of shape ({S}, {A}), found "
                f"{validate.describe(admissible)} of shape {mask.shape}"
            )
    s_idx, a_idx = np.nonzero(mask)
    if dense is None:
        stacked = sp.csr_array(sp.vstack(mats))  # row a*S + s is P[a][s]
        sums = np.asarray(stacked.sum(axis=1)).ravel()[a_idx * S + s_idx]
    else:
        rows = dense[a_idx, s_idx]
        sums = rows.sum(axis=1)
    if sums.size and np.abs(sums - 1.0).max() > ROW_SUM_ATOL:
        l = int(np.argmax(np.abs(sums - 1.0)))
        raise InputError(
            f"P[{a_idx[l]}][{s_idx[l]}] (action {a_idx[l]} in state {s_idx[l]}) must sum to 1, "
            f"found {float(sums[l])!r}"
        )
    tables = {
        validate.text(name, "costs key"): validate.array(v, f"costs[{name!r}]", shape=(S, A))[
            s_idx, a_idx
        ]
        for name, v in validate.mapping(costs, "costs").items()
    }
    if dense is None:
        return _fields(
            S, s_idx, a_idx, stacked[a_idx * S + s_idx], tables, start, actions, A, layout
        )
    bad = first_bad_probability(rows.ravel())
    if bad is not None:
        l, why = bad[0] // S, bad[1]
        raise InputError(f"P[{a_idx[l]}][{s_idx[l]}] (action {a_idx[l]} in state {s_idx[l]}) {why}")
    # every field is now as MDP.__post_init__ would check it: pairs from a mask's nonzeros
    # (sorted by state, then action), rows finite, summing to 1, with no bad entry
    fields = _fields(S, s_idx, a_idx, None, tables, start, actions, A, layout)
    return {**fields, "_dense": rows}  # the rows stand for P (MDP.__post_init__)


def csr_of_dense(rows: np.ndarray) -> sp.csr_array:
    """The canonical CSR of a dense matrix (sorted, no stored zeros), without scipy's COO
    detour: ``P`` of a model built by :func:`from_arrays` (``MDP.P``).

    Examples
    --------
    >>> P = csr_of_dense(np.array([[0.5, 0.5], [0.0, 1.0]]))
    >>> P.indices.tolist(), P.indptr.tolist(), P.has_canonical_format
    ([0, 1, 1], [0, 2, 3], True)
    """
    L, S = rows.shape
    if np.count_nonzero(rows) == rows.size:  # no zero entry: each row holds every column
        columns = np.broadcast_to(np.arange(S, dtype=np.int64), (L, S)).ravel()
        return sp.csr_array((rows.ravel(), columns, np.arange(0, L * S + 1, S)), shape=rows.shape)
    r, c = np.nonzero(rows)
    indptr = np.zeros(rows.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=rows.shape[0]), out=indptr[1:])
    return sp.csr_array((rows[r, c], c, indptr), shape=rows.shape)


def _dense_stack(P) -> np.ndarray | None:
    """``P`` as one finite real ``(A, S, S)`` float array where it is one (an array, or
    nested sequences of numbers), else ``None``: sparse matrices, ragged or non-finite
    input take :func:`_action_matrices`, whose checks name the matrix at fault."""
    if sp.issparse(P) or isinstance(P, (str, bytes, Mapping)):
        return None
    if isinstance(P, (list, tuple)) and any(sp.issparse(m) for m in P):
        return None
    try:
        arr = np.asarray(P)
    except (TypeError, ValueError):  # ragged
        return None
    if arr.ndim != 3 or arr.dtype.kind not in "iuf" or 0 in arr.shape:
        return None
    if arr.shape[1] != arr.shape[2]:
        return None
    arr = arr.astype(np.float64, copy=False)
    return arr if np.isfinite(arr).all() else None


def from_pairs(s_indices, a_indices, P, costs: Mapping, start, actions, layout) -> dict:
    """``MDP`` fields from QuantEcon's state-action form, pairs in any order (``MDP.from_pairs``)."""
    s_idx = validate.indices(s_indices, "s_indices")
    a_idx = validate.indices(a_indices, "a_indices")
    L = s_idx.size
    if a_idx.size != L:
        raise InputError(
            f"s_indices and a_indices must have the same length, found {L} and {a_idx.size}"
        )
    Pm = (
        validate.sparse(P, "P")
        if sp.issparse(P)
        else sp.csr_array(validate.array(P, "P", shape=(L, None)))
    )
    if Pm.shape[0] != L:
        raise InputError(f"P must have shape ({L}, S), found {Pm.shape}")
    order = np.lexsort((a_idx, s_idx))
    s_idx, a_idx = s_idx[order], a_idx[order]
    dup = (np.diff(s_idx) == 0) & (np.diff(a_idx) == 0)
    if np.any(dup):
        l = int(np.argmax(dup))
        raise InputError(
            f"s_indices/a_indices name the pair (state {s_idx[l]}, action {a_idx[l]}) twice"
        )
    tables = {
        validate.text(name, "costs key"): validate.array(v, f"costs[{name!r}]", shape=(L,))[order]
        for name, v in validate.mapping(costs, "costs").items()
    }
    A = int(a_idx.max()) + 1 if actions is None else len(actions)
    return _fields(Pm.shape[1], s_idx, a_idx, Pm[order], tables, start, actions, A, layout)


def _fields(S, s_idx, a_idx, rows, tables, start, actions, A, layout) -> dict:
    if actions is None:
        actions = tuple(str(a) for a in range(A))  # "0", "1", ...: names by construction
    else:
        actions = validate.texts(actions, "actions")
    if layout is not None:
        validate.instance(layout, "layout", StateLayout)
    if len(actions) != A or a_idx.max() >= len(actions):
        raise InputError(
            f"actions must name {max(A, int(a_idx.max()) + 1)} actions, found {len(actions)}"
        )
    first_missing(S, s_idx)
    initial = None
    if np.ndim(start) == 0:
        start = validate.integer(start, "start", minimum=0, maximum=S - 1)
    else:
        initial = validate.array(start, "start", shape=(S,))
        if initial.min() < 0 or abs(initial.sum() - 1.0) > ROW_SUM_ATOL:
            raise InputError(
                f"start must be a state in 0..{S - 1} or a distribution over the {S} states, "
                f"found entries summing to {initial.sum()!r} (min {initial.min()!r})"
            )
        start = int(np.argmax(initial))
    return dict(
        n_states=S,
        state_of=np.asarray(s_idx, dtype=np.int64),
        action_of=np.asarray(a_idx, dtype=np.int64),
        P=rows if rows is None or isinstance(rows, sp.csr_array) else sp.csr_array(rows),
        metrics=tables,
        start=start,
        actions=tuple(actions),
        layout=layout,
        initial=initial,
    )


def _action_matrices(P) -> list:
    """``P`` as a list of A square CSR matrices (one per action), checked for shape."""
    if sp.issparse(P) or (isinstance(P, np.ndarray) and P.ndim != 3):
        raise InputError(
            f"P must be (A, S, S) or a sequence of A (S, S) matrices, found shape {P.shape}"
        )
    if isinstance(P, (str, bytes, Mapping)) or not hasattr(P, "__len__") or len(P) == 0:
        raise InputError(
            f"P must be (A, S, S) or a sequence of A (S, S) matrices, found {validate.describe(P)}"
        )
    mats = [
        validate.sparse(m, f"P[{a}]")
        if sp.issparse(m)
        else sp.csr_array(validate.array(m, f"P[{a}]"))
        for a, m in enumerate(P)
    ]
    S = mats[0].shape[0]
    if S == 0:
        raise InputError(f"P must have at least one state, found P[0] of shape {mats[0].shape}")
    for a, m in enumerate(mats):
        if m.shape != (S, S):
            raise InputError(f"P[{a}] must have shape ({S}, {S}), found {m.shape}")
    return mats


def checked_pairs(n_states, state_of, action_of, actions) -> tuple:
    """``MDP``'s pair arrays checked: integers, sorted by state then strictly by action,
    every state with a pair (before anything of ``n_states`` entries is built), the
    actions a sequence of names."""
    S = validate.integer(n_states, "MDP.n_states", minimum=1)
    actions = validate.texts(actions, "MDP.actions")
    arrs = []
    for name, value in (("MDP.state_of", state_of), ("MDP.action_of", action_of)):
        raw = np.asarray(value) if not isinstance(value, (str, bytes)) else np.asarray([value])
        if raw.ndim != 1 or raw.size == 0 or raw.dtype.kind not in "iu":
            raise InputError(
                f"{name} must be a non-empty 1-D array of integers, found {validate.describe(value)}"
            )
        arrs.append(raw.astype(np.int64))
    s_idx, a_idx = arrs
    L, A = s_idx.size, len(actions)
    if a_idx.size != L:
        raise InputError(
            f"MDP.state_of and MDP.action_of must have equal lengths, found {L} and {a_idx.size}"
        )
    if s_idx.min() < 0 or s_idx.max() >= S or a_idx.min() < 0 or a_idx.max() >= A:
        raise InputError(f"MDP pairs must have states in 0..{S - 1} and actions in 0..{A - 1}")
    step = np.diff(s_idx)
    if np.any(step < 0) or np.any((step == 0) & (np.diff(a_idx) <= 0)):
        raise InputError("MDP pairs must be sorted by state, then strictly by action")
    first_missing(S, s_idx)
    return S, s_idx, a_idx, actions


def checked_fields(n_states, state_of, action_of, actions, P, metrics) -> dict:
    """``MDP``'s data fields checked (:func:`checked_pairs`, :func:`checked_transitions`,
    :func:`checked_metrics`), by name."""
    S, s_idx, a_idx, actions = checked_pairs(n_states, state_of, action_of, actions)
    return {
        "n_states": S,
        "state_of": s_idx,
        "action_of": a_idx,
        "actions": actions,
        "P": checked_transitions(P, s_idx.size, S),
        "metrics": checked_metrics(metrics, s_idx.size),
    }


def checked_metrics(metrics, L: int) -> dict[str, np.ndarray]:
    """``MDP.metrics``: non-empty names, finite real float arrays of shape ``(L,)``."""
    out = {}
    for name, values in validate.mapping(metrics, "MDP.metrics").items():
        validate.text(name, "MDP.metrics key")
        out[name] = validate.array(values, f"MDP.metrics[{name!r}]", shape=(L,))
    return out


def first_missing(S: int, s_idx: np.ndarray) -> None:
    """Raise naming the first of the ``S`` states without a pair (``s_idx`` sorted), in
    O(L): no array of ``S`` entries is built, as a P of 2^40 columns would need."""
    if s_idx[0] == 0 and s_idx[-1] == S - 1 and np.count_nonzero(s_idx[1:] != s_idx[:-1]) == S - 1:
        return  # S distinct sorted values in 0..S-1: every state
    states = np.unique(s_idx)
    if states.size == S:
        return
    gap = np.flatnonzero(states != np.arange(states.size))
    s = int(gap[0]) if gap.size else int(states.size)
    raise InputError(
        f"state {s} has no admissible action (P has {S} columns, so {S} states, and the "
        f"pairs cover {states.size})"
    )


def checked_transitions(P, L: int, S: int) -> sp.csr_array:
    """``MDP.P`` as CSR, checked: shape ``(L, S)``, finite, non-negative, rows summing to 1
    and no subnormal probability (:data:`SMALLEST_PROBABILITY`)."""
    if not sp.issparse(P):
        P = sp.csr_array(validate.array(P, "MDP.P"))
    elif not isinstance(P, sp.csr_array) or P.dtype != np.float64:
        P = validate.sparse(P, "MDP.P")
    if P.shape != (L, S):
        raise InputError(f"MDP.P must have shape ({L}, {S}), found {P.shape}")
    if P.nnz and not np.all(np.isfinite(P.data)):
        raise InputError("MDP.P must have finite entries, found NaN or inf")
    rows = np.zeros(L)
    if P.nnz:  # reduceat gives an empty row the next entry: those are set to 0 after
        rows = np.add.reduceat(P.data, np.minimum(P.indptr[:-1], P.nnz - 1))
        rows[np.diff(P.indptr) == 0] = 0.0
    if np.max(np.abs(rows - 1.0)) > ROW_SUM_ATOL:
        l = int(np.argmax(np.abs(rows - 1.0)))
        raise InputError(f"MDP.P row {l} sums to {float(rows[l])!r}, expected 1")
    bad = first_bad_probability(P.data)
    if bad is not None:
        l = int(np.searchsorted(P.indptr, bad[0], side="right") - 1)
        raise InputError(f"MDP.P row {l} {bad[1]}")
    return P


def first_bad_probability(data: np.ndarray) -> tuple[int, str] | None:
    """The index of the first entry of ``data`` that no transition probability may be
    (negative, or positive below :data:`SMALLEST_PROBABILITY`) and what is wrong with
    it, or ``None``; each caller names where the entry sits.

    Examples
    --------
    >>> first_bad_probability(np.array([0.5, 0.0, -0.25]))
    (2, 'has a negative probability -0.25')
    """
    bad = ((data < SMALLEST_PROBABILITY) & (data != 0.0)).nonzero()[0]
    if bad.size == 0:
        return None
    k = int(bad[0])
    if data[k] < 0:
        return k, f"has a negative probability {float(data[k])!r}"
    return k, (
        f"has a probability {float(data[k])!r} below the smallest normal double "
        f"{SMALLEST_PROBABILITY:.3g}: a passage that rare overflows every expected time; "
        "make it 0, or at least that"
    )


def per_state(ufunc: np.ufunc, q: np.ndarray, starts: np.ndarray, regular: bool) -> np.ndarray:
    """``ufunc`` (``np.minimum``, ``np.maximum``) over each state's pairs of the pair
    values ``q`` (pairs sorted by state, state ``s``'s from ``starts[s]``). Where every
    state has the same actions (``regular``) the pairs form a grid, reduced by strided
    element-wise calls: the same values, many times faster than ``reduceat`` (0.2 ms
    against 0.03 at 40,000 pairs).

    Examples
    --------
    >>> q = np.array([3.0, 1.0, 2.0, 5.0])
    >>> per_state(np.minimum, q, np.array([0, 2]), True).tolist()
    [1.0, 2.0]
    """
    if not regular or q.ndim != 1 or starts.size < 2:
        return ufunc.reduceat(q, starts)
    n_actions = int(starts[1])
    out = q[0::n_actions].copy()
    for a in range(1, n_actions):
        ufunc(out, q[a::n_actions], out=out)
    return out


def first_minimisers(
    q: np.ndarray, state_of: np.ndarray, starts: np.ndarray, regular: bool
) -> np.ndarray:
    """Per state, the index of the first pair that minimises the pair values ``q`` (pairs
    sorted by state, :func:`per_state`); of a ``regular`` model's ``(S, A)`` grid by
    ``argmin``, which takes the first.

    Examples
    --------
    >>> q = np.array([3.0, 1.0, 2.0, 2.0])
    >>> first_minimisers(q, np.array([0, 0, 1, 1]), np.array([0, 2]), True).tolist()
    [1, 2]
    """
    if regular and starts.size:
        return np.argmin(q.reshape(starts.size, -1), axis=1) + starts
    cand = np.where(
        q <= per_state(np.minimum, q, starts, regular)[state_of], np.arange(q.size), q.size
    )
    return per_state(np.minimum, cand, starts, regular)


def checked_initial(initial, n_states: int) -> np.ndarray:
    """``MDP.initial``: a distribution over the ``n_states`` states."""
    p0 = np.asarray(initial, dtype=float)
    if p0.shape != (n_states,) or not np.all(np.isfinite(p0)) or p0.min() < 0:
        raise InputError(f"MDP.initial must be a distribution of shape ({n_states},)")
    if abs(p0.sum() - 1.0) > ROW_SUM_ATOL:
        raise InputError(f"MDP.initial must sum to 1, found {p0.sum()!r}")
    return p0


def checked_labels(labels, n_states: int) -> dict[str, np.ndarray]:
    """``MDP.labels`` as a dict of read-only boolean masks of shape ``(n_states,)`` (a
    label may be given as a mask or as state indices)."""
    validate.instance(labels, "MDP.labels", Mapping)
    out = {}
    for name, states in labels.items():
        validate.instance(name, "MDP.labels key", str)
        mask = validate.state_mask(states, f"MDP.labels[{name!r}]", n_states)
        mask.setflags(write=False)
        out[name] = mask
    return out
