r"""Truncated belief MDP for sends = "estimate", eavesdropper = "unknown" (Sections IV, V-B).

The scheduler does not see :math:`\gamma_{e,k}`; it tracks the belief
:math:`\pi_e \in \mathbb R^{N+1}` of the eavesdropper's covariance index, updated by the
truncated map :math:`\Phi^N` of Remark 4.1 (belief_discret_remark):

* :math:`\nu = 0`: :math:`[0, \pi^{(0)}, \dots, \pi^{(N-2)}, \pi^{(N-1)} + \pi^{(N)}]`,
* :math:`\nu = 1`: :math:`[\lambda_e, (1-\lambda_e)\pi^{(0)}, \dots, (1-\lambda_e)(\pi^{(N-1)} + \pi^{(N)})]`,

starting from :math:`\pi_e = e_0`. The last component is :math:`P(P_e \ge f^N(\bar P))`.

Reachable beliefs
    A belief is fixed by the decision history: for a history of length :math:`L < N`
    by all its :math:`L` decisions (the initial mass sits at index :math:`L`), and for
    :math:`L \ge N` by the last :math:`N` decisions only. Different histories give
    different beliefs (the non-zero components locate the transmissions), so there are
    exactly :math:`\sum_{L<N} 2^L + 2^N = 2^{N+1} - 1` of them, as the paper counts. They are
    enumerated by history, with no floating-point deduplication. Histories are written
    oldest decision first.

MDP
    State :math:`(n, b)` with index :math:`n B + b`, :math:`B = 2^{N+1}-1` (layout
    ``("n", "belief")``; a belief renders as its index and decision history). The belief moves
    deterministically; only the receiver's counter is random:
    :math:`\nu = 0 \to (n^+, \Phi^N_0 b)`; :math:`\nu = 1 \to (0, \Phi^N_1 b)` w.p. :math:`\lambda`,
    :math:`(n^+, \Phi^N_1 b)` w.p. :math:`1-\lambda`. Metrics are belief expectations with
    the clipped index (eq. (26) (infinite_horizon_problem_partial_CSI)):
    ``eavesdropper_error`` :math:`\nu\lambda_e \mathrm{tr}\bar P + (1-\nu\lambda_e)\sum_i \pi^{(i)} \mathrm{tr} f^{\min(i+1,N)}(\bar P)`,
    ``information`` :math:`\nu\lambda_e \sum_i \pi^{(i)}\tfrac12(\log\det f^{\min(i+1,N)}(\bar P) - \log\det\bar P)`.
    The boundary weight of a state is 1 if :math:`n = N`, else :math:`\pi^{(N)}`; its
    long-run average is ``boundary_mass``.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP, CounterTail, StateLayout
from secopt.models.beliefs import BeliefSet, belief_set
from secopt.models.extension import EstimationExtension
from secopt.models.known import TWO_ACTIONS, counter_tail
from secopt.plant.channel import Channel
from secopt.plant.covariance import CovarianceChain
from secopt.plant.sequences import InformationSequence, TraceSequence
from secopt.plant.system import System

__all__ = [
    "BeliefSet",
    "belief_set",
    "unknown_model",
    "UnknownParams",
    "MAX_UNKNOWN_STATES",
    "unknown_state_count",
]

#: largest state count built (about 1 GiB of model data)
MAX_UNKNOWN_STATES = 2_500_000


def unknown_state_count(N: int) -> int:
    """``(N + 1) (2^(N+1) - 1)`` states of the unknown-eavesdropper model."""
    return (N + 1) * (2 ** (N + 1) - 1)


@dataclasses.dataclass(frozen=True, eq=False)
class UnknownParams:
    """Parameters of an unknown-eavesdropper model (``MDP.params``)."""

    system: System
    channel: Channel
    N: int
    M: int
    chain: CovarianceChain
    beliefs: BeliefSet


def unknown_model(system: System, channel: Channel, N: int, counter_max: int | None = None) -> MDP:
    """Build the truncated unknown-eavesdropper MDP on ``{0..M} x beliefs``.

    ``N`` truncates the beliefs (``Phi^N``); ``counter_max`` (``M``, default ``N``) bounds
    the receiver's counter ``n``. The finite-horizon DP uses ``M = K``.

    Raises
    ------
    InputError
        ``N`` below 1, or a model larger than :data:`MAX_UNKNOWN_STATES` (the message
        gives the predicted size).

    Examples
    --------
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> unknown_model(s, Channel(0.6, 0.6), N=10).n_states
    22517
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", Channel)
    N = validate.integer(N, "model.truncation", minimum=1)
    M = N if counter_max is None else validate.integer(counter_max, "counter_max", minimum=1)
    system.check_counter(max(N, M), "model.truncation" if M <= N else "model.horizon")
    if N > 40:  # (M + 1)(2^(N+1) - 1) would not even fit an index
        raise InputError(
            f"model.truncation = {N} with eavesdropper = 'unknown' needs 2^{N + 1} beliefs; "
            f"the limit is {MAX_UNKNOWN_STATES:,} states (N <= 16)"
        )
    S = (M + 1) * (2 ** (N + 1) - 1)
    if S > MAX_UNKNOWN_STATES:
        raise InputError(
            f"model.truncation = {N} with eavesdropper = 'unknown' gives ({M}+1)(2^({N}+1)-1) = "
            f"{S:,} states (about {S * 250 / 2**30:.1f} GiB of model data), more than the "
            f"limit {MAX_UNKNOWN_STATES:,}; use N <= 16"
        )
    lam, lam_e = channel.reception, channel.eavesdrop
    bs = belief_set(N, lam_e)
    B = bs.vectors.shape[0]
    chain = system.chain(max(N, M))
    s = np.arange(S)
    n, b = np.divmod(s, B)
    n1 = np.minimum(n + 1, M)
    rows = np.concatenate([2 * s, 2 * s + 1, 2 * s + 1])
    cols = np.concatenate([n1 * B + bs.next[b, 0], bs.next[b, 1], n1 * B + bs.next[b, 1]])
    probs = np.concatenate([np.ones(S), np.full(S, lam), np.full(S, 1 - lam)])
    P = sp.csr_array((probs, (rows, cols)), shape=(2 * S, S))
    P.sum_duplicates()

    idx = np.minimum(np.arange(N + 1) + 1, N)  # clipped f^{i+1}
    tr = chain.trace
    half_gain = 0.5 * np.concatenate([[0.0], np.cumsum(chain.logdet_increment)])
    e_tr = bs.vectors @ tr[idx]  # belief expectation of tr f^{i+1}
    e_info = bs.vectors @ half_gain[idx]
    nu = np.tile([0.0, 1.0], S)
    n1p, bp = np.repeat(n1, 2), np.repeat(b, 2)
    metrics = {
        "estimation_error": nu * lam * tr[0] + (1 - nu * lam) * tr[n1p],
        "eavesdropper_error": nu * lam_e * tr[0] + (1 - nu * lam_e) * e_tr[bp],
        "information": nu * lam_e * e_info[bp],
        "transmission_rate": nu,
    }
    for v in metrics.values():
        v.setflags(write=False)
    boundary = np.where(n == M, 1.0, bs.vectors[b, N])
    trace, info = TraceSequence(system, chain), InformationSequence(system, chain)
    # the eavesdropper's counter lives in the belief: P(n_e = N - 1) = b(N - 1), and it
    # survives a step unless a transmission is overheard (probability 1 - nu lam_e)
    hidden = CounterTail(
        "n_e",
        N,
        bs.vectors[b, N - 1].copy(),
        sp.csr_array(sp.diags_array(1.0 - nu * lam_e) @ P),
        {"eavesdropper_error": (1 - nu * lam_e, trace), "information": (nu * lam_e, info)},
    )
    tails = (counter_tail("n", M, n, P, {"estimation_error": (1 - nu * lam, trace)}), hidden)
    return MDP(
        n_states=S,
        state_of=np.repeat(s, 2),
        action_of=np.tile([0, 1], S),
        P=P,
        metrics=metrics,
        start=0,  # n = 0, empty history (belief e_0)
        boundary=boundary,
        layout=StateLayout(("n", "belief"), (M + 1, B), {"belief": bs.label}),
        actions=TWO_ACTIONS,
        transmitting=(False, True),
        reset_action=np.ones(S, dtype=np.int64),
        family="unknown",
        truncation=N,
        params=UnknownParams(system, channel, N, M, chain, bs),
        tails=tails,
        extensions=(
            EstimationExtension(
                system,
                channel,
                "unknown",
                functools.partial(unknown_model, system, channel),
                exact_horizon=M,
                kkt_method="faer",
            ),
        ),
    )
