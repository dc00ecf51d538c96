r"""Monte Carlo of a schedule on a Markov-modulated link or with power levels.

The link (:class:`~secopt.plant.link.MarkovChannel`, docs/conventions.md, "Markov
channels") has channel states :math:`c` with transition matrix :math:`T`; the sensor
observes :math:`o_k`, the current slot's state (``observed = "current"``) or the previous
one's (``"previous"``). Each run carries :math:`(n, n_e, o)` from :math:`(0, 0, o_0)`, and
at each step

1. the schedule draws the action :math:`\nu` from its action probabilities at
   :math:`(\min(n, N), \min(n_e, N_e), o)` (0 waits, :math:`\ell \ge 1` transmits at
   level :math:`\ell`; beyond the grid the boundary's action is kept, as the exact
   evaluation does, :mod:`secopt.models.tails`);
2. the slot's state :math:`\sigma \sim D(o, \cdot)` is drawn (:math:`D` the slot law:
   :math:`I` for ``"current"``, :math:`T` for ``"previous"``), then
   :math:`\gamma \sim B(\lambda(\ell, \sigma))` and :math:`\gamma_e \sim B(\lambda_e(\ell,
   \sigma))` independently, as the model's outcome kernels
   :math:`D\,\mathrm{diag}(p_{re}(\ell, \cdot))\,E` say;
3. the counters move as on the i.i.d. link (:mod:`secopt.analysis.simulate`), and the
   next observed state is :math:`o' \sim E(\sigma, \cdot)` (:math:`E = T` for
   ``"current"``, :math:`I` for ``"previous"``).

The per-step metrics are those of the i.i.d. simulation plus ``energy`` :math:`p_\nu` on
a link with powers; ``mode = "full"`` simulates the plant and the Kalman filter with the
same reception masks. A threshold schedule "transmit at level :math:`\ell(o)` iff
:math:`n \ge T(o)`" becomes the grid with :math:`N = \max T + 1`, :math:`N_e = 0`.
Runs, blocks, streams and batch-means intervals are those of :mod:`secopt.analysis.simulate`
(one stream per block, so a seed gives the same numbers on any number of workers). The
event-by-event path of :mod:`secopt.analysis.along_time` (few runs of a threshold policy
on the i.i.d. link) does not apply here: the gaps between receptions are not geometric
on a Markov link (each depends on the channel's path), so every run steps.

The unknown eavesdropper
    A schedule solved on the unknown-eavesdropper model (:mod:`secopt.models.unknown`) acts
    on :math:`(\min(n, N), b, o)`, the belief :math:`b` in place of :math:`n_e`. Each run
    tracks its belief index along: after a slot at level :math:`\ell` in state
    :math:`\sigma`, :math:`b \leftarrow \Phi^N_{\lambda_e(\ell, \sigma)}(b)` (the
    model's ``next`` table and symbols), while the true :math:`n_e`, which the schedule
    never sees, moves with the drawn :math:`\gamma_e` and gives the eavesdropper's error.
"""

from __future__ import annotations

import numpy as np

from secopt.analysis.along_time import counter_tables, half_logdet
from secopt.analysis.batch_means import PartialRuns
from secopt.analysis.runs import BlockStreams, PlantRuns, advance, end_batch
from secopt.base import validate
from secopt.base.errors import InputError
from secopt.plant.link import MarkovChannel

__all__ = ["link_action_grid", "simulate_link_blocks", "LINK_METRICS"]


def link_action_grid(link: MarkovChannel, policy, levels=None) -> np.ndarray:
    """The ``(N+1, N_e+1, M, L+1)`` action probabilities of a schedule on ``link``.

    ``policy`` is a threshold (an integer, or one per channel state: transmit at
    ``levels[o]``, default the best reception, iff ``n >= T[o]``), a grid of action
    indices ``0..L`` of shape ``(N+1, N_e+1, M)``, or of action probabilities of shape
    ``(N+1, N_e+1, M, L+1)`` (a solve's policy on the known model's layout; ``M`` may be
    left out for one channel state).

    Examples
    --------
    >>> link = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], [0.95, 0.3], [0.7, 0.1])
    >>> link_action_grid(link, (1, 3))[:, 0, :, 1].tolist()  # P(transmit), n = 0..4 by c
    [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0]]
    """
    M, L = link.n_states, link.n_levels
    if np.ndim(policy) <= 1:
        T = np.atleast_1d(np.asarray(policy))
        if T.size == 1:
            T = np.repeat(T, M)
        if T.size != M or not np.all([float(t).is_integer() and t >= 0 for t in T]):
            raise InputError(
                f"policy must be thresholds (integers >= 0), one or {M} (one per channel "
                f"state), found {policy!r}"
            )
        T = T.astype(np.int64)
        best = link.best_levels("reception")
        lv = best if levels is None else np.broadcast_to(np.asarray(levels, dtype=np.int64), (M,))
        if np.any(lv < 1) or np.any(lv > L):
            raise InputError(f"levels must be in 1..{L}, found {levels!r}")
        n = np.arange(int(T.max()) + 2)
        act = np.where(n[:, None] >= T[None, :], lv[None, :], 0)[:, None, :]
        return np.eye(L + 1)[act]
    grid = np.asarray(policy, dtype=float)
    if M == 1 and grid.ndim in (2, 3) and (grid.ndim == 2 or grid.shape[2] == L + 1):
        grid = grid[:, :, None]  # one channel state: the layout (n, n_e)
    if grid.ndim == 3:
        if grid.shape[2] != M or not np.all(np.isin(grid, np.arange(L + 1))):
            raise InputError(
                f"policy grid must hold action indices 0..{L} over (n, n_e, c) with {M} "
                f"channel state(s), found shape {grid.shape}"
            )
        grid = np.eye(L + 1)[grid.astype(np.int64)]
    if grid.ndim != 4 or grid.shape[2:] != (M, L + 1) or min(grid.shape[:2]) < 1:
        raise InputError(
            f"policy grid must have shape (N+1, N_e+1, {M}) (actions) or (N+1, N_e+1, {M}, "
            f"{L + 1}) (probabilities), found {grid.shape}"
        )
    if np.any(grid < 0) or np.any(np.abs(grid.sum(axis=3) - 1.0) > 1e-9):
        raise InputError("policy grid probabilities must be >= 0 and sum to 1 per state")
    return grid


