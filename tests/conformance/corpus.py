"""The conformance corpus: other people's and textbooks' models, queues, structural corner
cases, seeded random families and CMDPs, each with a reference the test builds itself.

In the spirit of cvxpy's shared ``StandardTestLPs``: one list of :class:`Case`, each run
by every applicable (door, criterion, method) in :mod:`tests.conformance.test_conformance`.
No reference comes from secopt:

``brute``
    enumeration of the deterministic policies, each evaluated by dense Cesàro algebra
    (:func:`tests.textbook.cesaro_gain`) from the start; one of them is optimal
    (Puterman Theorem 9.1.8), multichain models included;
``highs+bracket``
    HiGHS's dual simplex on the unichain occupation LP (:func:`tests.textbook.highs_average`,
    to about 1e-7) and, to 1e-9, Odoni's bracket of the returned policy by dense algebra
    (:func:`tests.textbook.average_bracket`: ``min_s D(s) <= g* <= g``, Puterman Theorem
    8.5.5; communicating models);
``discounted``
    brute force over deterministic policies (small models; Puterman Theorem 6.2.10) or the
    Bellman residual of the returned policy by a dense solve (``v* >= v_pi + min(r) /
    (1 - beta)``) with HiGHS's discounted LP;
``highs-cmdp``
    HiGHS on the constrained occupation LP built in the test (average or discounted);
``hand``
    a value derived in the case's docstring;
``dp``
    backward induction in numpy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from secopt import MDP, Constraint, Objective
from tests.textbook import (
    admission_control,
    machine_replacement,
    mdptoolbox_forest,
    mdptoolbox_rand,
    mdptoolbox_small,
    puterman_inventory,
    rate_queue,
    two_traps,
)


@dataclasses.dataclass
class Case:
    """One model and question (module docstring). ``build()`` gives the model; the test
    computes the reference named by ``reference`` (``hand`` cases carry ``value``)."""

    name: str
    build: Callable[[], MDP]
    objective: Objective
    constraints: tuple = ()
    discount: float | None = None
    horizon: int | None = None
    reference: str = "brute"
    value: float | None = None
    #: RVI may refuse (a start-dependent optimal gain, a chain mixing too slowly)
    rvi_may_refuse: bool = False
    infeasible: bool = False
    slow: bool = False

    @property
    def criterion(self) -> str:
        if self.horizon is not None:
            return "finite"
        return "average" if self.discount is None else "discounted"


COST = Objective({"cost": 1.0})
REWARD = Objective({"reward": -1.0})  # secopt minimises: a reward is maximised as -reward


def _arrays(P, c, **extra):
    return MDP.from_arrays(P, {"cost": c, **extra})


def _random(S, A, seed, density=1.0):
    """Dense (``density = 1``) or sparse random rows, costs uniform in [0, 1)."""
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) * (rng.random((A, S, S)) < density)
    P[:, np.arange(S), (np.arange(S) + 1) % S] += 0.1  # every row non-empty, irreducible
    P /= P.sum(axis=2, keepdims=True)
    return P, rng.random((S, A)), rng.random((S, A))


def random_dense(S, A, seed):
    P, c, _ = _random(S, A, seed)
    return _arrays(P, c)


def random_sparse(S, A, seed):
    P, c, _ = _random(S, A, seed, density=0.25)
    return _arrays(P, c)


def random_multichain(seed):
    """Two random closed blocks {1, 2, 3} and {4, 5, 6}, and a transient start 0 whose
    actions lead into one block or the other (and 7, which mixes the two): the gain
    depends on the start."""
    rng = np.random.default_rng(seed)
    S, A = 8, 2
    P = np.zeros((A, S, S))
    for a in range(A):
        for blk in ((1, 2, 3), (4, 5, 6)):
            B = rng.random((3, 3)) + 0.05
            P[a][np.ix_(blk, blk)] = B / B.sum(axis=1, keepdims=True)
        P[a, 7, [1, 4]] = 0.5
    P[0, 0, [1, 2]] = 0.5
    P[1, 0, [4, 7]] = 0.5
    return _arrays(P, rng.random((S, A)))


def random_periodic(seed):
    """A bipartite chain (period 2): states 0..2 move only to 3..5 and back."""
    rng = np.random.default_rng(seed)
    S, A = 6, 2
    P = np.zeros((A, S, S))
    for a in range(A):
        B1, B2 = rng.random((3, 3)) + 0.05, rng.random((3, 3)) + 0.05
        P[a][:3, 3:] = B1 / B1.sum(axis=1, keepdims=True)
        P[a][3:, :3] = B2 / B2.sum(axis=1, keepdims=True)
    return _arrays(P, rng.random((S, A)))


def random_birth_death(S, seed, A=3):
    """A long chain: each action moves up or down by one with random probabilities (a
    birth-death chain of ``S`` states, its passage times long where it drifts)."""
    rng = np.random.default_rng(seed)
    P = np.zeros((A, S, S))
    up, down = rng.uniform(0.05, 0.6, (A, S)), rng.uniform(0.05, 0.6, (A, S))
    scale = np.maximum(1.0, (up + down) / 0.95)  # a self-loop of at least 5 %
    up, down = up / scale, down / scale
    for a in range(A):
        for s in range(S):
            u = up[a, s] if s < S - 1 else 0.0
            d = down[a, s] if s > 0 else 0.0
            P[a, s, min(s + 1, S - 1)] += u
            P[a, s, max(s - 1, 0)] += d
            P[a, s, s] += 1.0 - u - d
    c = np.arange(S, dtype=float)[:, None] / S + rng.random((S, A))
    return _arrays(P, c)


def split_start():
    """The start falls into trap 1 (cost 1) or trap 2 (cost 3) with probability 1/2 each
    whatever it does (its actions cost 0 or 5): gain 2 from the start."""
    P = np.zeros((2, 3, 3))
    P[:, 0, 1] = P[:, 0, 2] = 0.5
    P[:, 1, 1] = P[:, 2, 2] = 1.0
    return _arrays(P, np.array([[0.0, 5.0], [1.0, 1.0], [3.0, 3.0]]))


def unreachable_corner():
    """States 0-2 form the start's world (a random irreducible block); states 3 and 4 are
    an absorbing corner of cost 0 that the start cannot reach: the unichain LP's least
    gain over all states would be 0, the start's optimum is its block's."""
    rng = np.random.default_rng(7)
    P = np.zeros((2, 5, 5))
    for a in range(2):
        B = rng.random((3, 3)) + 0.1
        P[a][:3, :3] = B / B.sum(axis=1, keepdims=True)
        P[a, 3, 4] = P[a, 4, 3] = 1.0
    c = np.vstack([rng.random((3, 2)) + 1.0, np.zeros((2, 2))])
    return _arrays(P, c)


def tied_actions():
    """Every state has two identical actions (same row, same cost): ties everywhere."""
    P, c, _ = _random(4, 1, 11)
    return _arrays(np.concatenate([P, P]), np.hstack([c, c]))


def deterministic_cycle():
    """A 3-cycle (period 3) where each state may instead stay put at a higher cost."""
    P = np.zeros((2, 3, 3))
    P[0, [0, 1, 2], [1, 2, 0]] = 1.0
    P[1, [0, 1, 2], [0, 1, 2]] = 1.0
    return _arrays(P, np.array([[3.0, 2.5], [1.0, 4.0], [2.0, 9.0]]))


def coupled_blocks():
    """Two fast blocks coupled by 1e-9 (tests/solvers/test_solve.py): by the balance
    equations the optimal gain is 1/2 exactly (action 0 everywhere)."""
    eps = 1e-9
    P = np.zeros((2, 4, 4))
    for a in (0, 1):
        P[a, 0, 1] = P[a, 1, 0] = P[a, 2, 3] = P[a, 3, 2] = 0.5
        P[a, 3, 0] = eps
    P[0, 1, 2], P[1, 1, 2], P[1, 1, 0] = eps, 0.5, 0.0
    for a in (0, 1):
        for s in range(4):
            P[a, s, s] = 1.0 - (P[a, s].sum() - P[a, s, s])
    return _arrays(P, np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [1.0, 1.0]]))


def budget_model(seed, S=5, A=2, metrics=1):
    """A random irreducible model with a cost and ``metrics`` budget metrics d0, d1, ..."""
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) + 0.05
    P /= P.sum(axis=2, keepdims=True)
    extra = {f"d{k}": rng.random((S, A)) for k in range(metrics)}
    return _arrays(P, rng.random((S, A)), **extra)


def traps_with_budget():
    """Two traps and a budget: trap 1 costs 3 and uses no ``d``, trap 2 costs 1 and uses
    ``d = 1``; with ``d <= 0.6`` the transient start goes to trap 2 with probability 0.6:
    ``0.4 * 3 + 0.6 * 1 = 1.8`` by hand."""
    m0 = two_traps()
    P = np.stack([m0.P[m0.pair_index()[:, a]].toarray() for a in range(2)])
    d = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    return _arrays(P, m0.metrics["cost"][m0.pair_index()], d=d)


def corpus() -> list[Case]:
    cases = [
        # textbook models with published answers
        Case("mdptoolbox-small", lambda: mdptoolbox_small()[0], REWARD),
        Case("mdptoolbox-forest-3", lambda: mdptoolbox_forest()[0], REWARD),
        Case("mdptoolbox-forest-8", lambda: mdptoolbox_forest(S=8)[0], REWARD),
        Case("mdptoolbox-rand-6x3", lambda: mdptoolbox_rand(6, 3, 4)[0], REWARD),
        Case("puterman-inventory", lambda: puterman_inventory()[0], REWARD),
        Case("machine-replacement-4", lambda: machine_replacement(4), COST),
        Case("machine-replacement-8", lambda: machine_replacement(8, 20.0), COST),
        Case(
            "admission-control-12",
            lambda: admission_control(B=12),
            Objective({"queue": 1.0, "throughput": -3.0}),
        ),
        # queues: the service-rate queue of issue 37 across weights
        *(
            Case(f"rate-queue-50-w{w}", lambda w=w: rate_queue(50, w), COST, reference="highs")
            for w in (0.0, 2.5, 10.0, 40.0)
        ),
        *(
            Case(f"rate-queue-100-w{w}", lambda w=w: rate_queue(100, w), COST, reference="highs")
            for w in (5.0, 30.0)
        ),
        Case("rate-queue-250-w12", lambda: rate_queue(250, 12.0), COST, reference="highs"),
        # structure: multichain, periodic, transient, split and unreachable starts, ties
        *(
            Case(f"two-traps-from-{s}", lambda s=s: two_traps(start=s), COST, rvi_may_refuse=True)
            for s in (0, 1, 2)
        ),
        Case("split-start", split_start, COST, reference="hand", value=2.0, rvi_may_refuse=True),
        Case("unreachable-corner", unreachable_corner, COST, rvi_may_refuse=True),
        Case("tied-actions", tied_actions, COST),
        Case("deterministic-3-cycle", deterministic_cycle, COST),
        Case(
            "coupled-blocks-1e-9",
            coupled_blocks,
            COST,
            reference="hand",
            value=0.5,
            rvi_may_refuse=True,
        ),
        # seeded random families
        *(Case(f"dense-6x3-seed{k}", lambda k=k: random_dense(6, 3, k), COST) for k in range(3)),
        *(Case(f"sparse-8x2-seed{k}", lambda k=k: random_sparse(8, 2, k), COST) for k in range(2)),
        *(
            Case(f"multichain-seed{k}", lambda k=k: random_multichain(k), COST, rvi_may_refuse=True)
            for k in range(2)
        ),
        *(Case(f"periodic-seed{k}", lambda k=k: random_periodic(k), COST) for k in range(2)),
        *(
            Case(
                f"birth-death-40-seed{k}",
                lambda k=k: random_birth_death(40, k),
                COST,
                reference="highs",
            )  # fmt: skip
            for k in range(2)
        ),
        Case("dense-60x3", lambda: random_dense(60, 3, 5), COST, reference="highs"),
        # discounted
        Case("forest-3-discounted", lambda: mdptoolbox_forest()[0], REWARD, discount=0.9),
        Case("small-discounted", lambda: mdptoolbox_small()[0], REWARD, discount=0.96),
        Case("inventory-discounted", lambda: puterman_inventory()[0], REWARD, discount=0.9),
        Case("dense-6x3-discounted", lambda: random_dense(6, 3, 8), COST, discount=0.95),
        Case("two-traps-discounted", lambda: two_traps(), COST, discount=0.9),
        Case(
            "rate-queue-50-discounted",
            lambda: rate_queue(50, 5.0),
            COST,
            discount=0.99,
            reference="residual",
        ),
        # finite horizon
        Case("dense-5x2-horizon-6", lambda: random_dense(5, 2, 9), COST, horizon=6, reference="dp"),
        Case(
            "machine-horizon-10", lambda: machine_replacement(4), COST, horizon=10, reference="dp"
        ),
        Case("two-traps-horizon-5", lambda: two_traps(), COST, horizon=5, reference="dp"),
        # CMDPs: 1-3 budgets, infeasible, multichain, discounted
        Case(
            "machine-downtime-budget",
            lambda: machine_replacement(4),
            COST,
            (Constraint("downtime", at_most=0.1),),
            reference="highs-cmdp",
        ),
        Case(
            "admission-throughput-floor",
            lambda: admission_control(B=10),
            Objective({"queue": 1.0}),
            (Constraint("throughput", at_least=0.4),),
            reference="highs-cmdp",
        ),
        *(
            Case(
                f"random-cmdp-{n}-budgets",
                lambda n=n: budget_model(20 + n, metrics=n),
                COST,
                tuple(Constraint(f"d{k}", at_most=0.5) for k in range(n)),
                reference="highs-cmdp",
            )
            for n in (1, 2, 3)
        ),
        Case(
            "random-cmdp-infeasible",
            lambda: budget_model(21, metrics=1),
            COST,
            (Constraint("d0", at_most=-1.0),),
            reference="highs-cmdp",
            infeasible=True,
        ),
        Case(
            "traps-with-budget",
            traps_with_budget,
            COST,
            (Constraint("d", at_most=0.6),),
            reference="hand",
            value=1.8,
        ),
        Case(
            "random-cmdp-discounted",
            lambda: budget_model(23, metrics=1),
            COST,
            (Constraint("d0", at_most=4.5),),
            discount=0.9,
            reference="highs-cmdp",
        ),
    ]
    names = [c.name for c in cases]
    assert len(names) == len(set(names)), "case names are unique"
    return cases
