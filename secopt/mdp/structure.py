"""Graph structure of a policy's chain (networkx): classes, periods, transient states.

An independent diagnostic beside :func:`secopt.mdp.evaluate.recurrent_classes` (scipy's
strongly connected components, used on the hot path because it is faster). A period above
1 is why RVI uses the aperiodicity transform.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import check_policy

__all__ = ["ChainStructure", "chain_structure", "MAX_CHAIN_STATES"]

#: largest model whose chain structure is computed by networkx (it builds Python objects)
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
    import networkx as nx

    Ppi = model.policy_matrix(check_policy(model, policy))
    G = nx.from_scipy_sparse_array(Ppi, create_using=nx.DiGraph)
    reach = nx.descendants(G, model.start) | {model.start}
    H = G.subgraph(reach)
    classes = [sorted(c) for c in nx.attracting_components(H)]
    periods = tuple(
        1 if nx.is_aperiodic(H.subgraph(c)) else _period(H.subgraph(c)) for c in classes
    )
    sizes = tuple(len(c) for c in classes)
    return ChainStructure(len(reach), len(classes), sizes, periods, len(reach) - int(np.sum(sizes)))


def _period(G) -> int:
    """Period of a strongly connected digraph (gcd of level differences along edges)."""
    import networkx as nx

    root = next(iter(G.nodes))
    level = nx.single_source_shortest_path_length(G, root)
    g = 0
    for u, v in G.edges:
        g = math.gcd(g, level[u] + 1 - level[v])
    return abs(g) or 1
