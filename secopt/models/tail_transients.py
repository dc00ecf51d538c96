r"""Untruncated metrics through the transient states (:mod:`secopt.models.tails`).

The long-run law puts no mass on transient states, but the counter's *cost* can still
blow up there: if the start reaches the level process through transient states in which
the counter survives with :math:`\rho(T_R)\max(1, \rho(A)^2) \ge 1` (a link state that
blocks every transmission for a geometric time, say), the expected cost at step :math:`k`
grows like :math:`(\rho(T_R)\rho(A)^2)^k` and its Cesàro average is infinite though the
class is left for good: the trace metric is ``inf`` with that product as its reason.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from secopt.mdp.core import MDP
from secopt.mdp.evaluate import Evaluation, reachable
from secopt.mdp.linalg import spectral_radius, spectral_radius_below

__all__ = ["transient_states", "transient_blowup"]


def transient_states(model: MDP, policy: np.ndarray, evaluation: Evaluation) -> np.ndarray:
    """The states the start reaches under ``policy`` that are in no recurrent class."""
    support = np.flatnonzero(model.start_distribution > 0)
    seen = np.zeros(model.n_states, dtype=bool)
    seen[reachable(model.policy_matrix(policy), support)] = True
    for cls in evaluation.recurrent_classes:
        seen[cls] = False
    return np.flatnonzero(seen)


def transient_blowup(tail, seq, Tpi: sp.csr_array, transient: np.ndarray) -> str:
    """Why a trace metric is infinite through the transient states (module docstring),
    or ``""``; ``tail`` a :class:`~secopt.models.tails.CounterTail`."""
    if transient.size == 0:
        return ""
    entry = np.asarray(tail.entry)[transient] > 0
    if not entry.any():
        return ""
    TT = sp.csr_array(Tpi[transient][:, transient])
    starts = np.flatnonzero(entry)
    reach = np.zeros(transient.size, dtype=bool)
    reach[reachable(TT, starts)] = True
    TR = sp.csr_array(TT[reach][:, reach])
    if spectral_radius_below(TR, 1.0 / seq.growth):
        return ""
    rho = spectral_radius(TR)
    return (
        f"beyond N = {tail.N} the counter {tail.counter} survives on transient states the "
        f"start reaches with spectral radius rho(T) = {rho:.6g} per step and rho(T) "
        f"max(1, rho(A)^2) = {rho * seq.growth:.6g} >= 1: its expected cost grows without "
        "bound while the chain is still there"
    )
