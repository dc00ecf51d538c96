r"""Relative value iteration for the average-cost Bellman equation, eq. (24) (Bellman_eqn).

On a finite model the Bellman equation is
:math:`\rho + h(s) = \min_\nu \{ c(s,\nu) + \sum_{s'} P(s'|s,\nu)\, h(s') \}`.

Aperiodicity transform
    Replace :math:`P` by :math:`\tilde P = \tau I + (1-\tau) P` (``tau`` in ``[0, 1)``).
    The gain and the optimal policies are unchanged, :math:`h = (1-\tau)\tilde h`, and
    value iteration converges for periodic optimal chains too (Puterman §8.5.4).

Iteration
    :math:`V_{l+1} = T V_l`, :math:`h_{l+1} = V_{l+1} - V_{l+1}(s_0)` with the reference
    state :math:`s_0` the start state (the paper's ``(P^f, P_e^f) = (\bar P, \bar P)``).

Stopping rule (span)
    With :math:`D_l = T h_l - h_l`, Odoni's bounds give
    :math:`\min_s D_l(s) \le \rho^* \le \max_s D_l(s)`. We stop when
    :math:`\mathrm{sp}(D_l) \le \varepsilon \max(1, |\rho|)` (``tol``). In floating point the
    values of far truncated states reach :math:`\rho(A)^{2N}` (1e47 at N = 200) and
    :math:`D_l(s)` there is only known to about :math:`u\,|h_l(s)|` (``u`` the unit
    roundoff); each state's deviation is therefore allowed its own rounding error
    :math:`\kappa u (|T h_l(s)| + |h_l(s)|)`, :math:`\kappa` =
    :data:`~secopt.base.tolerances.ROUNDING_KAPPA`. Such states carry a
    long-run mass far below :math:`u`, so they cannot move the gain. The reported
    ``objective`` is the exact value (:func:`secopt.mdp.evaluate.evaluate_policy`) of the
    greedy policy; it must lie within the final bracket (else :class:`SolverError`).
    The default ``tol`` is :data:`~secopt.base.tolerances.RVI_TOL`.

Stalls and multichain models
    RVI needs a constant optimal gain. Where the optimal gain depends on the start (two
    absorbing traps, say), :math:`D_l` converges to :math:`g^*(s)` and its span stops
    shrinking; a span also rests on a plateau while the values learn a far region one state
    at a time (a service-rate queue whose greedy start never serves waits for the full
    buffer's cost to reach down). Every :data:`STALL_WINDOW` iterations whose span has not
    halved, the greedy policy is completed by multichain policy iteration
    (:mod:`secopt.solvers.average.pi`). If the optimal gain it finds is not constant, RVI
    stops with a :class:`SolverError` naming the gains and advising ``pi`` or ``lp``,
    instead of running out its budget; otherwise, once, the iteration restarts from that
    policy's bias (transformed, :math:`\tilde h = h / (1 - \tau)`). Odoni's bracket holds
    for any :math:`h`, so the answer is certified by the same span rule however the
    values were reached; an optimal policy's bias meets it within a few sweeps.

Slow mixing
    At each later check the span's rate of decrease over the window gives the iterations
    the rule still needs; where they exceed the budget, RVI stops at once with a
    :class:`SolverError` naming the rate and the methods that evaluate exactly, instead of
    running out its budget.

An iteration budget exhausted without meeting the rule raises :class:`SolverError`
(never a silent max-iteration result).
"""

from __future__ import annotations

import time

import numpy as np

from secopt.base import validate
from secopt.base.errors import SolverError
from secopt.base.tolerances import ROUNDING_KAPPA, RVI_TOL, TIE_RTOL, UNIT_ROUNDOFF
from secopt.mdp.bias import gain_and_bias
from secopt.mdp.core import MDP
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import Objective
from secopt.solvers.average.pi import improve_policy
from secopt.solvers.result import SolverInfo, StationaryResult, stationary_result

__all__ = ["rvi_result", "bellman_q", "bellman_sweep", "relative_sweeps", "RVI_MAX_ITER", "TAU"]

#: the aperiodicity transform's default weight tau (module docstring)
TAU = 0.1
#: iterations between checks for a span that stopped shrinking (module docstring)
STALL_WINDOW = 1000
#: the iterations RVI takes at most
RVI_MAX_ITER = 100_000


def bellman_q(model: MDP, cost: np.ndarray, h: np.ndarray) -> np.ndarray:
    """State-action values ``c(s,ν) + Σ_s' P(s'|s,ν) h(s')`` (untransformed)."""
    return cost + model.expected(h)


