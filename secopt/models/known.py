r"""Truncated MDP for sends = "estimate", eavesdropper = "known" (Sections III, V-A), on an
i.i.d. link or a Markov-modulated link with power levels (docs/conventions.md, "Markov
channels"; :mod:`secopt.plant.link`).

State before the decision :math:`\nu_k` is the counter pair :math:`(n, n_e)` with
:math:`P_{k-1|k-1} = f^n(\bar P)` and :math:`P_{e,k-1|k-1} = f^{n_e}(\bar P)`, on the
truncated set :math:`S^N \times S^N` of Remark 5.6 (SN_remark), and, on a Markov link with
:math:`M > 1` states, the observed channel state :math:`o`. Write :math:`n^+ = \min(n+1, N)`
(docs/conventions.md, "Truncation": :math:`f^{N+1}` is merged into :math:`f^N`). Then

* :math:`\nu = 0` (wait): :math:`(n, n_e, o) \to (n^+, n_e^+, o')` with probability
  :math:`T_{oo'}`;
* :math:`\nu = \ell \ge 1` (transmit at level :math:`\ell`): to :math:`(0, 0, o')`,
  :math:`(0, n_e^+, o')`, :math:`(n^+, 0, o')`, :math:`(n^+, n_e^+, o')` with the outcome
  kernels :math:`(D\,\mathrm{diag}(p_{re}(\ell,\cdot))\,E)_{oo'}` of
  :meth:`~secopt.plant.link.MarkovChannel.outcome_kernels`; on the i.i.d. link
  (:math:`M = 1`) these are :math:`\lambda\lambda_e`, :math:`\lambda(1-\lambda_e)`,
  :math:`(1-\lambda)\lambda_e`, :math:`(1-\lambda)(1-\lambda_e)`,

as in the Bellman equation, eq. (24) (Bellman_eqn). With the effective probabilities
:math:`\bar\lambda = \bar\lambda(\nu, o)`, :math:`\bar\lambda_e = \bar\lambda_e(\nu, o)`
(:meth:`~secopt.plant.link.MarkovChannel.effective`; :math:`\nu\lambda` and
:math:`\nu\lambda_e` on the i.i.d. link), the per-stage metrics, expectations of the
state after the decision, are (eqs. (7), finite_horizon_problem_full_CSI_alt, and (20),
finite_horizon_problem_full_CSI):

* ``estimation_error``  :math:`\bar\lambda\,\mathrm{tr}\bar P + (1-\bar\lambda)\,\mathrm{tr} f^{n^+}(\bar P)`
* ``eavesdropper_error`` :math:`\bar\lambda_e\,\mathrm{tr}\bar P + (1-\bar\lambda_e)\,\mathrm{tr} f^{n_e^+}(\bar P)`
* ``information``  :math:`\bar\lambda_e\,\tfrac12\,(\log\det f^{n_e^+}(\bar P) - \log\det\bar P)` (nats)
* ``transmission_rate`` :math:`1\{\nu \ge 1\}`; ``energy`` :math:`p_\nu` (links with powers).

State :math:`(n, n_e, o)` has index :math:`(n (N_e+1) + n_e) M + o` (:math:`N_e = N` unless
given; layout ``("n", "n_e")``
for :math:`M = 1`, ``("n", "n_e", "c")`` otherwise); pair ``(L+1) s + ν`` with actions
``("wait", "transmit")`` or ``("wait", "level 1", ..., "level L")``. Both counters carry a
:class:`~secopt.models.tails.CounterTail` for the exact evaluation beyond N
(:mod:`secopt.models.tails`): ``n`` with ``estimation_error`` (weight :math:`1-\bar\lambda` on
:math:`\mathrm{tr} f^{n+1}`), ``n_e`` with ``eavesdropper_error`` (:math:`1-\bar\lambda_e`)
and ``information`` (:math:`\bar\lambda_e` on :math:`\tfrac12(\log\det f^{n_e+1} - \log\det\bar P)`).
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
from secopt.models.extension import EstimationExtension, without_tails
from secopt.models.tails import CounterTail
from secopt.plant.channel import Channel
from secopt.plant.covariance import CovarianceChain
from secopt.plant.link import MarkovChannel
from secopt.plant.sequences import InformationSequence, TraceSequence
from secopt.plant.system import System
from secopt.solvers.average.successive import Coarsening

__all__ = [
    "known_model",
    "coarsen_known",
    "counter_tail",
    "KnownParams",
    "MAX_KNOWN_STATES",
    "TWO_ACTIONS",
]

#: largest state count built (memory guard)
MAX_KNOWN_STATES = 4_000_000
#: largest number of transition entries built (memory guard: 16 bytes each)
MAX_KNOWN_ENTRIES = 60_000_000

#: the paper's actions: nu = 0 waits, nu = 1 transmits
TWO_ACTIONS = ("wait", "transmit")


@dataclasses.dataclass(frozen=True, eq=False)
class KnownParams:
    """Parameters of a known-eavesdropper model (``EstimationExtension.params``).

    ``channel`` is what the model was built from (a :class:`Channel` or a
    :class:`MarkovChannel`); ``link`` is it as a Markov channel (one state for i.i.d.).
    """

    system: System
    channel: Channel | MarkovChannel
    N: int
    chain: CovarianceChain
    link: MarkovChannel


def known_model(
    system: System, channel: Channel | MarkovChannel, N: int, N_e: int | None = None
) -> MDP:
    """Build the truncated known-eavesdropper MDP on ``{0..N} x {0..N_e}`` (x channel states).

    Parameters
    ----------
    system : System
    channel : Channel or MarkovChannel
        An i.i.d. link, or a Markov-modulated one with optional power levels.
    N : int
        Truncation level, ``N >= 1``.
    N_e : int, optional
        Truncation of the eavesdropper's counter (default ``N``); a policy that ignores
        ``n_e`` is evaluated exactly with ``N_e = 1`` (its tail is exact).

    Returns
    -------
    MDP
        ``(N+1)(N_e+1) M`` states, ``L + 1`` actions each (wait, then one per level).

    Examples
    --------
    >>> import numpy as np
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), N=10)
    >>> m.n_states, m.n_pairs
    (121, 242)
    >>> ge = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.2], 0.5, states=["good", "bad"])
    >>> known_model(s, ge, N=10).layout.names
    ('n', 'n_e', 'c')
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", (Channel, MarkovChannel))
    N = validate.integer(N, "model.truncation", minimum=1)
    Ne = N if N_e is None else validate.integer(N_e, "N_e", minimum=1)
    system.check_counter(max(N, Ne), "model.truncation")
    link = MarkovChannel.iid(channel) if isinstance(channel, Channel) else channel
    M, A = link.n_states, link.n_levels + 1
    S = (N + 1) * (Ne + 1) * M
    if S > MAX_KNOWN_STATES:
        raise InputError(
            f"model.truncation = {N} gives {S:,} states, more than the limit {MAX_KNOWN_STATES:,}"
        )
    entries = S * M * (1 + 4 * link.n_levels)
    if entries > MAX_KNOWN_ENTRIES:
        raise InputError(
            f"model.truncation = {N} with {M} channel states and {link.n_levels} level(s) needs "
            f"{entries:,} transition entries (limit {MAX_KNOWN_ENTRIES:,}, about "
            f"{MAX_KNOWN_ENTRIES * 16 / 2**30:.0f} GiB); lower model.truncation"
        )
    chain = system.chain(max(N, Ne))
    s = np.arange(S)
    counters, o = np.divmod(s, M)
    n, ne = np.divmod(counters, Ne + 1)
    n1, ne1 = np.minimum(n + 1, N), np.minimum(ne + 1, Ne)
    # counter part of the next state per outcome (r, e) = (1,1), (1,0), (0,1), (0,0); wait = (0,0)
    nxt = np.stack([np.zeros_like(s), ne1, n1 * (Ne + 1), n1 * (Ne + 1) + ne1]) * M
    rows, cols, probs = [], [], []
    o_next = np.arange(M)
    T = link.transition
    # wait: pair A s, the channel moves by T whatever is observed (D E = T)
    rows.append(np.repeat(A * s, M))
    cols.append((nxt[3][:, None] + o_next).ravel())
    probs.append(T[o].ravel())
    for level in range(1, link.n_levels + 1):
        K = link.outcome_kernels(level)  # (4, M, M)
        for i in range(4):
            rows.append(np.repeat(A * s + level, M))
            cols.append((nxt[i][:, None] + o_next).ravel())
            probs.append(K[i][o].ravel())
    rows, cols, probs = np.concatenate(rows), np.concatenate(cols), np.concatenate(probs)
    keep = probs > 0
    P = sp.csr_array((probs[keep], (rows[keep], cols[keep])), shape=(A * S, S))
    P.sum_duplicates()

    tr, tr0 = chain.trace, chain.trace[0]
    half_gain = 0.5 * np.concatenate([[0.0], np.cumsum(chain.logdet_increment)])  # ½(ld f^k - ld P̄)
    lam = link.effective("reception")[:, o].T.ravel()  # per pair (s, ν)
    lam_e = link.effective("eavesdrop")[:, o].T.ravel()
    n1p, ne1p = np.repeat(n1, A), np.repeat(ne1, A)
    action = np.tile(np.arange(A), S)
    metrics = {
        "estimation_error": lam * tr0 + (1 - lam) * tr[n1p],
        "eavesdropper_error": lam_e * tr0 + (1 - lam_e) * tr[ne1p],
        "information": lam_e * half_gain[ne1p],
        "transmission_rate": (action > 0).astype(float),
    }
    if link.has_energy:
        metrics["energy"] = link.power[action]
    for v in metrics.values():
        v.setflags(write=False)
    trace, info = TraceSequence(system, chain), InformationSequence(system, chain)
    tails = (
        counter_tail("n", N, n, P, {"estimation_error": (1 - lam, trace)}),
        counter_tail(
            "n_e",
            Ne,
            ne,
            P,
            {"eavesdropper_error": (1 - lam_e, trace), "information": (lam_e, info)},
        ),
    )
    if M == 1:
        layout = StateLayout(("n", "n_e"), (N + 1, Ne + 1))
    else:
        names = link.states
        layout = StateLayout(
            ("n", "n_e", "c"), (N + 1, Ne + 1, M), {"c": lambda v, names=names: names[v]}
        )
    # a transmitting action with the largest reception probability resets the counters
    best = link.best_levels("reception")
    return MDP(
        n_states=S,
        state_of=np.repeat(s, A),
        action_of=action,
        P=P,
        metrics=metrics,
        start=link.initial_index,
        layout=layout,
        actions=link.action_names,
        extensions=(
            EstimationExtension(
                system,
                channel,
                "known",
                functools.partial(known_model, system, channel),
                exact_horizon=N,
                coarsen=functools.partial(coarsen_known, system, channel, N, Ne),
                truncation=N,
                boundary=((n == N) | (ne == Ne)).astype(float),
                transmitting=(False,) + (True,) * link.n_levels,
                reset_action=best[o].astype(np.int64),
                params=KnownParams(system, channel, N, chain, link),
                tails=tails,
            ),
        ),
    )


