r"""Information bounds of Lemmas 5.3 (infinite_horizon_upper_bound_lemma),
5.4 (infinite_horizon_lower_bound_lemma) and Theorem 5.5 (infinite_horizon_info_thm).

With :math:`a_N = \frac1N(\tfrac12\log\det f^N(\bar P) - \tfrac12\log\det\bar P)`, the lemmas
give constants :math:`\Delta_L < a_N < \Delta_U` for all :math:`N \ge 1` (A unstable).

* Paper's :math:`\Delta_U = \tfrac{n_x}2\log(\sigma_{\max}(\bar P) + \sigma_{\max}(Q)/(s_{\max}(A)^2-1)) + n_x\log s_{\max}(A)`
  (requires :math:`s_{\max}(A) > 1`).
* Paper's :math:`\Delta_L = \min(\Delta_1, \Delta_2)` with
  :math:`\Delta_1 = \log\rho(A) + \frac1{N'}[\tfrac12\log(\sigma_{\min}(\bar P)\sigma_{\min}(Q)^{n_x-1}) - \tfrac12\log\det\bar P]`
  and :math:`\Delta_2 = \min_{N \le N'} a_N`. secopt chooses the free :math:`N'` that
  maximises :math:`\Delta_L`.
* The tight values: :math:`\sup_N a_N` and :math:`\inf_N a_N` over :math:`N \le 10^4`
  (:math:`a_N \to \sum_{|\mu_i|>1}\log|\mu_i|`, also reported).

Theorem 5.5 (infinite_horizon_info_thm): every policy with bounded :math:`E[\mathrm{tr}P]`
leaks at least :math:`\epsilon = \lambda_e\Delta_L` per step.
"""

from __future__ import annotations

import math

import numpy as np

from secopt.base.errors import InputError
from secopt.plant.channel import Channel
from secopt.plant.system import System

__all__ = ["information_bounds"]


def information_bounds(system: System, channel: Channel, n_max: int = 10_000) -> dict:
    """Delta_L, Delta_U (paper's and tight) and epsilon = lambda_e Delta_L.

    Examples
    --------
    >>> import numpy as np
    >>> b = information_bounds(System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], np.eye(2), [[1]]), Channel(0.6, 0.6))
    >>> b["paper"]["Delta_L"] <= b["tight"]["inf"] <= b["tight"]["sup"] <= b["paper"]["Delta_U"]
    True
    """
    if not system.is_unstable or system.spectral_radius <= 1.0:
        raise InputError("information bounds need an unstable A (rho(A) > 1), as in the lemmas")
    chain = system.chain(n_max)
    N = np.arange(1, n_max + 1)
    a = 0.5 * (chain.logdet[1:] - chain.logdet[0]) / N
    nx = system.nx
    A, Q, Pb = system.A, system.Q, system.P_bar
    s_max = float(np.linalg.norm(A, 2))
    ev_p = np.linalg.eigvalsh(Pb)
    ev_q = np.linalg.eigvalsh(Q)
    delta_u = (
        0.5 * nx * math.log(ev_p[-1] + ev_q[-1] / (s_max**2 - 1)) + nx * math.log(s_max)
        if s_max > 1
        else math.inf
    )
    c = 0.5 * math.log(ev_p[0] * ev_q[0] ** (nx - 1)) - 0.5 * chain.logdet[0]
    d1 = math.log(system.spectral_radius) + c / N
    d2 = np.minimum.accumulate(a)
    cand = np.minimum(d1, d2)
    best = int(np.argmax(cand))
    mu = np.abs(np.linalg.eigvals(A))
    limit = float(np.sum(np.log(mu[mu > 1])))
    lam_e = channel.eavesdrop
    delta_l = float(cand[best])
    return {
        "paper": {
            "Delta_L": delta_l,
            "N_prime": int(N[best]),
            "Delta_U": float(delta_u),
            "epsilon": lam_e * delta_l,
        },
        # a_N -> limit from above, so the infimum over all N is min(computed, limit)
        "tight": {
            "inf": min(float(a.min()), limit),
            "sup": float(a.max()),
            "limit": limit,
            "epsilon": lam_e * min(float(a.min()), limit),
            "n_max": n_max,
        },
    }
