r"""Truncated belief MDP for sends = "estimate", eavesdropper = "unknown" (Sections IV, V-B),
on an i.i.d. link or a Markov-modulated link with power levels (:mod:`secopt.plant.link`).

The scheduler does not see :math:`\gamma_{e,k}`; it tracks the belief
:math:`\pi_e \in \mathbb R^{N+1}` of the eavesdropper's covariance index. A slot in which the
eavesdropper overhears with probability :math:`q` (:math:`q = 0` when waiting) updates it by
the truncated map :math:`\Phi^N_q` of Remark 4.1 (belief_discret_remark),

.. math:: \Phi^N_q(\pi) = q\, e_0 + (1-q)\,[0, \pi^{(0)}, \dots, \pi^{(N-2)}, \pi^{(N-1)} + \pi^{(N)}],

starting from :math:`\pi_e = e_0`; the last component is :math:`P(P_e \ge f^N(\bar P))`. On
the paper's i.i.d. link, :math:`q = \nu\lambda_e` (eq. (belief_recursion)).

Markov links and power levels
    The eavesdropper's link state is part of the channel state :math:`c` (a separate
    eavesdropper chain is :meth:`~secopt.plant.link.MarkovChannel.product`'s second
    factor), which the sensor observes as ``observed`` says: :math:`c_k` before deciding
    (``"current"``) or only :math:`c_{k-1}` (``"previous"``); it never sees
    :math:`\gamma_{e,k}`. The joint belief over :math:`(n_e, c_k)` given the history, at
    the decision with observed state :math:`o`, factorises as :math:`\pi_e \otimes D_{o\cdot}`
    (:math:`D` the slot law of :mod:`secopt.plant.link`): the past eavesdropping events
    depend on past channel states only, all of them observed by now, and :math:`c_k`
    depends on the past through :math:`o` alone. After a slot at level :math:`\ell` in
    channel state :math:`c` the belief is :math:`\Phi^N_{q}(\pi_e)` with
    :math:`q = \lambda_e(\ell, c)`, and :math:`c` is known by the next decision (it is
    :math:`o` then with ``"current"``'s next observation or ``"previous"``'s). The
    receiver's outcome tells nothing of the eavesdropper's (independent given :math:`c`).
    So the state is :math:`(n, \pi_e, o)` and the belief recursion generalises eq.
    (belief_recursion) with the joint chain's eavesdrop probabilities
    :math:`\lambda_e(\ell, c)` in place of :math:`\nu\lambda_e`.

Reachable beliefs
    Write the *alphabet* :math:`q_0 = 0, q_1, \dots, q_{Q-1}`: no transmission, then the
    distinct eavesdrop probabilities of a transmission (over levels and channel states;
    :math:`(0, \lambda_e)` on the i.i.d. link). A belief is fixed by the history of
    symbols: for a history of length :math:`L < N` by all its :math:`L` symbols (the
    initial mass sits at index :math:`L`), and for :math:`L \ge N` by the last :math:`N`
    only (:math:`\Phi^N` applied :math:`N` times sends any belief's old mass to index
    :math:`N`). So there are :math:`\sum_{L \le N} Q^L = (Q^{N+1}-1)/(Q-1)` of them,
    :math:`2^{N+1} - 1` on the i.i.d. link as the paper counts. They are enumerated by
    history (oldest symbol first), with no floating-point deduplication.

MDP
    State :math:`(n, b, o)` with index :math:`(n B + b) M + o` (:math:`B` beliefs,
    :math:`M` channel states; layout ``("n", "belief")`` on the i.i.d. link,
    ``("n", "belief", "c")`` otherwise; a belief renders as its index and history). Action
    :math:`\ell` moves to :math:`(n', \Phi^N_{q(\ell,c)} b, o')` with probability
    :math:`D_{oc}\, p_r(\ell, c)\, E_{co'}`, :math:`n' = 0` on a reception
    (:math:`p_1 = \lambda(\ell,c)`) and :math:`n^+` otherwise (:math:`p_0 = 1 - \lambda`).
    With the effective probabilities :math:`\bar\lambda(\ell,o)`,
    :math:`\bar\lambda_e(\ell,o)` (:meth:`~secopt.plant.link.MarkovChannel.effective`),
    the metrics are belief expectations with the clipped index (eq. (26)
    (infinite_horizon_problem_partial_CSI)):
    ``estimation_error`` :math:`\bar\lambda\,\mathrm{tr}\bar P + (1-\bar\lambda)\,\mathrm{tr} f^{n^+}(\bar P)`,
    ``eavesdropper_error`` :math:`\bar\lambda_e \mathrm{tr}\bar P + (1-\bar\lambda_e)\sum_i \pi^{(i)} \mathrm{tr} f^{\min(i+1,N)}(\bar P)`,
    ``information`` :math:`\bar\lambda_e \sum_i \pi^{(i)}\tfrac12(\log\det f^{\min(i+1,N)}(\bar P) - \log\det\bar P)`,
    ``transmission_rate``, and ``energy`` on links with powers. The boundary weight of a
    state is 1 if :math:`n = N`, else :math:`\pi^{(N)}`; its long-run average is
    ``boundary_mass``. The eavesdropper's counter is hidden, so its
    :class:`~secopt.models.tails.CounterTail` enters with the belief's mass at :math:`N-1`
    and survives on the transitions in which the eavesdropper misses (each weighted by
    :math:`1 - \lambda_e(\ell, c)`).

Size
    :math:`(N+1)\,B\,M` states and up to :math:`2 M` transitions per state-action pair;
    the builder refuses, with the predicted size, beyond :data:`MAX_UNKNOWN_STATES` states
    or :data:`MAX_UNKNOWN_ENTRIES` transitions.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP, StateLayout
from secopt.models.beliefs import BeliefSet, belief_set, eavesdrop_alphabet
from secopt.models.extension import EstimationExtension, estimation, without_tails
from secopt.models.known import counter_tail
from secopt.models.tails import CounterTail
from secopt.plant.channel import Channel
from secopt.plant.covariance import CovarianceChain
from secopt.plant.link import MarkovChannel
from secopt.plant.sequences import InformationSequence, TraceSequence
from secopt.plant.system import System
from secopt.solvers.average.successive import Coarsening

__all__ = [
    "BeliefSet",
    "belief_set",
    "eavesdrop_alphabet",
    "unknown_model",
    "UnknownParams",
    "MAX_UNKNOWN_STATES",
    "MAX_UNKNOWN_ENTRIES",
    "unknown_state_count",
    "unknown_state_formula",
    "coarsen_unknown",
    "COARSE_BELIEF_RATIO",
]

#: largest state count built (about 1 GiB of model data)
MAX_UNKNOWN_STATES = 2_500_000
#: largest number of transition entries built (memory guard: 16 bytes each, twice)
MAX_UNKNOWN_ENTRIES = 30_000_000


def _belief_count(N: int, Q: int) -> int:
    return N + 1 if Q == 1 else (Q ** (N + 1) - 1) // (Q - 1)


def unknown_state_count(
    N: int, channel: Channel | MarkovChannel | None = None, counter_max: int | None = None
) -> int:
    """``(M + 1) B C`` states: receiver's counter range ``M`` (default ``N``), ``B`` beliefs
    (module docstring, "Reachable beliefs"; ``2^(N+1) - 1`` on the i.i.d. link, the default)
    and ``C`` channel states.

    Examples
    --------
    >>> unknown_state_count(10)
    22517
    """
    Q, C = 2, 1
    if channel is not None:
        Q = len(eavesdrop_alphabet(channel)[0])
        C = getattr(channel, "n_states", 1)
    return ((N if counter_max is None else counter_max) + 1) * _belief_count(N, Q) * C


def unknown_state_formula(
    N: int, channel: Channel | MarkovChannel | None = None, counter_max: int | None = None
) -> str:
    """:func:`unknown_state_count` written out, for messages: ``"(10+1)(2^(10+1)-1)"``,
    ``"(4+1)((3^(4+1)-1)/2)(2 channel states)"``."""
    Q, C = 2, 1
    if channel is not None:
        Q = len(eavesdrop_alphabet(channel)[0])
        C = getattr(channel, "n_states", 1)
    beliefs = f"2^({N}+1)-1" if Q == 2 else f"({Q}^({N}+1)-1)/{Q - 1}"
    M = N if counter_max is None else counter_max
    return f"({M}+1)({beliefs})" + (f"({C} channel states)" if C > 1 else "")


@dataclasses.dataclass(frozen=True, eq=False)
class UnknownParams:
    """Parameters of an unknown-eavesdropper model (``EstimationExtension.params``): ``channel`` as given,
    ``link`` it as a Markov channel (one state for i.i.d.), ``M`` the counter range."""

    system: System
    channel: Channel | MarkovChannel
    N: int
    M: int
    chain: CovarianceChain
    beliefs: BeliefSet
    link: MarkovChannel


def unknown_model(
    system: System, channel: Channel | MarkovChannel, N: int, counter_max: int | None = None
) -> MDP:
    """Build the truncated unknown-eavesdropper MDP on ``{0..M} x beliefs`` (x channel states).

    Parameters
    ----------
    system : System
    channel : Channel or MarkovChannel
        An i.i.d. link, or a Markov-modulated one with optional power levels.
    N : int
        Truncation of the beliefs (``Phi^N``).
    counter_max : int, optional
        ``M``, the range of the receiver's counter ``n`` (default ``N``); the
        finite-horizon DP uses ``M = K``.

    Raises
    ------
    InputError
        ``N`` below 1, or a model larger than :data:`MAX_UNKNOWN_STATES` states or
        :data:`MAX_UNKNOWN_ENTRIES` transitions (the message gives the predicted size).

    Examples
    --------
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> unknown_model(s, Channel(0.6, 0.6), N=10).n_states
    22517
    >>> ge = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.2], [0.5, 0.1])
    >>> unknown_model(s, ge, N=4).layout.shape    # (3^5 - 1)/2 beliefs, 2 channel states
    (5, 121, 2)
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", (Channel, MarkovChannel))
    N = validate.integer(N, "model.truncation", minimum=1)
    M = N if counter_max is None else validate.integer(counter_max, "counter_max", minimum=1)
    system.check_counter(max(N, M), "model.truncation" if M <= N else "model.horizon")
    link = MarkovChannel.iid(channel) if isinstance(channel, Channel) else channel
    alphabet, symbol = eavesdrop_alphabet(link)
    Q, C, A = alphabet.size, link.n_states, link.n_levels + 1
    S = unknown_state_count(N, link, M)  # Python integers: exact however large
    if S > MAX_UNKNOWN_STATES:
        raise InputError(
            f"model.truncation = {N} with eavesdropper = 'unknown' gives "
            f"{unknown_state_formula(N, link, M)} = {S:,} states (about {S * 250 / 2**30:.1f} GiB of model data), more than "
            f"the limit {MAX_UNKNOWN_STATES:,}; lower model.truncation"
            + (
                f" (the beliefs grow as {Q}^N: {Q - 1} distinct eavesdrop probabilities of a "
                "transmission; fewer distinct values give fewer beliefs)"
                if Q > 2
                else ""
            )
        )
    D, E = link.slot_law, link.next_law
    entries = (
        S
        * (1 + 2 * link.n_levels)
        * int((D > 0).sum(axis=1).max())
        * int((E > 0).sum(axis=1).max())
    )
    if entries > MAX_UNKNOWN_ENTRIES:
        raise InputError(
            f"model.truncation = {N} with eavesdropper = 'unknown', {C} channel states and "
            f"{link.n_levels} level(s) needs {entries:,} transition entries (limit "
            f"{MAX_UNKNOWN_ENTRIES:,}); lower model.truncation"
        )
    bs = belief_set(N, alphabet)
    B = bs.vectors.shape[0]
    chain = system.chain(max(N, M))
    s = np.arange(S)
    nb, o = np.divmod(s, C)
    n, b = np.divmod(nb, B)
    n1 = np.minimum(n + 1, M)
    rows, cols, probs, miss, hear = [], [], [], [], []
    for action in range(A):
        lam = np.zeros(C) if action == 0 else link.reception[action - 1]
        for c in range(C):
            q = alphabet[symbol[action, c]]
            b1 = bs.next[b, symbol[action, c]]
            for received, p_r in ((True, lam[c]), (False, 1.0 - lam[c])):
                n_next = 0 if received else n1
                for o1 in range(C):
                    p = D[o, c] * p_r * E[c, o1]
                    rows.append(A * s + action)
                    cols.append((n_next * B + b1) * C + o1)
                    probs.append(p)
                    miss.append(p * (1.0 - q))
                    hear.append(p * q)
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    probs, miss, hear = np.concatenate(probs), np.concatenate(miss), np.concatenate(hear)
    keep = probs > 0
    P = sp.csr_array((probs[keep], (rows[keep], cols[keep])), shape=(A * S, S))
    P.sum_duplicates()
    keep = miss > 0
    P_miss = sp.csr_array((miss[keep], (rows[keep], cols[keep])), shape=(A * S, S))
    P_miss.sum_duplicates()
    # the eavesdropper hears: its counter resets (summed, not 1 - P_miss's rows)
    heard = np.bincount(rows, weights=hear, minlength=A * S)

    idx = np.minimum(np.arange(N + 1) + 1, N)  # clipped f^{i+1}
    tr = chain.trace
    half_gain = 0.5 * np.concatenate([[0.0], np.cumsum(chain.logdet_increment)])
    e_tr = bs.vectors @ tr[idx]  # belief expectation of tr f^{i+1}
    e_info = bs.vectors @ half_gain[idx]
    lam_r = link.effective("reception")[:, o].T.ravel()  # per pair (s, action)
    lam_e = link.effective("eavesdrop")[:, o].T.ravel()
    action = np.tile(np.arange(A), S)
    n1p, bp = np.repeat(n1, A), np.repeat(b, A)
    metrics = {
        "estimation_error": lam_r * tr[0] + (1 - lam_r) * tr[n1p],
        "eavesdropper_error": lam_e * tr[0] + (1 - lam_e) * e_tr[bp],
        "information": lam_e * e_info[bp],
        "transmission_rate": (action > 0).astype(float),
    }
    if link.has_energy:
        metrics["energy"] = link.power[action]
    for v in metrics.values():
        v.setflags(write=False)
    boundary = np.where(n == M, 1.0, bs.vectors[b, N])
    trace, info = TraceSequence(system, chain), InformationSequence(system, chain)
    # the eavesdropper's counter lives in the belief: P(n_e = N - 1) = b(N - 1), and it
    # survives a step on the transitions in which the eavesdropper misses
    hidden = CounterTail(
        "n_e",
        N,
        bs.vectors[b, N - 1].copy(),
        P_miss,
        {"eavesdropper_error": (1 - lam_e, trace), "information": (lam_e, info)},
        heard,
    )
    tails = (counter_tail("n", M, n, P, {"estimation_error": (1 - lam_r, trace)}), hidden)
    if C == 1:
        layout = StateLayout(("n", "belief"), (M + 1, B), {"belief": bs.label})
    else:
        names = link.states
        layout = StateLayout(
            ("n", "belief", "c"),
            (M + 1, B, C),
            {"belief": bs.label, "c": lambda v, names=names: names[v]},
        )
    return MDP(
        n_states=S,
        state_of=np.repeat(s, A),
        action_of=action,
        P=P,
        metrics=metrics,
        start=link.initial_index,  # n = 0, empty history (belief e_0)
        layout=layout,
        actions=link.action_names,
        extensions=(
            EstimationExtension(
                system,
                channel,
                "unknown",
                functools.partial(unknown_model, system, channel),
                exact_horizon=M,
                kkt_method="faer",
                lu_ordering="rcm",
                coarsen=functools.partial(coarsen_unknown, system, channel, N, M),
                truncation=N,
                boundary=boundary,
                transmitting=(False,) + (True,) * link.n_levels,
                reset_action=link.best_levels("reception")[o].astype(np.int64),
                params=UnknownParams(system, channel, N, M, chain, bs, link),
                tails=tails,
            ),
        ),
    )


