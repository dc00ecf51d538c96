"""Chain structure by networkx."""

import networkx as nx
import numpy as np

from secopt import known_model
from secopt.mdp.structure import ChainStructure, _period, chain_structure


def test_chain_structure(paper_system, channel):
    m = known_model(paper_system, channel, 6)
    # always transmit: one aperiodic class containing (0, 0) (self-loop w.p. lam lam_e)
    st = chain_structure(m, np.ones(m.n_states))
    assert st.recurrent_classes == 1 and st.periods == (1,)
    # never transmit: (0,0) -> (1,1) -> ... -> (6,6) absorbing; 6 transient states
    assert chain_structure(m, np.zeros(m.n_states)) == ChainStructure(7, 1, (1,), (1,), 6)


def test_period_of_cycle():
    assert _period(nx.cycle_graph(4, create_using=nx.DiGraph)) == 4