def bellman_sweep(model: MDP, P, cost: np.ndarray, h: np.ndarray, tau: float) -> np.ndarray:
    r"""One transformed Bellman step :math:`\min_\nu (c + (1 - \tau) P h) + \tau h`
    (module docstring, "Aperiodicity transform"); the product is scaled, not ``P`` (a
    scaled copy of a dense model's 3e6 entries costs 9 ms, and its memory)."""
    q = P @ h
    if tau:
        q *= 1.0 - tau
    q += cost
    Th = model.state_min(q)
    if tau:
        Th += tau * h
    return Th


def relative_sweeps(
    model: MDP, cost: np.ndarray, h: np.ndarray, sweeps: int, tau: float = TAU
) -> tuple[np.ndarray, list[float], float, bool]:
    """Up to ``sweeps`` transformed sweeps (:func:`bellman_sweep`) from the transformed
    relative values ``h``, each referred to the start, ended where the span of
    ``T h - h`` meets RVI's rule (:data:`~secopt.base.tolerances.RVI_TOL` of the gain
    estimate, the span's midpoint): the values reached (transformed: ``(1 - tau) h``
    are the untransformed), each sweep's span, the last gain estimate, and whether the
    rule was met. What the default route's probe and policy iteration's restart sweep
    with.

    Examples
    --------
    Both states move to each with probability 1/2, at costs 1 and 0: the gain is 1/2.

    >>> m = MDP.from_arrays([[[0.5, 0.5], [0.5, 0.5]]], {"c": [[1.0], [0.0]]})
    >>> h, spans, gain, met = relative_sweeps(m, m.metrics["c"], np.zeros(2), 100)
    >>> round(gain, 12), met
    (0.5, True)
    """
    spans: list[float] = []
    gain = 0.0
    for _ in range(sweeps):
        Th = bellman_sweep(model, model.P, cost, h, tau)
        D = Th - h
        spans.append(float(D.max() - D.min()))
        gain = float(0.5 * (D.max() + D.min()))
        h = Th - Th[model.start]
        if spans[-1] <= RVI_TOL * max(1.0, abs(gain)):
            return h, spans, gain, True
    return h, spans, gain, False


def _refuse_slow(span: float, before: float, target: float, it: int, max_iter: int) -> None:
    """Raise if the span, shrinking as it did over the last :data:`STALL_WINDOW`
    iterations, would not meet the rule within ``max_iter`` (module docstring, "Slow
    mixing")."""
    if not (np.isfinite(before) and 0.0 < span < before):
        return
    rate = (span / before) ** (1.0 / STALL_WINDOW)
    needed = np.log(target / span) / np.log(rate) if rate < 1.0 else np.inf
    if it + needed > max_iter:
        raise SolverError(
            f"RVI's span shrinks by a factor {rate:.9f} per iteration (the chain mixes "
            f"slowly: nearly decomposable): meeting its rule would take about "
            f"{it + needed:.3g} iterations, more than max_iter={max_iter}; use method 'pi' "
            "or 'lp' (exact evaluation), or raise max_iter"
        )


def _restart(model, objective, cost, h, tol, tau, s0) -> np.ndarray:
    """The transformed relative values to restart from after a stall: the bias of the
    greedy policy completed by policy iteration; raise if the optimal gain is not
    constant (module docstring, "Stalls and multichain models")."""
    pol = model.deterministic(model.action_of[model.greedy_pairs(bellman_q(model, cost, h))])
    pol, ev, *_ = improve_policy(model, pol, cost, objective)
    g, bias = gain_and_bias(model, pol, cost, model.magnitude(objective), evaluation=ev)
    if np.ptp(g) > tol * max(1.0, float(np.max(np.abs(g)))):
        lo, hi = int(np.argmin(g)), int(np.argmax(g))
        raise SolverError(
            "RVI needs a constant optimal gain, but this model's depends on the start "
            f"(multichain): {g[lo]:.12g} from {model.layout.label(lo)}, {g[hi]:.12g} from "
            f"{model.layout.label(hi)}; use method 'pi' (multichain policy iteration) or 'lp'"
        )
    return (bias - bias[s0]) / (1.0 - tau)