#: the aggregated belief model has at most this fraction of the full model's beliefs
COARSE_BELIEF_RATIO = 1 / 8


def coarsen_unknown(
    system: System,
    channel: Channel | MarkovChannel,
    N: int,
    M: int,
    level: int,
    mass_tol: float,
    previous: tuple[Coarsening, np.ndarray] | None = None,
) -> Coarsening | None:
    r"""The belief model over a shorter symbol window, for the LP by successive truncations
    (:mod:`secopt.solvers.average.successive`, "Aggregations"); ``None`` beyond level 0 or when
    the window would be shorter than 2.

    The truncation :math:`N_c` is the largest with at most :data:`COARSE_BELIEF_RATIO`
    of the beliefs (:math:`N - 3` on the i.i.d. link, :math:`N - 2` with three symbols);
    the receiver's counter keeps its range ``M``. A state :math:`(n, b, o)` stands for
    :math:`(n, w(b), o)`, :math:`w` the belief of the last :math:`N_c` symbols
    (:meth:`~secopt.models.beliefs.BeliefSet.window_in`), which commutes with the belief
    updates: the dynamics lump exactly, and the costs differ by the belief's mass at
    :math:`n_e \ge N_c` (``exact``: histories shorter than :math:`N_c`). One level only:
    where the coarse policy is rejected, the objective weighs the beliefs' tails (an
    eavesdropper's error rewarded, a Markov link at a short window), and a window one
    or two symbols longer was rejected as well in every case measured.

    Examples
    --------
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> c = coarsen_unknown(s, Channel(0.6, 0.6), 12, 12, 0, 1e-9)
    >>> estimation(c.model).truncation, c.model.layout.shape, c.aggregated
    (9, (13, 1023), True)
    """
    link = MarkovChannel.iid(channel) if isinstance(channel, Channel) else channel
    Q = eavesdrop_alphabet(link)[0].size
    Nc = N - max(1, math.ceil(math.log(1 / COARSE_BELIEF_RATIO) / math.log(Q) - 1e-12))
    if level > 0 or Nc < 2:
        return None
    coarse = unknown_model(system, channel, Nc, counter_max=M)
    full_set = belief_set(N, estimation(coarse).params.beliefs.alphabet)
    shape = coarse.layout.shape
    full = StateLayout(coarse.layout.names, (M + 1, full_set.length.size) + shape[2:])
    window = full_set.window_in(estimation(coarse).params.beliefs)
    b = full.coordinate("belief")
    coords = [window[b] if name == "belief" else full.coordinate(name) for name in full.names]
    to_coarse = np.ravel_multi_index(coords, shape)
    return Coarsening(without_tails(coarse), to_coarse, full_set.length[b] < Nc, aggregated=True)
