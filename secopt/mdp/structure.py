"""Graph structure of a policy's chain: classes, periods, transient states.

Vectorised on ``scipy.sparse.csgraph``: the states reachable from the start (one
breadth-first search), its closed classes (strongly connected components no edge leaves,
:func:`secopt.mdp.evaluate.recurrent_classes`), and each class's period, the gcd over its
edges ``u -> v`` of ``level(u) + 1 - level(v)`` with ``level`` the breadth-first distance
from a root of the class. networkx took 7 s for this at N = 200 (more than the LP), and
every report paid it twice; it stays the tests' independent reference. A period above 1
is why RVI uses the aperiodicity transform.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import check_policy, graph, reachable, recurrent_classes

__all__ = ["ChainStructure", "attractor", "chain_structure", "closed_core", "MAX_CHAIN_STATES"]

#: largest model whose chain structure a report computes
MAX_CHAIN_STATES = 50_000


@dataclasses.dataclass(frozen=True)
class ChainStructure:
    """States reachable from the start, recurrent classes with sizes and periods."""

    reachable: int
    recurrent_classes: int
    class_sizes: tuple[int, ...]
    periods: tuple[int, ...]
    transient: int


def chain_structure(model: MDP, policy) -> ChainStructure:
    """Structure of the chain of ``policy`` from the start state.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model
    >>> m = known_model(System([[1.2]], [[1]], [[1]], [[1]]), Channel(0.6, 0.5), N=3)
    >>> chain_structure(m, np.ones(m.n_states)).recurrent_classes
    1
    """
    Ppi = sp.csr_array(model.policy_matrix(check_policy(model, policy)))
    Ppi.eliminate_zeros()
    reach = reachable(Ppi, model.start)
    classes = recurrent_classes(Ppi, model.start)
    periods = tuple(_period(Ppi, c) for c in classes)
    sizes = tuple(int(c.size) for c in classes)
    return ChainStructure(
        int(reach.size), len(classes), sizes, periods, int(reach.size) - int(np.sum(sizes))
    )


def _period(P: sp.csr_array, cls: np.ndarray) -> int:
    """Period of the closed class ``cls`` of ``P`` (module docstring)."""
    if cls.size == 1:
        return 1
    sub = graph(P[cls][:, cls])
    level = csg.shortest_path(sub, unweighted=True, indices=0)
    u, v = sub.nonzero()
    g = np.gcd.reduce((level[u] + 1 - level[v]).astype(np.int64))
    return int(abs(g)) or 1


def attractor(
    model: MDP, target: np.ndarray, q: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Actions that lead every state into the set ``target`` with probability one.

    ``dist[s]`` is the least number of steps in which some policy can reach ``target``
    from ``s`` with positive probability (a breadth-first search backwards over the moves
    any action allows, from all of ``target`` at once); ``action[s]`` an action of ``s``
    with a move to a state at ``dist[s] - 1``, the one of least ``q`` (pair values) among
    them. A policy taking ``action`` outside ``target`` reaches it with probability one
    from every state of finite distance: from any such state, the next ``max dist``
    steps reach it with probability at least ``delta^max dist > 0`` (``delta`` the least
    positive transition probability). ``dist`` is ``inf`` and ``action`` ``-1`` where
    ``target`` cannot be reached, and ``0`` and ``-1`` on ``target`` itself.

    Examples
    --------
    Three states in a row: "left" moves one state left, "stay" stays; to reach state 0:

    >>> left = [[1, 0, 0], [1, 0, 0], [0, 1, 0]]
    >>> m = MDP.from_arrays([np.eye(3), left], {"c": np.zeros((3, 2))}, actions=("stay", "left"))
    >>> dist, action = attractor(m, np.array([True, False, False]))
    >>> dist.tolist(), action.tolist()
    ([0.0, 1.0, 2.0], [-1, 1, 1])
    """
    S, L = model.n_states, model.n_pairs
    target = np.asarray(target, dtype=bool)
    P = model.P if model.P.has_canonical_format else sp.csr_array(model.P)
    if not np.all(P.data > 0.0):
        P = P.copy()  # a stored zero is no move
        P.eliminate_zeros()
    E = sp.csr_array((np.ones(L), (model.state_of, np.arange(L))), shape=(S, L))
    G = sp.csr_array((E @ P).T)  # an edge s' -> s for each move s -> s'
    root = sp.csr_array(
        (np.ones(int(target.sum())), (np.full(int(target.sum()), S), np.flatnonzero(target))),
        shape=(S + 1, S + 1),
    )
    G = sp.csr_array(sp.block_diag([G, sp.csr_array((1, 1))]) + root)
    dist = csg.shortest_path(graph(G), unweighted=True, indices=S)[:S] - 1.0
    dist[target] = 0.0
    nearest = np.minimum.reduceat(dist[P.indices], P.indptr[:-1])  # every row has a move
    step = np.isfinite(dist[model.state_of]) & (nearest == dist[model.state_of] - 1.0)
    values = np.zeros(L) if q is None else np.asarray(q, dtype=float)
    pairs = model.greedy_pairs(np.where(step, values, np.inf))
    action = np.where(step[pairs] & ~target, model.action_of[pairs], -1)
    return dist, action


def closed_core(model: MDP, states: np.ndarray) -> np.ndarray:
    """The largest subset of ``states`` (a mask) that some stationary policy never leaves:
    every state in it has an action all of whose moves stay in it. Such a set holds a
    recurrent class of some policy; outside it no policy recurs within ``states``.

    The fixpoint of removing the states without such an action, one sparse product per
    round (a safety game's greatest fixpoint).

    Examples
    --------
    State 0 can stay (action 0) or move to 1; state 1 can only move to 0; state 2 must
    move to 0. Within {0, 1} some policy stays forever (state 0 staying); within {1, 2}
    none does:

    >>> stay = [[1, 0, 0], [1, 0, 0], [1, 0, 0]]
    >>> move = [[0, 1, 0], [1, 0, 0], [1, 0, 0]]
    >>> m = MDP.from_arrays([stay, move], {"c": np.zeros((3, 2))})
    >>> closed_core(m, np.array([True, True, False])).tolist()
    [True, True, False]
    >>> closed_core(m, np.array([False, True, True])).tolist()
    [False, False, False]
    """
    core = np.asarray(states, dtype=bool).copy()
    while core.any():
        leaks = model.P @ (~core).astype(float)  # probability of leaving, per pair
        stays = core[model.state_of] & (leaks == 0.0)
        keep = np.zeros(model.n_states, dtype=bool)
        keep[model.state_of[stays]] = True
        if np.array_equal(keep, core):
            break
        core = keep
    return core
