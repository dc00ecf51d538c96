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

__all__ = ["ChainStructure", "chain_structure", "MAX_CHAIN_STATES"]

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
