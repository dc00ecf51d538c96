"""The LP by successive truncations on a user's model: a service-rate queue whose own
extension offers the coarsening, the certificate that rejects a coarse model which did
not decide the answer, and the growth of a coarse model that lumps mass.

The references are the full LP (``successive=False``) and policy iteration, two
independent solves of the same full model."""

import dataclasses

import numpy as np
import pytest

from secopt import MDP, Objective, solve_lp, solve_pi
from secopt.solvers.average.successive import MAX_COARSENINGS, Coarsening
from secopt.solvers.finish import finish_with

ARRIVAL = 0.35
SERVICE = (0.4, 0.8)  # slow, fast
OBJECTIVE = Objective({"holding": 1.0, "effort": 1.0})


def queue(K: int, effort: float = 2.0, coarse: int | None = 30) -> MDP:
    """A discrete-time queue of capacity ``K``: a Bernoulli(0.35) arrival per slot, a
    service that succeeds with probability 0.4 (slow, free) or 0.8 (fast, effort
    ``effort``), holding cost ``q`` per slot. Under fast service the queue length is
    geometric with ratio 0.35*0.2/(0.65*0.8) = 0.135, so states beyond q = 15 carry less
    than 1e-13 of the mass; the extension's first coarse model keeps ``coarse`` + 1 states."""
    q = np.arange(K + 1)
    P = np.zeros((2, K + 1, K + 1))
    for a, mu in enumerate(SERVICE):
        up = ARRIVAL * (1 - mu) * (q < K)
        down = (1 - ARRIVAL) * mu * (q > 0)
        P[a, q, np.minimum(q + 1, K)] += up
        P[a, q, np.maximum(q - 1, 0)] += down
        P[a, q, q] += 1 - up - down
    costs = {"holding": np.repeat(q[:, None], 2, axis=1).astype(float)}
    costs["effort"] = np.tile([0.0, effort], (K + 1, 1))
    m = MDP.from_arrays(P, costs, actions=("slow", "fast"))
    if coarse is None:
        return m
    return dataclasses.replace(m, extensions=(QueueCoarsening(K, effort, coarse),))


@dataclasses.dataclass(frozen=True)
class QueueCoarsening:
    """The user's extension: the same queue at capacity ``first * 2**level``, the states
    ``q >= K_c`` lumped into ``K_c``; ``coarse_effort`` builds a deliberately wrong coarse
    model."""

    K: int
    effort: float
    first: int
    coarse_effort: float | None = None
    growth: int = 2
    calls: list = dataclasses.field(default_factory=list)

    def coarsen(self, level, mass_tol, previous=None):
        self.calls.append(level)
        Kc = self.first * self.growth**level
        if 2 * Kc > self.K:
            return None
        e = self.effort if self.coarse_effort is None else self.coarse_effort
        q = np.arange(self.K + 1)
        return Coarsening(queue(Kc, e, coarse=None), np.minimum(q, Kc), q < Kc)


@finish_with.register(QueueCoarsening)
def _unchanged(ext, model, result, objective, constraints, notes):
    return result


def _same(a, b):
    np.testing.assert_array_equal(a.policy, b.policy)
    assert a.objective == pytest.approx(b.objective, rel=1e-12, abs=1e-14)


def test_a_users_coarsening_gives_the_full_lps_answer():
    m = queue(200)
    succ = solve_lp(m, OBJECTIVE)
    _same(succ, solve_lp(m, OBJECTIVE, successive=False))
    _same(succ, solve_pi(m, OBJECTIVE))
    stats = succ.solver.stats
    assert stats["coarse_states"] == 31 and stats["coarse_level"] == 0
    assert "successive_fallback" not in stats
    assert succ.policy[-1, 1] == 1.0  # far states, decided by the Howard steps: fast


def test_a_coarse_model_that_lumps_mass_grows():
    """At K_c = 2 the lumped state q >= 2 carries most of the mass (the first coarse model
    is rejected); K_c = 4 already lumps only ~0.135^4 = 3e-4, K_c = 16 below 1e-13."""
    m = queue(200, coarse=2)
    succ = solve_lp(m, OBJECTIVE)
    assert succ.solver.stats["coarse_level"] == 3  # K_c = 2, 4, 8 rejected; 16 accepted
    _same(succ, solve_pi(m, OBJECTIVE))


