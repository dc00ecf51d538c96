r"""Which states can reach a target, and how surely: the graph part of a reachability query.

For a target set :math:`T` and the event :math:`F\,T` ("eventually in :math:`T`"), the
qualitative sets of Baier and Katoen, *Principles of Model Checking* (2008), §10.6.1
(algorithms 45-47), computed on the graph of the model alone (which transitions have
positive probability, never how much), so they are exact:

``prob1e``
    :math:`\{s : \max_\pi \Pr^\pi_s(F\,T) = 1\}`, the greatest fixed point of "keep the
    states that can reach :math:`T` using only the pairs whose successors all stay in the
    set" (de Alfaro 1997). With it come those pairs and an *attractor* policy: in each
    state a pair that moves, with positive probability, one step closer (in graph
    distance through those pairs) to :math:`T`, so it reaches :math:`T` with probability
    one from every state of the set.
``prob1a``
    :math:`\{s : \min_\pi \Pr^\pi_s(F\,T) = 1\}`: the non-target states minus those that can
    reach (through non-target states) the set :math:`Z` of ``prob0e``, where some policy
    stays out of :math:`T` for ever; :math:`Z` is the greatest fixed point of "keep the
    states with a pair whose successors all stay in :math:`Z`".

Each fixed point costs one breadth-first search (scipy.sparse.csgraph) per round, and the
rounds stop when a round removes nothing.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

__all__ = ["Reachability", "prob1e", "prob1a", "can_reach"]


@dataclasses.dataclass(frozen=True, eq=False)
class Reachability:
    """The states where the target is reached surely, the pairs that keep them so, and a
    policy that does (``prob1e``; for ``prob1a`` every pair of a sure state keeps it sure)."""

    sure: np.ndarray  # (S,) bool: non-target states of the set
    pairs: np.ndarray  # (L,) bool: pairs at sure states whose successors are sure or target
    attractor: np.ndarray | None  # (S,) pair index per sure state (-1 elsewhere), prob1e


def _leave(model, keep: np.ndarray) -> np.ndarray:
    """Per pair, whether it has a successor outside ``keep`` (a state mask)."""
    return (model.P @ (~keep).astype(float)) > 0.0


def _graph(model, pairs: np.ndarray) -> sp.csr_array:
    """``(S, S)``: an edge s -> s' where one of ``pairs`` at s reaches s'."""
    S = model.n_states
    idx = np.flatnonzero(pairs)
    B = sp.csr_array(
        (np.ones(idx.size), (model.state_of[idx], np.arange(idx.size))), shape=(S, idx.size)
    )
    G = sp.csr_array(B @ model.P[idx])
    G.data[:] = 1.0
    return G


def _reversed(rows, cols, targets, n: int) -> sp.csr_array:
    """The reversed graph of the edges ``rows -> cols`` with a node ``n`` before the
    targets, with 32-bit indices (scipy's csgraph wants them; older scipy refuses 64)."""
    heads = np.r_[cols, np.full(int(targets.sum()), n)].astype(np.int32)
    tails = np.r_[rows, np.flatnonzero(targets)].astype(np.int32)
    G = sp.csr_array((np.ones(heads.size), (heads, tails)), shape=(n + 1, n + 1))
    G.indices, G.indptr = G.indices.astype(np.int32), G.indptr.astype(np.int32)
    return G


def can_reach(G: sp.csr_array, targets: np.ndarray, within: np.ndarray) -> np.ndarray:
    """States of ``within`` from which a path of ``G`` through ``within`` reaches
    ``targets`` (the targets themselves excluded), by one breadth-first search from a node
    added before the targets in the reversed graph."""
    S = G.shape[0]
    rows = G.tocoo()
    keep = within[rows.row]
    rev = _reversed(rows.row[keep], rows.col[keep], targets, S)
    order = csg.breadth_first_order(rev, S, directed=True, return_predecessors=False)
    out = np.zeros(S + 1, dtype=bool)
    out[order] = True
    return out[:S] & within & ~targets


def prob1e(model, target: np.ndarray) -> Reachability:
    """The states that some policy takes to ``target`` with probability one, the pairs
    that keep them so, and an attractor policy (module docstring).

    Examples
    --------
    State 0 may stay for ever (action 0) or move to the target 1 (action 1); state 2 can
    only stay: 0 is sure, 2 is not.

    >>> from secopt import MDP
    >>> m = MDP.from_arrays([np.eye(3), [[0, 1, 0], [0, 1, 0], [0, 0, 1]]], {"c": np.ones((3, 2))})
    >>> r = prob1e(m, np.array([False, True, False]))
    >>> r.sure.tolist(), int(m.action_of[r.attractor[0]])
    ([True, False, False], 1)
    """
    target = np.asarray(target, dtype=bool)
    sure = ~target
    while True:
        pairs = sure[model.state_of] & ~_leave(model, sure | target)
        reached = can_reach(_graph(model, pairs), target, sure)
        if np.array_equal(reached, sure):
            break
        sure = reached
    pairs = sure[model.state_of] & ~_leave(model, sure | target)
    return Reachability(sure, pairs, _attractor(model, pairs, target, sure))


def _attractor(model, pairs, target, sure) -> np.ndarray:
    """A pair per sure state one graph step closer to the target (module docstring)."""
    S = model.n_states
    G = _graph(model, pairs)
    rows = G.tocoo()
    rev = _reversed(rows.row, rows.col, target, S)
    dist = csg.shortest_path(rev, directed=True, unweighted=True, indices=S)[:S] - 1.0
    P = model.P
    succ = dist[P.indices]
    succ[P.data <= 0.0] = np.inf
    nearest = np.full(model.n_pairs, np.inf)
    filled = np.diff(P.indptr) > 0
    nearest[filled] = np.minimum.reduceat(succ, P.indptr[:-1][filled])
    good = pairs & (nearest == dist[model.state_of] - 1.0)
    attractor = np.full(S, -1, dtype=np.int64)
    idx = np.flatnonzero(good)
    attractor[model.state_of[idx[::-1]]] = idx[::-1]  # the first good pair of each state
    return attractor


def prob1a(model, target: np.ndarray) -> Reachability:
    """The states that every policy takes to ``target`` with probability one (module
    docstring); every pair of such a state keeps it so.

    Examples
    --------
    >>> from secopt import MDP
    >>> m = MDP.from_arrays([np.eye(3), [[0, 1, 0], [0, 1, 0], [0, 1, 0]]], {"c": np.ones((3, 2))})
    >>> prob1a(m, np.array([False, True, False])).sure.tolist()
    [False, False, False]
    """
    target = np.asarray(target, dtype=bool)
    avoid = ~target  # prob0e: some policy stays out of the target for ever
    while True:
        staying = avoid[model.state_of] & ~_leave(model, avoid)
        shrunk = np.zeros(model.n_states, dtype=bool)
        shrunk[model.state_of[staying]] = True
        if np.array_equal(shrunk, avoid):
            break
        avoid = shrunk
    everything = np.ones(model.n_pairs, dtype=bool)
    escaping = avoid | can_reach(_graph(model, everything), avoid, ~target)
    sure = ~target & ~escaping
    return Reachability(sure, sure[model.state_of], None)
