r"""The target of ``until=``, the states of finite value and their pairs (:mod:`secopt.solvers.total.methods`).

A :class:`Region` holds, for a target :math:`T`, the non-target states :math:`K` of finite
value (:func:`~secopt.mdp.reach.prob1e` for a minimum, :func:`~secopt.mdp.reach.prob1a` for
a maximum's negation), the pairs that keep :math:`K` and a proper first policy, and it
evaluates a policy exactly: :math:`v_K = (I - Q_\pi)^{-1} c_\pi` by one sparse LU, with
:math:`Q_\pi` the policy's transitions among the states of :math:`K` (those into
:math:`T` dropped), after checking on the graph that the policy stays in :math:`K` and
reaches :math:`T` from each of its states (else :class:`Improper`: the matrix would be
singular).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.base.tolerances import IMPROVE_RTOL, MASS_TOL, ROUNDING_KAPPA, UNIT_ROUNDOFF
from secopt.mdp.core import MDP
from secopt.mdp.krylov import sparse_solve
from secopt.mdp.reach import Reachability, can_reach, prob1a, prob1e

__all__ = ["Region", "Improper", "target_mask", "listed", "LISTED"]

#: states named in a message
LISTED = 8


class Improper(Exception):
    """A policy that fails to reach the target with probability one from some state."""

    def __init__(self, states):
        self.states = states


def target_mask(model: MDP, until) -> np.ndarray:
    """The target of ``until=`` as a state mask: a label of ``model.labels``, a boolean
    mask or state indices; it must hold a state.

    Examples
    --------
    >>> m = MDP.from_arrays(np.ones((1, 2, 2)) / 2, {"c": np.ones((2, 1))}, labels={"goal": [1]})
    >>> target_mask(m, "goal").tolist(), target_mask(m, [0]).tolist()
    ([False, True], [True, False])
    """
    if isinstance(until, str):
        if until not in model.labels:
            have = ", ".join(map(repr, model.labels)) or "none"
            raise InputError(f"until must be a label of the model ({have}), found {until!r}")
        mask = np.array(model.labels[until])
    else:
        mask = validate.state_mask(until, "until", model.n_states)
    if not mask.any():
        raise InputError("until must name at least one state, found an empty set")
    return mask


class Region:
    """The target, the finite states :math:`K` and their pairs (module docstring)."""

    def __init__(self, model: MDP, target: np.ndarray, unreached: float):
        self.model, self.target, self.unreached = model, target, unreached
        reach: Reachability = prob1e(model, target) if unreached > 0 else prob1a(model, target)
        self.reach = reach
        self.finite = reach.sure
        self.infinite = ~target & ~reach.sure
        self.pairs = reach.pairs
        self.K = np.flatnonzero(self.finite)

    def first_policy(self) -> np.ndarray:
        """A proper policy (the attractor; any policy for a maximum), first actions off K."""
        m = self.model
        first = m.state_starts.copy()
        if self.reach.attractor is not None:
            first[self.K] = self.reach.attractor[self.K]
        return m.deterministic(m.action_of[first])

    def values(self, policy: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """Exact :math:`v_\\pi` on K (0 on the target, ``unreached`` on the rest); raises
        :class:`Improper` if the policy leaves K or misses the target from some state."""
        m, K = self.model, self.K
        v = np.zeros(m.n_states)
        v[self.infinite] = self.unreached
        if K.size == 0:
            return v
        Ppi = m.policy_matrix(policy)
        leaves = (Ppi @ self.infinite.astype(float))[K] > 0
        if leaves.any():
            raise Improper(K[leaves])
        G = Ppi.copy()
        G.data[:] = 1.0
        hits = can_reach(sp.csr_array(G), self.target, self.finite)
        if not hits[K].all():
            raise Improper(K[~hits[K]])
        Q = sp.csc_array(Ppi[K][:, K])
        M = sp.csc_array(sp.eye_array(K.size) - Q)
        c = m.policy_average(policy, cost)[K]
        v[K] = sparse_solve(M, c) if K.size > 1 else c / M.toarray()[0, 0]
        return v

    def q(self, cost: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pair values ``c + Q v`` of the pairs that keep K; ``+inf`` for the others."""
        ext = np.where(self.finite, v, 0.0)
        q = cost + self.model.P @ ext
        return np.where(self.pairs, q, np.inf)

    def slack(self, cost: np.ndarray, v: np.ndarray) -> np.ndarray:
        """How much better another action must be (module docstring, ``pi``)."""
        m = self.model
        ext = np.where(self.finite, np.abs(v), 0.0)
        size = np.where(self.pairs, np.abs(cost) + m.P @ ext, 0.0)
        rounding = ROUNDING_KAPPA * UNIT_ROUNDOFF * max(1.0, float(self.K.size)) * m.state_max(size)
        return IMPROVE_RTOL * m.state_max(np.where(self.pairs, np.abs(cost), 0.0)) + rounding

    def greedy(self, q, policy=None, slack=None) -> tuple[np.ndarray, bool]:
        """The greedy policy on K (keeping ``policy``'s action unless another is better by
        ``slack``); off K ``policy``'s (or the first) action; and whether K changed."""
        m, K = self.model, self.K
        base = self.first_policy() if policy is None else policy.copy()
        if K.size == 0:
            return base, False
        best = m.state_min(q)
        first = m.greedy_pairs(q)
        if policy is None:
            base[K] = 0.0
            base[K, m.action_of[first[K]]] = 1.0
            return base, True
        cur = m.policy_average(policy, np.where(np.isfinite(q), q, 0.0))
        bad = m.policy_average(policy, (~np.isfinite(q)).astype(float)) > 0
        better = (best < cur - slack) | bad
        idx = K[better[K]]
        base[idx] = 0.0
        base[idx, m.action_of[first[idx]]] = 1.0
        return base, bool(idx.size)

    def policy_of(self, x: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Visit frequencies where a state's mass exceeds MASS_TOL, ``fallback`` elsewhere."""
        m = self.model
        X = np.zeros((m.n_states, m.n_actions))
        X[m.state_of, m.action_of] = x
        mass = X.sum(axis=1)
        on = mass > MASS_TOL * max(1.0, float(mass.max()))
        pol = fallback.copy()
        pol[on] = X[on] / mass[on, None]
        pol[pol < MASS_TOL] = 0.0
        return pol / pol.sum(axis=1, keepdims=True)

    def negative_cycle(self, states) -> InputError:
        """The error of a minimum unbounded below (an improper improvement proves it)."""
        return InputError(
            "the minimum is unbounded below: a policy can repeat a cycle of negative cost "
            f"before reaching the target (states {listed(self, states)})"
        )


def listed(region: Region, states) -> str:
    names = [region.model.layout.label(int(s)) for s in states[:LISTED]]
    return ", ".join(names) + (" ..." if len(states) > LISTED else "")