def test_the_certificate_rejects_a_wrong_coarse_policy():
    """A coarse model in which fast service is free serves fast everywhere; on the full
    model (effort 2) slow service is optimal in short queues, which the chain visits, so
    the Howard steps change recurrent states: every coarse model is rejected and the full
    LP answers."""
    m = dataclasses.replace(
        queue(200, coarse=None), extensions=(QueueCoarsening(200, 2.0, 10, coarse_effort=0.0),)
    )
    succ = solve_lp(m, OBJECTIVE)
    full = solve_lp(m, OBJECTIVE, successive=False)
    assert "changed by the Howard steps" in succ.solver.stats["successive_fallback"]
    assert "coarse_states" not in succ.solver.stats
    _same(succ, full)
    assert full.policy[0, 0] == 1.0  # the empty queue is served slowly: the coarse LP was wrong


def test_without_a_coarsening_the_full_lp_runs():
    m = queue(60, coarse=None)
    r = solve_lp(m, OBJECTIVE)
    assert "coarse_states" not in r.solver.stats and "successive_fallback" not in r.solver.stats
    _same(r, solve_pi(m, OBJECTIVE))


def test_a_coarsening_that_never_grows_is_tried_a_bounded_number_of_times():
    ext = QueueCoarsening(200, 2.0, 2, growth=1)
    m = dataclasses.replace(queue(200, coarse=None), extensions=(ext,))
    r = solve_lp(m, OBJECTIVE)
    assert ext.calls == list(range(MAX_COARSENINGS))
    assert "mass" in r.solver.stats["successive_fallback"]
    _same(r, solve_pi(m, OBJECTIVE))


def _identity_aggregation(model: MDP, coarse_effort: float | None = None, aggregated: bool = True):
    """The queue as its own aggregation (every state mapped to itself, none marked exact):
    the transitions lump trivially; ``coarse_effort`` changes the coarse costs."""

    @dataclasses.dataclass(frozen=True)
    class Identity:
        def coarsen(self, level, mass_tol, previous=None):
            if level:
                return None
            coarse = queue(model.n_states - 1, 2.0 if coarse_effort is None else coarse_effort)
            coarse = dataclasses.replace(coarse, extensions=())
            S = model.n_states
            return Coarsening(coarse, np.arange(S), np.zeros(S, bool), aggregated=aggregated)

    finish_with.register(Identity)(_unchanged)
    return dataclasses.replace(model, extensions=(Identity(),))


def test_an_aggregation_is_decided_by_the_howard_steps_alone():
    """No state is marked exact, so as a truncation the coarse model would be rejected by
    its lumped mass (all of it); as an aggregation its policy stands when the Howard steps
    keep every recurrent action, and the answer is the full LP's and PI's."""
    m = _identity_aggregation(queue(60, coarse=None))
    succ = solve_lp(m, OBJECTIVE)
    assert succ.solver.stats["coarse_states"] == 61
    _same(succ, solve_lp(m, OBJECTIVE, successive=False))
    _same(succ, solve_pi(m, OBJECTIVE))
    as_truncation = solve_lp(
        _identity_aggregation(queue(60, coarse=None), aggregated=False), OBJECTIVE
    )
    assert "mass 1 on lumped states" in as_truncation.solver.stats["successive_fallback"]


def test_an_aggregation_with_wrong_costs_is_rejected():
    """Free fast service in the coarse model (test_the_certificate_rejects_a_wrong_coarse_
    policy): the Howard steps move recurrent actions and the reason names no lumped mass."""
    m = _identity_aggregation(queue(60, coarse=None), coarse_effort=0.0)
    succ = solve_lp(m, OBJECTIVE)
    why = succ.solver.stats["successive_fallback"]
    assert "changed by the Howard steps" in why and "mass" not in why
    _same(succ, solve_pi(m, OBJECTIVE))