#: the first coarse truncation is this many times the counters' decay length (below),
#: plus COARSE_MARGIN: the optimal policy waits before it transmits, which shifts the mass
COARSE_FACTOR = 1.25
COARSE_MARGIN = 2
#: each further coarse truncation is this many times the previous one
COARSE_GROWTH = 1.5


def coarsen_known(
    system: System,
    channel: Channel | MarkovChannel,
    N: int,
    N_e: int,
    level: int,
    mass_tol: float,
    previous: tuple[Coarsening, np.ndarray] | None = None,
) -> Coarsening | None:
    r"""The known-eavesdropper model at a smaller truncation, for the LP by successive
    truncations (:mod:`secopt.solvers.average.successive`); ``None`` when it would not have at
    most half the states of the full one.

    A counter survives a transmission at the best level with the failure kernels'
    spectral radius :math:`\rho` (:meth:`~secopt.plant.link.MarkovChannel.failure_radius`:
    :math:`1-\lambda` for :math:`n` and :math:`1-\lambda_e` for :math:`n_e` on the i.i.d.
    link), so even always transmitting leaves mass :math:`\rho^k` beyond :math:`k`; the
    counter's decay length is the :math:`k` at which that reaches ``mass_tol``,
    :math:`k = \log(\text{mass\_tol})/\log\rho`. Level ``l`` truncates each counter at
    :math:`\lceil 1.25\,k\rceil + 2` times :math:`1.5^l` (waiting only slows the decay;
    the successive solve grows the truncation when the mass says so), or keeps its full
    range where that is not smaller; the coarse model must have at most half the states.
    A state is represented exactly where no counter is clipped (:math:`n < N_c` unless
    :math:`N_c = N`, likewise :math:`n_e`).

    After a coarse model whose law ``previous = (coarsening, law)`` put mass on its
    lumped states, each counter is sized from that law instead: where its tail
    :math:`t(k) = P(\text{counter} \ge k)` exceeds ``mass_tol / 2`` at the coarse
    boundary :math:`N_c`, the decay per step :math:`\hat\rho = (t(N_c) / t(N_c/2))^{2/N_c}`
    gives the length still missing, :math:`\log(\text{mass\_tol} / (2 t(N_c))) / \log\hat\rho`,
    and the counter grows by 1.25 times it plus 2, at least by the factor 1.5.

    Examples
    --------
    >>> import numpy as np
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> c = coarsen_known(s, Channel(0.6, 0.5), 200, 200, 0, 1e-9)
    >>> c.model.layout.shape    # n: 1.25 log(1e-9)/log(0.4) + 2 -> 31; n_e: ... log(0.5) -> 40
    (32, 41)
    """
    if previous is None:
        sizes = []
        for which, full in (("reception", N), ("eavesdrop", N_e)):
            rho = (  # the i.i.d. link's kernel is 1 - lambda (no link built for it)
                1.0 - getattr(channel, which)
                if isinstance(channel, Channel)
                else channel.failure_radius(which)[0]
            )
            size = full
            if 0.0 < rho < 1.0:
                decay = math.log(mass_tol) / math.log(rho)
                first = math.ceil(COARSE_FACTOR * decay) + COARSE_MARGIN
                size = min(full, math.ceil(first * COARSE_GROWTH**level))
            sizes.append(size)
        Nc, Nec = sizes
    else:
        Nc, Nec = (
            _grown(previous, name, full, mass_tol) for name, full in (("n", N), ("n_e", N_e))
        )
    if 2 * (Nc + 1) * (Nec + 1) > (N + 1) * (N_e + 1):
        return None
    coarse = known_model(system, channel, Nc, Nec)
    full = StateLayout(coarse.layout.names, (N + 1, N_e + 1) + coarse.layout.shape[2:])
    to_coarse = coarse.layout.clipped(full)
    n, ne = full.coordinate("n"), full.coordinate("n_e")
    exact = ((n < Nc) | (Nc == N)) & ((ne < Nec) | (Nec == N_e))
    return Coarsening(without_tails(coarse), to_coarse, exact)


