r"""Transmission of measurements (Section VI): the covariance-word model, both patterns.

The remote estimator and the eavesdropper run Kalman filters on the received
measurements, so the state before decision :math:`k` is the pair of prior covariances
:math:`(P_{k|k-1}, P_{e,k|k-1})`, starting from :math:`\bar P^+`, with
:math:`P_{k+1|k} = g(P_{k|k-1})` on reception and :math:`f(P_{k|k-1})` otherwise (eq. (27),
remote_estimator_eqns_tx_meas). After :math:`L` steps each covariance is a composition
:math:`\mathcal F_L^i(\bar P^+)`, indexed as in the paper by the binary digits of :math:`i`
(bit :math:`t` is the :math:`t`-th map applied; :math:`g \to 0`, :math:`f \to 1`).

Metrics per stage (docs/conventions.md, measurement case):

* ``estimation_error`` :math:`\nu\lambda\,\mathrm{tr}\,g(P) + (1-\nu\lambda)\,\mathrm{tr}\,f(P)`,
* ``eavesdropper_error`` likewise with :math:`\lambda_e` and :math:`P_e`,
* ``information`` :math:`\nu\lambda_e\,\tfrac12[\log\det P_e - \log\det(P_e - P_e C^T (C P_e C^T + R)^{-1} C P_e)]`,
* ``transmission_rate`` :math:`\nu`.

Known pattern (eq. (28), finite_horizon_problem_full_CSI_tx_meas)
    DP over all word pairs :math:`(i, j)` of length :math:`k-1` (every pair is
    reachable), vectorised as :math:`2^{k-1} \times 2^{k-1}` arrays; the costs are an outer
    sum of a receiver part and an eavesdropper part.

Unknown pattern (eq. (29), finite_horizon_problem_partial_CSI_tx_meas)
    The state is the receiver's word and the decision history :math:`h`. The belief
    :math:`\Phi_k` over the eavesdropper's words is the product over past steps: bit f
    surely where :math:`\nu = 0`, and g with probability :math:`\lambda_e` where :math:`\nu = 1`.

Markov links and power levels
    On a :class:`~secopt.plant.link.MarkovChannel` the state also holds the observed
    channel state :math:`o`, and action :math:`\ell` (0 waits, :math:`\ell \ge 1` transmits
    at level :math:`\ell`) moves the words and the channel with the outcome kernels
    :math:`(D\,\mathrm{diag}(p_{re}(\ell,\cdot))\,E)_{oo'}` of the estimate case
    (:mod:`secopt.models.known`). The metrics are those above with the effective
    probabilities :math:`\bar\lambda(\ell, o)`, :math:`\bar\lambda_e(\ell, o)` in place of
    :math:`\nu\lambda`, :math:`\nu\lambda_e`, plus ``energy``. With the eavesdropper unknown
    the decision history becomes the history of *symbols* of :mod:`secopt.models.unknown`
    (0 waits; :math:`s \ge 1` a transmission heard with probability :math:`q_s`, the slot's
    :math:`\lambda_e(\ell, c)`), known to the sensor by the next decision: the
    eavesdropper's word has bit g with probability :math:`q_s` at a step with symbol
    :math:`s`, f surely where it waited. Histories of length :math:`L` are indexed in base
    :math:`Q` (digit :math:`t` is step :math:`t`'s symbol). The arrays hold
    ``parts[k-1] = {"trf", "trg", "info"}`` per word (:func:`word_parts`).

The DP over these arrays is :func:`secopt.models.measurement_dp.solve_measurement`; the
Loewner-order structure check is :func:`secopt.analysis.structure.measurement_violations`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.models.beliefs import eavesdrop_alphabet
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.system import System

__all__ = [
    "MeasurementModel",
    "measurement_model",
    "word_covariances",
    "word_parts",
    "stage_costs",
    "history_belief",
    "symbol_history_belief",
    "MAX_MEASUREMENT_HORIZON",
    "MAX_MEASUREMENT_STATES",
]

#: largest horizon (2^(2(K-1)) word pairs at the last stage)
MAX_MEASUREMENT_HORIZON = 12
#: most states at the last stage on a Markov link or with power levels (the i.i.d. limit's
#: 4^(K-1) word pairs at K = 12)
MAX_MEASUREMENT_STATES = 4**11


def _f(sys_: System, X: np.ndarray) -> np.ndarray:
    return np.einsum("ij,njk,lk->nil", sys_.A, X, sys_.A) + sys_.Q


def _update(sys_: System, X: np.ndarray) -> np.ndarray:
    """Measurement update ``X - X C' (C X C' + R)^-1 C X`` for a stack of matrices."""
    C, R = sys_.C, sys_.R
    CX = np.einsum("ij,njk->nik", C, X)
    S = np.einsum("nij,kj->nik", CX, C) + R
    G = np.linalg.solve(S, CX)  # S^-1 C X
    out = X - np.einsum("nji,njk->nik", CX, G)
    return (out + np.swapaxes(out, 1, 2)) / 2


def _g(sys_: System, X: np.ndarray) -> np.ndarray:
    return _f(sys_, _update(sys_, X))


def word_covariances(system: System, L: int) -> np.ndarray:
    """``F_L^i(P_bar+)`` for ``i = 0..2^L - 1`` (paper's indexing), shape ``(2^L, nx, nx)``."""
    X = system.P_prior[None, :, :].copy()
    for _ in range(L):
        # the step's bit has value 2^t (t-th map applied): new words = [g(old), f(old)]
        X = np.concatenate([_g(system, X), _f(system, X)], axis=0)
    return X


def _logdet(X: np.ndarray) -> np.ndarray:
    return np.linalg.slogdet(X)[1]


def stage_costs(system: System, channel: Channel, X: np.ndarray) -> dict:
    """Per-covariance metric parts ``{metric: (value if wait, value if transmit)}``.

    For a stack ``X`` of prior covariances returns, for each side, the expectations of
    the next prior's trace and the information term, for ``nu = 0`` and ``nu = 1``.
    """
    lam, lam_e = channel.reception, channel.eavesdrop
    trf = np.einsum("nii->n", _f(system, X))
    trg = np.einsum("nii->n", _g(system, X))
    info = 0.5 * (_logdet(X) - _logdet(_update(system, X)))
    return {
        "estimation_error": (trf, lam * trg + (1 - lam) * trf),
        "eavesdropper_error": (trf, lam_e * trg + (1 - lam_e) * trf),
        "information": (np.zeros_like(info), lam_e * info),
    }


def word_parts(system: System, X: np.ndarray) -> dict:
    """Per word: ``trf`` = tr f(P), ``trg`` = tr g(P) and ``info`` = the information a
    received measurement gives, ½[log det P - log det(P - P C' (C P C' + R)^-1 C P)]."""
    return {
        "trf": np.einsum("nii->n", _f(system, X)),
        "trg": np.einsum("nii->n", _g(system, X)),
        "info": 0.5 * (_logdet(X) - _logdet(_update(system, X))),
    }


def symbol_history_belief(L: int, alphabet) -> np.ndarray:
    """``E[h, w]`` = P(eavesdropper word w | symbol history h), ``Q^L x 2^L`` (module
    docstring, "Markov links and power levels"; ``alphabet = (0, lam_e)`` is
    :func:`history_belief`).

    Examples
    --------
    >>> symbol_history_belief(1, [0.0, 0.2, 0.6]).tolist()   # waited; heard w.p. 0.2; 0.6
    [[0.0, 1.0], [0.2, 0.8], [0.6, 0.4]]
    """
    q = np.asarray(alphabet, dtype=float)
    Q = q.size
    h = np.arange(Q**L)[:, None]
    wd = np.arange(2**L)[None, :]
    E = np.ones((Q**L, 2**L))
    for t in range(L):
        s = (h // Q**t) % Q
        bit = (wd >> t) & 1  # 1 = f
        E *= np.where(s == 0, bit == 1, np.where(bit == 0, q[s], 1 - q[s]))
    return E


def history_belief(L: int, lam_e: float) -> np.ndarray:
    """``E[h, w]`` = P(eavesdropper word w | decision history h), both of length ``L``."""
    n = 2**L
    h = np.arange(n)[:, None]
    wd = np.arange(n)[None, :]
    E = np.ones((n, n))
    for t in range(L):
        nu = (h >> t) & 1
        bit = (wd >> t) & 1  # 1 = f
        E *= np.where(nu == 0, bit == 1, np.where(bit == 0, lam_e, 1 - lam_e))
    return E


@dataclasses.dataclass(frozen=True, eq=False)
class MeasurementModel:
    """The word arrays of the measurement case over ``horizon`` stages (module docstring).

    Attributes
    ----------
    covariances : list of ndarray
        ``covariances[k-1]``: the ``2^(k-1)`` words' prior covariances at stage ``k``.
    parts : list of dict
        ``stage_costs`` of each stage's words.
    beliefs : list of ndarray or None
        Unknown pattern: ``history_belief(k-1, lam_e)`` per stage.
    """

    system: System
    channel: Channel | MarkovChannel
    horizon: int
    eavesdropper: str
    covariances: list
    parts: list
    beliefs: list | None
    #: on a Markov link or with power levels (module docstring): the link, and for the
    #: unknown pattern each (action, slot state)'s symbol (``None`` on the i.i.d. link)
    link: MarkovChannel | None = None
    symbol: np.ndarray | None = None

    @property
    def family(self) -> str:
        return "measurement"


def measurement_model(
    system: System, channel: Channel, horizon: int, eavesdropper: str = "known"
) -> MeasurementModel:
    """Build the measurement-case word arrays (sends = "measurement", Section VI).

    Examples
    --------
    >>> m = measurement_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 3)
    >>> [X.shape[0] for X in m.covariances]
    [1, 2, 4]
    """
    validate.instance(system, "system", System)
    validate.instance(channel, "channel", (Channel, MarkovChannel))
    K = validate.integer(horizon, "model.horizon", minimum=1)
    validate.choice(eavesdropper, "model.eavesdropper", ("known", "unknown"))
    if isinstance(channel, MarkovChannel):
        return _link_model(system, channel, K, eavesdropper)
    if K > MAX_MEASUREMENT_HORIZON:
        raise InputError(
            f"model.horizon = {K} with sends = 'measurement' needs 4^(K-1) = {4 ** (K - 1):,} "
            f"covariance pairs at the last stage; the limit is K = {MAX_MEASUREMENT_HORIZON}"
        )
    covs = [word_covariances(system, k - 1) for k in range(1, K + 1)]
    parts = [stage_costs(system, channel, X) for X in covs]
    beliefs = None
    if eavesdropper == "unknown":
        beliefs = [history_belief(k - 1, channel.eavesdrop) for k in range(1, K + 1)]
    return MeasurementModel(system, channel, K, eavesdropper, covs, parts, beliefs)


def _link_model(system: System, link: MarkovChannel, K: int, eavesdropper: str) -> MeasurementModel:
    """The word arrays on a Markov link or with power levels (module docstring)."""
    alphabet, symbol = eavesdrop_alphabet(link)
    Q = 2 if eavesdropper == "known" else alphabet.size
    last = 2 ** (K - 1) * Q ** (K - 1) * link.n_states
    if last > MAX_MEASUREMENT_STATES:
        cols = "2^(K-1)" if eavesdropper == "known" else f"{Q}^(K-1) symbol histories"
        raise InputError(
            f"model.horizon = {K} with sends = 'measurement' on this link needs 2^(K-1) x "
            f"{cols} x {link.n_states} channel state(s) = {last:,} states at the last stage "
            f"(limit {MAX_MEASUREMENT_STATES:,}); lower model.horizon"
        )
    covs = [word_covariances(system, k - 1) for k in range(1, K + 1)]
    parts = [word_parts(system, X) for X in covs]
    beliefs = None
    if eavesdropper == "unknown":
        beliefs = [symbol_history_belief(k - 1, alphabet) for k in range(1, K + 1)]
    return MeasurementModel(
        system, link, K, eavesdropper, covs, parts, beliefs, link=link, symbol=symbol
    )
