r"""Truncated MDP for sends = "estimate", eavesdropper = "known" (Sections III, V-A).

State before the decision :math:`\nu_k` is the counter pair :math:`(n, n_e)` with
:math:`P_{k-1|k-1} = f^n(\bar P)` and :math:`P_{e,k-1|k-1} = f^{n_e}(\bar P)`, on the
truncated set :math:`S^N \times S^N` of Remark 5.6 (SN_remark). Write
:math:`n^+ = \min(n+1, N)` (docs/conventions.md, "Truncation": :math:`f^{N+1}` is merged into :math:`f^N`). Then

* :math:`\nu = 0`: :math:`(n, n_e) \to (n^+, n_e^+)` with probability 1;
* :math:`\nu = 1`: to :math:`(0, 0)` w.p. :math:`\lambda\lambda_e`, to :math:`(0, n_e^+)` w.p.
  :math:`\lambda(1-\lambda_e)`, to :math:`(n^+, 0)` w.p. :math:`(1-\lambda)\lambda_e` and to
  :math:`(n^+, n_e^+)` w.p. :math:`(1-\lambda)(1-\lambda_e)`,

as in the Bellman equation, eq. (24) (Bellman_eqn). The per-stage metrics, expectations of
the state after the decision, are (eqs. (7), finite_horizon_problem_full_CSI_alt, and
(20), finite_horizon_problem_full_CSI):

* ``estimation_error``  :math:`\nu\lambda\,\mathrm{tr}\bar P + (1-\nu\lambda)\,\mathrm{tr} f^{n^+}(\bar P)`
* ``eavesdropper_error`` :math:`\nu\lambda_e\,\mathrm{tr}\bar P + (1-\nu\lambda_e)\,\mathrm{tr} f^{n_e^+}(\bar P)`
* ``information``  :math:`\nu\lambda_e\,\tfrac12\,(\log\det f^{n_e^+}(\bar P) - \log\det\bar P)` (nats)
* ``transmission_rate`` :math:`\nu`.

State :math:`(n, n_e)` has index :math:`n (N+1) + n_e` (layout ``("n", "n_e")``); pair
``2 s + ν`` with actions ``("wait", "transmit")``. Both counters carry a
:class:`~secopt.mdp.core.CounterTail` for the exact evaluation beyond N
(:mod:`secopt.mdp.tails`): ``n`` with ``estimation_error`` (weight :math:`1-\nu\lambda` on
:math:`\mathrm{tr} f^{n+1}`), ``n_e`` with ``eavesdropper_error`` (:math:`1-\nu\lambda_e`) and
``information`` (:math:`\nu\lambda_e` on :math:`\tfrac12(\log\det f^{n_e+1} - \log\det\bar P)`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.mdp.core import MDP, CounterTail, StateLayout
from secopt.plant.channel import Channel
from secopt.plant.sequences import InformationSequence, TraceSequence
from secopt.plant.system import CovarianceChain, System

__all__ = ["known_model", "counter_tail", "KnownParams", "MAX_KNOWN_STATES", "TWO_ACTIONS"]

#: largest state count built (memory guard)
MAX_KNOWN_STATES = 4_000_000

#: the paper's actions: nu = 0 waits, nu = 1 transmits
TWO_ACTIONS = ("wait", "transmit")


@dataclasses.dataclass(frozen=True, eq=False)
class KnownParams:
    """Parameters of a known-eavesdropper model (``MDP.params``)."""

    system: System
    channel: Channel
    N: int
    chain: CovarianceChain


def known_model(system: System, channel: Channel, N: int) -> MDP:
    """Build the truncated known-eavesdropper MDP on ``{0..N}^2``.

    Parameters
    ----------
    system : System
    channel : Channel
    N : int
        Truncation level, ``N >= 1``.

    Returns
    -------
    MDP
        ``(N+1)^2`` states, two actions each (``ν = 0`` wait, ``ν = 1`` transmit).

    Examples
    --------
    >>> import numpy as np
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), N=10)
    >>> m.n_states, m.n_pairs
    (121, 242)
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", Channel)
    N = validate.integer(N, "model.truncation", minimum=1)
    S = (N + 1) ** 2
    if S > MAX_KNOWN_STATES:
        raise InputError(
            f"model.truncation = {N} gives {S} states, more than the limit {MAX_KNOWN_STATES}"
        )
    lam, lam_e = channel.reception, channel.eavesdrop
    chain = system.chain(N)
    s = np.arange(S)
    n, ne = np.divmod(s, N + 1)
    n1 = np.minimum(n + 1, N)
    ne1 = np.minimum(ne + 1, N)
    up = n1 * (N + 1) + ne1

    # pair 2s: wait; pair 2s+1: transmit (four outcomes)
    rows = np.concatenate([2 * s, np.repeat(2 * s + 1, 4)])
    cols = np.concatenate([up, np.column_stack([np.zeros_like(s), ne1, n1 * (N + 1), up]).ravel()])
    probs = np.concatenate(
        [
            np.ones(S),
            np.tile(
                [lam * lam_e, lam * (1 - lam_e), (1 - lam) * lam_e, (1 - lam) * (1 - lam_e)], S
            ),
        ]
    )
    P = sp.csr_array((probs, (rows, cols)), shape=(2 * S, S))
    P.sum_duplicates()

    tr, tr0 = chain.trace, chain.trace[0]
    half_gain = 0.5 * np.concatenate([[0.0], np.cumsum(chain.logdet_increment)])  # ½(ld f^k - ld P̄)
    nu = np.tile([0.0, 1.0], S)
    n1p, ne1p = np.repeat(n1, 2), np.repeat(ne1, 2)
    metrics = {
        "estimation_error": nu * lam * tr0 + (1 - nu * lam) * tr[n1p],
        "eavesdropper_error": nu * lam_e * tr0 + (1 - nu * lam_e) * tr[ne1p],
        "information": nu * lam_e * half_gain[ne1p],
        "transmission_rate": nu,
    }
    for v in metrics.values():
        v.setflags(write=False)
    trace, info = TraceSequence(system, chain), InformationSequence(system, chain)
    tails = (
        counter_tail("n", N, n, P, {"estimation_error": (1 - nu * lam, trace)}),
        counter_tail(
            "n_e",
            N,
            ne,
            P,
            {"eavesdropper_error": (1 - nu * lam_e, trace), "information": (nu * lam_e, info)},
        ),
    )
    return MDP(
        n_states=S,
        state_of=np.repeat(s, 2),
        action_of=np.tile([0, 1], S),
        P=P,
        metrics=metrics,
        start=0,
        boundary=((n == N) | (ne == N)).astype(float),
        layout=StateLayout(("n", "n_e"), (N + 1, N + 1)),
        actions=TWO_ACTIONS,
        transmitting=(False, True),
        reset_action=np.ones(S, dtype=np.int64),
        family="known",
        truncation=N,
        params=KnownParams(system, channel, N, chain),
        tails=tails,
    )


def counter_tail(
    name: str, N: int, counter: np.ndarray, P: sp.csr_array, costs: dict
) -> CounterTail:
    """The tail of a counter held as a state coordinate (clipped at ``N``): it enters the
    boundary from ``counter = N - 1`` and survives on the moves that land at ``counter = N``."""
    at_boundary = sp.diags_array((counter == N).astype(float))
    return CounterTail(
        name, N, (counter == N - 1).astype(float), sp.csr_array(P @ at_boundary), costs
    )