def _grown(previous: tuple[Coarsening, np.ndarray], name: str, full: int, mass_tol: float) -> int:
    """The next coarse range of counter ``name`` from the last coarse law (coarsen_known)."""
    coarse, law = previous
    layout = coarse.model.layout
    size = layout.shape[layout.names.index(name)] - 1
    tail = np.cumsum(np.bincount(layout.coordinate(name), weights=law)[::-1])[::-1]
    if size >= full or tail[size] <= mass_tol / 2:
        return size
    half = size // 2
    rate = (tail[size] / tail[half]) ** (1.0 / (size - half)) if tail[half] > 0 else 1.0
    grow = math.ceil(COARSE_GROWTH * size)
    if 0.0 < rate < 1.0:
        missing = math.log(mass_tol / (2 * tail[size])) / math.log(rate)
        grow = max(grow, size + math.ceil(COARSE_FACTOR * missing) + COARSE_MARGIN)
    return min(full, grow)


def counter_tail(
    name: str, N: int, counter: np.ndarray, P: sp.csr_array, costs: dict
) -> CounterTail:
    """The tail of a counter held as a state coordinate (clipped at ``N``): it enters the
    boundary from ``counter = N - 1`` and survives on the moves that land at ``counter = N``."""
    at_boundary = counter == N
    survive = sp.csr_array(P @ sp.diags_array(at_boundary.astype(float)))
    exits = P @ (~at_boundary).astype(float)  # the resets, summed (tails, "Rare resets")
    return CounterTail(name, N, (counter == N - 1).astype(float), survive, costs, exits)