def rvi_result(
    model: MDP,
    objective: Objective,
    *,
    tol: float = RVI_TOL,
    tau: float = TAU,
    max_iter: int = RVI_MAX_ITER,
    tie_tol: float = TIE_RTOL,
    initial: np.ndarray | None = None,
) -> StationaryResult:
    """The average-cost answer of relative value iteration: the ``rvi`` method of
    :mod:`secopt.solvers.table`.

    Parameters
    ----------
    model : MDP
    objective : Objective
    tol : float
        Relative span tolerance ε of the stopping rule.
    tau : float
        Aperiodicity-transform weight, ``0 <= tau < 1``.
    max_iter : int
        Iteration budget (default :data:`RVI_MAX_ITER`); exceeding it, or a span that
        shrinks too slowly to meet the rule within it, raises :class:`SolverError`.
    tie_tol : float
        Relative gap under which two actions count as tied (reported, not a mismatch).
    initial : (S,) array, optional
        Starting relative values ``h_0`` (default zero), e.g. a previous solve's.

    Returns
    -------
    StationaryResult
        ``values`` are the relative values ``h`` (``h(start) = 0``) and ``tied_states``
        the states whose best actions are tied.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import System, Channel, known_model, Objective
    >>> s = System(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1, 1]], Q=np.eye(2), R=[[1]])
    >>> m = known_model(s, Channel(0.6, 0.6), N=10)
    >>> r = rvi_result(m, Objective.information_tradeoff(0.7))
    >>> r.converged
    True
    """
    t0 = time.perf_counter()
    c = model.cost(objective)
    P = model.P
    s0 = model.start
    S = model.n_states
    if initial is None:
        h = np.zeros(S)
    else:
        h = validate.array(initial, "initial", shape=(S,))
        h = h / (1.0 - tau) - h[s0] / (1.0 - tau)  # the transformed chain's relative values
    lo = hi = np.nan
    converged = False
    it = 0
    check_every = 4
    last_span = np.inf
    restarted = False
    for it in range(1, max_iter + 1):
        Th = bellman_sweep(model, P, c, h, tau)
        # checked every few sweeps, and after the first from a given start (the default
        # route's probe may have met the rule already: secopt.solvers.default_route)
        if it % check_every == 0 or it == max_iter or (it == 1 and initial is not None):
            D = Th - h
            slack = np.abs(Th)
            slack += np.abs(h)
            slack *= ROUNDING_KAPPA * UNIT_ROUNDOFF
            lo = float((D + slack).min())
            hi = float((D - slack).max())
            if hi - lo <= tol * max(1.0, abs(lo), abs(hi)):
                converged = True
                h = Th - Th[s0]
                break
            if it % STALL_WINDOW == 0:
                span = hi - lo
                if span > 0.5 * last_span and not restarted:
                    h = _restart(model, objective, c, (1.0 - tau) * (Th - Th[s0]), tol, tau, s0)
                    restarted, last_span = True, np.inf
                    continue
                _refuse_slow(span, last_span, tol * max(1.0, abs(lo), abs(hi)), it, max_iter)
                last_span = span
        Th -= Th[s0]
        h = Th
    solve_time = time.perf_counter() - t0
    if not converged:
        raise SolverError(
            f"RVI did not meet the span rule within max_iter={max_iter} iterations "
            f"(gain bracket [{lo:.12g}, {hi:.12g}])"
        )
    # greedy policy and ties on the untransformed Q-values: the transformed fixed point
    # g + h~ = min(c + (1-tau) P h~) + tau h~ is the Bellman equation for h = (1-tau) h~
    hq = (1.0 - tau) * h
    q = bellman_q(model, c, hq)
    best = model.state_min(q)
    gap = q - best[model.state_of]
    scale = model.state_max(np.abs(q))[model.state_of]
    tied = gap <= tie_tol * np.maximum(scale, 1.0)
    greedy_pair = model.greedy_pairs(q)
    policy = model.deterministic(model.action_of[greedy_pair])
    n_tied_states = np.bincount(
        model.state_of, weights=tied.astype(float), minlength=model.n_states
    )
    ev = evaluate_policy(model, policy, objective)
    value = ev.value(objective)
    width = max(abs(value), 1.0) * 1e-9
    if not (min(lo, hi) - width <= value <= max(lo, hi) + width):
        raise SolverError(
            f"RVI: exact value {value:.15g} of the greedy policy lies outside the gain "
            f"bracket [{lo:.15g}, {hi:.15g}]"
        )
    stats = {"gain_bracket": [min(lo, hi), max(lo, hi)], "tol": tol, "tau": tau}
    return stationary_result(
        model=model,
        policy=policy,
        evaluation=ev,
        objective=objective,
        method="rvi",
        solver=SolverInfo("rvi", "converged", 0.0, solve_time, stats),
        converged=True,
        iterations=it,
        values=hq,
        tied_states=np.flatnonzero(n_tied_states > 1),
    )
