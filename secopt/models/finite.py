r"""Exact state spaces of finite-horizon problems (Sections III-A, IV-B, V).

At decision :math:`k` the counters satisfy :math:`n, n_e \le k-1 \le K-1`. So the
known-eavesdropper model with truncation :math:`N = K` (:func:`secopt.models.known.known_model`)
never clips a reachable state, and dynamic programming over it is exact. For the unknown
eavesdropper the belief after :math:`k-1` decisions is one of the :math:`Q^{k-1}` beliefs of
histories of length :math:`k-1` (:math:`Q = 2` symbols on the i.i.d. link; on a Markov link
or with power levels one per distinct eavesdrop probability, plus waiting,
:mod:`secopt.models.unknown`). :func:`secopt.models.unknown.unknown_model` with
:math:`N = K` holds all of them and never merges mass before stage :math:`K+1`, so it is the
exact update :math:`\Phi` of eq. (15) (belief_vector). With ``truncation = N < K`` the
beliefs use :math:`\Phi^N` of Remark 4.1 (belief_discret_remark); the receiver's counter
still runs to :math:`K`.

Size limit
    The exact unknown pattern has :math:`(K+1)(2^{K+1}-1)` states: K = 14 is 491,505
    states (DP in well under a second), and K = 16 is the largest under the memory guard
    :data:`secopt.models.unknown.MAX_UNKNOWN_STATES`; a Markov link multiplies the count by
    its channel states and grows the beliefs as :math:`Q^{K}`. Beyond that, give
    ``model.truncation = N``.
"""

from __future__ import annotations

from secopt.base import sizes, validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP
from secopt.models.known import known_model
from secopt.models.unknown import (
    MAX_UNKNOWN_STATES,
    unknown_model,
    unknown_state_count,
    unknown_state_formula,
)
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.system import System

__all__ = ["finite_model"]


def finite_model(
    system: System,
    channel: Channel | MarkovChannel,
    K: int,
    eavesdropper: str = "known",
    truncation: int | None = None,
) -> MDP:
    """The exact state space for horizon ``K`` (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> finite_model(s, Channel(0.6, 0.5), 10).n_states
    121
    """
    validate.instance(system, "system", System)
    K = validate.integer(K, "model.horizon", minimum=1)
    validate.choice(eavesdropper, "model.eavesdropper", ("known", "unknown"))
    system.check_counter(K, "model.horizon")
    if eavesdropper == "known":
        states = getattr(channel, "n_states", 1) * (K + 1) ** 2
        sizes.dp_size(K, states)  # before the model is built
        return known_model(system, channel, K)
    if truncation is not None:
        truncation = validate.integer(truncation, "model.truncation", minimum=1)
    N = K if truncation is None or truncation >= K else truncation
    S = unknown_state_count(N, channel, counter_max=K)
    if S > MAX_UNKNOWN_STATES:
        raise InputError(
            f"model.horizon = {K} with eavesdropper = 'unknown' needs "
            f"{unknown_state_formula(N, channel, K)} = {S:,} "
            f"states with N = {N} (limit {MAX_UNKNOWN_STATES:,}, i.e. exact up to K = 16 on "
            "the i.i.d. link); set model.truncation = N < K to use the truncated update Phi^N"
        )
    return unknown_model(system, channel, N, counter_max=K)