#: the metrics a link simulation reports (``energy`` only on links with powers)
LINK_METRICS = ("estimation_error", "eavesdropper_error", "information", "transmission_rate")


def _categorical(cdf: np.ndarray, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Draw ``j`` with probability ``cdf[rows, j] - cdf[rows, j-1]`` from uniforms ``u``
    (the last column, 1, is never compared)."""
    return (u[:, None] > cdf[rows, :-1]).sum(axis=1)


def simulate_link_blocks(
    group,
    *,
    system,
    link,
    grid,
    steps,
    runs,
    seed,
    mode,
    batches,
    block_size,
    chunk=None,
    beliefs=None,
):
    """Per-run batch sums of the blocks in ``group`` (module docstring); ``beliefs`` is
    ``(next, symbol)`` for a schedule over ``(n, belief, c)`` (the unknown eavesdropper)."""
    validate.instance(link, "link", MarkovChannel)
    streams = BlockStreams(group, runs, block_size, seed)
    R = streams.runs
    tr, half = counter_tables(system, steps)
    names = LINK_METRICS + (("energy",) if link.has_energy else ())
    rec_p = np.vstack([np.zeros(link.n_states), link.reception])  # (L+1, M), wait: 0
    eav_p = np.vstack([np.zeros(link.n_states), link.eavesdrop])
    power = link.power if link.has_energy else np.zeros(link.n_levels + 1)
    D, E = np.cumsum(link.slot_law, axis=1), np.cumsum(link.next_law, axis=1)
    random_slot = link.observed != "current"
    Nn, Ne = grid.shape[0] - 1, grid.shape[1] - 1
    deterministic = bool(np.all((grid == 0.0) | (grid == 1.0)))
    act = np.argmax(grid, axis=3)
    act_cdf = np.cumsum(grid, axis=3)[..., :-1]
    n = np.zeros(R, dtype=np.int64)
    e = np.zeros(R, dtype=np.int64)
    o = np.full(R, link.initial_index, dtype=np.int64)
    b = np.zeros(R, dtype=np.int64)  # the belief index (e_0), with ``beliefs``
    plant = PlantRuns(system, streams) if mode == "full" else None
    per = steps // batches
    # uniforms per run and step: reception, eavesdropping, then the slot's channel state
    # (drawn from the last one, or the next one after the slot), then a randomised action
    draws = 3 + (not deterministic)
    if chunk is None:
        chunk = max(1, (1 << 21) // (5 * R))
    sums = {m: np.zeros((R, batches)) for m in names}
    acc = {m: np.zeros(R) for m in names}
    k = done = 0
    try:
        while k < per * batches:
            m_ = min(chunk, per * batches - k)
            U = streams.uniforms(m_, draws)
            for i in range(m_):
                cell = (np.minimum(n, Nn), b if beliefs else np.minimum(e, Ne), o)
                if deterministic:
                    nu = act[cell]
                else:
                    nu = (U[i, 3][:, None] > act_cdf[cell]).sum(axis=1)
                slot = _categorical(D, o, U[i, 2]) if random_slot else o
                rec = U[i, 0] < rec_p[nu, slot]
                eav = U[i, 1] < eav_p[nu, slot]
                o = _categorical(E, slot, U[i, 2]) if not random_slot else slot
                if beliefs:
                    b = beliefs[0][b, beliefs[1][nu, slot]]
                acc["information"] += half_logdet(half, e + 1) * eav
                advance(n, e, rec, eav, plant, tr, acc)
                acc["transmission_rate"] += nu > 0
                if "energy" in acc:
                    acc["energy"] += power[nu]
                done = end_batch(acc, sums, k + i, per)
            k += m_
    except KeyboardInterrupt:  # the batches every run completed (batch_means, "Interrupted")
        raise PartialRuns({m: v[:, :done] for m, v in sums.items()}) from None
    return sums
