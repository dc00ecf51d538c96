r"""Models as the ecosystem writes them: pymdptoolbox, QuantEcon, gymnasium and Storm.

Each adapter returns the keyword arguments of :class:`~secopt.mdp.core.MDP`
(:meth:`MDP.from_mdptoolbox`, :meth:`MDP.from_quantecon`, :meth:`MDP.from_gymnasium`
call them). They read the package's objects by their documented attributes and import
nothing of the package at module level: the core never depends on it. Every one of these
packages *maximises a reward*; the adapters name that metric ``"reward"`` and keep its
sign, so the objective is ``Objective({"reward": 1.0}, sense="max")`` (minimising it
warns, :class:`~secopt.mdp.objective.MinimizedRewardWarning`).

pymdptoolbox (``mdptoolbox.mdp``)
    ``P`` is ``(A, S, S)``, ``P[a][s, s']``: a dense array, or a list or object array of
    ``A`` dense or ``scipy.sparse`` matrices. ``R`` is ``(S,)`` (a reward per state,
    whatever the action), ``(S, A)``, or ``(A, S, S)`` / a list of ``A`` matrices
    (a reward per transition, read as its expectation :math:`\sum_{s'} P(s'|s,a)
    R_a(s, s')`). A two-dimensional ``R`` is always ``(S, A)``, as pymdptoolbox reads it,
    also when ``S == A``. pymdptoolbox has no initial state: the start is state 0 unless
    ``start`` is given.

QuantEcon (``quantecon.markov.DiscreteDP``)
    Product form: ``R`` of shape ``(S, A)`` and ``Q`` of shape ``(S, A, S)``,
    ``Q[s, a, s']``; a reward of ``-inf`` marks an inadmissible action. State-action pair
    form: ``s_indices``, ``a_indices``, ``R`` of shape ``(L,)`` and ``Q`` of shape
    ``(L, S)``, dense or sparse. Which form is read from the object itself (its pair
    flag), never guessed from shapes. The discount ``beta`` is the solve's
    (``solve(m, objective, discount=ddp.beta)``); QuantEcon's values are totals
    :math:`\sum_t \beta^t r_t`, as secopt's.

gymnasium (toy-text environments)
    ``env.unwrapped.P[s][a]`` is a list of ``(p, s', r, terminated)``; the same successor
    may appear more than once (FrozenLake's slippery moves against a wall), and the
    entries are summed. The reward of a transition is received on it, so a pair's reward
    is :math:`\sum p\, r`. A terminated transition goes, with ``terminal="absorb"``, to one
    added absorbing state of reward 0 (the last state, ``S``: values and the policy keep
    the environment's state numbers), so discounted and total rewards are the episode's;
    with ``terminal="restart"`` it goes to a state drawn from the environment's initial
    distribution, so the long-run average reward per step is an episode's reward rate.
    The start is that initial distribution (``env.unwrapped.initial_state_distrib``).
    With ``"absorb"`` the added state is the label ``"terminated"``, a target for
    ``until=``.

Storm (``stormpy``, a sparse MDP or DTMC built from a PRISM or JANI file)
    The transition matrix has one row per choice, grouped by state
    (``nondeterministic_choice_indices``; a DTMC has one choice per state). Each reward
    model becomes a metric of its own name (PRISM's unnamed ``rewards`` structure is
    ``"default"``: PRISM's rewards are costs or rewards as the query says): state, state-action and transition rewards are summed per pair, the
    transition rewards as their expectation :math:`\sum_{s'} P(s'|s,a) R(s, a, s')`.
    PRISM's rewards are collected in the state left, so Storm's
    ``R{"r"}min=? [F "goal"]`` is ``solve(m, Objective({"r": 1.0}), until="goal")``.
    The adapter keeps the names and signs; the objective's ``sense`` says which. Each label becomes a state mask in
    ``m.labels``. The start is the initial state, or the uniform law on several. Actions
    are the choices' labels where the model has a choice labelling that tells a state's
    choices apart, else the choice's index within its state (``"0"``, ``"1"``, ...).
    stormpy exposes the matrix row by row only, so reading it costs a Python step per
    transition (about 10 us: 0.1 s for 10,000 transitions).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from secopt.base import validate
from secopt.base.errors import InputError

__all__ = [
    "mdptoolbox_arrays",
    "quantecon_pairs",
    "gymnasium_pairs",
    "storm_pairs",
    "TERMINAL_RULES",
]

#: how :func:`gymnasium_pairs` reads a terminated transition (module docstring)
TERMINAL_RULES = ("absorb", "restart")


def _matrices(P, name: str) -> list:
    """The ``A`` per-action matrices of a pymdptoolbox ``P`` or ``R`` (dense ``(A, S, S)``,
    or a sequence / object array of matrices)."""
    if isinstance(P, np.ndarray) and P.dtype != object:
        if P.ndim != 3:
            raise InputError(f"{name} must have shape (A, S, S), found shape {P.shape}")
        return list(P)
    if isinstance(P, (list, tuple, np.ndarray)) and len(P) > 0:
        return [M if sp.issparse(M) else np.asarray(M, dtype=float) for M in P]
    raise InputError(
        f"{name} must be an (A, S, S) array or a sequence of A (S, S) matrices, found "
        f"{validate.describe(P)}"
    )


def mdptoolbox_arrays(P, R) -> tuple[list, np.ndarray]:
    """``(matrices, reward[s, a])`` of pymdptoolbox's ``(P, R)`` (module docstring).

    Examples
    --------
    pymdptoolbox's ``example.small()``:

    >>> P = [[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]]
    >>> mats, reward = mdptoolbox_arrays(np.array(P), np.array([[5, 10], [-1, 2]]))
    >>> reward.tolist()
    [[5.0, 10.0], [-1.0, 2.0]]
    """
    mats = _matrices(P, "P")
    A, S = len(mats), mats[0].shape[0]
    for a, M in enumerate(mats):
        if M.shape != (S, S):
            raise InputError(f"P[{a}] must have shape ({S}, {S}), found {M.shape}")
    if (
        (isinstance(R, np.ndarray) and R.dtype != object and R.ndim == 3)
        or (isinstance(R, (list, tuple)) and len(R) == A and np.ndim(R[0]) == 2)
        or (isinstance(R, np.ndarray) and R.dtype == object)
    ):
        Rm = _matrices(R, "R")
        if len(Rm) != A:
            raise InputError(f"R must hold {A} matrices (one per action), found {len(Rm)}")
        reward = np.empty((S, A))
        for a in range(A):
            if Rm[a].shape != (S, S):
                raise InputError(f"R[{a}] must have shape ({S}, {S}), found {Rm[a].shape}")
            prod = sp.csr_array(mats[a]).multiply(sp.csr_array(Rm[a]))
            reward[:, a] = np.asarray(prod.sum(axis=1)).ravel()
        return mats, reward
    R = validate.array(R, "R")
    if R.shape == (S,):
        return mats, np.repeat(R[:, None], A, axis=1)
    if R.shape == (S, A):
        return mats, R
    raise InputError(f"R must have shape ({S},), ({S}, {A}) or ({A}, {S}, {S}), found {R.shape}")


def quantecon_pairs(ddp) -> tuple:
    """``(s_indices, a_indices, Q[l, s'], reward[l])`` of a QuantEcon ``DiscreteDP``, its
    inadmissible (``-inf``) pairs dropped (module docstring)."""
    for attr in ("R", "Q", "_sa_pair"):
        if not hasattr(ddp, attr):
            raise InputError(
                "ddp must be a quantecon.markov.DiscreteDP (R, Q and its state-action "
                f"flag), found {validate.describe(ddp)} without {attr!r}"
            )
    R = np.asarray(ddp.R, dtype=float)
    if ddp._sa_pair:
        s_idx, a_idx = np.asarray(ddp.s_indices), np.asarray(ddp.a_indices)
        Q = sp.csr_array(ddp.Q) if sp.issparse(ddp.Q) else sp.csr_array(np.asarray(ddp.Q))
    else:
        S, A = R.shape
        s_idx, a_idx = np.divmod(np.arange(S * A), A)
        Q = sp.csr_array(np.asarray(ddp.Q, dtype=float).reshape(S * A, -1))
        R = R.ravel()
    keep = R > -np.inf
    if np.any(np.isnan(R)) or np.any(R == np.inf):
        raise InputError("ddp.R must be finite or -inf (an inadmissible action), found nan or inf")
    rows = np.flatnonzero(keep)
    return s_idx[rows], a_idx[rows], Q[rows], R[rows]


def gymnasium_pairs(env, terminal: str = "absorb") -> dict:
    """:meth:`MDP.from_pairs`' arguments (``s_indices, a_indices, P, costs, start,
    actions, labels``) of a gymnasium toy-text environment (module docstring): the metric
    ``"reward"``, the label ``"terminated"`` on the absorbing state.

    Examples
    --------
    A stand-in with gymnasium's ``P``: from state 0, action 0 stays, action 1 reaches a
    goal (reward 1) and terminates; the added absorbing state is state 2.

    >>> class Env:
    ...     P = {0: {0: [(1.0, 0, 0.0, False)], 1: [(1.0, 1, 1.0, True)]},
    ...          1: {0: [(1.0, 1, 0.0, True)], 1: [(1.0, 1, 0.0, True)]}}
    ...     initial_state_distrib = np.array([1.0, 0.0])
    ...     unwrapped = property(lambda self: self)
    >>> fields = gymnasium_pairs(Env())
    >>> fields["P"].toarray().tolist()[1], fields["costs"]["reward"].tolist()
    ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    >>> fields["actions"], fields["labels"]
    (('0', '1'), {'terminated': [2]})
    """
    if terminal not in TERMINAL_RULES:
        raise InputError(
            f"terminal must be one of {', '.join(map(repr, TERMINAL_RULES))}, found "
            f"{validate.describe(terminal)}"
        )
    base = getattr(env, "unwrapped", env)
    table = getattr(base, "P", None)
    if not isinstance(table, dict) or not table:
        raise InputError(
            "env must be a gymnasium environment with a finite transition table "
            f"env.unwrapped.P (toy-text: FrozenLake, Taxi, CliffWalking), found "
            f"{type(base).__name__} without one"
        )
    S = len(table)
    if sorted(table) != list(range(S)):
        raise InputError(f"env.unwrapped.P must have the states 0..{S - 1} as keys")
    initial = getattr(base, "initial_state_distrib", None)
    if initial is None:
        raise InputError(
            "env.unwrapped has no initial_state_distrib, so the start is unknown; build the "
            "model with MDP.from_pairs and give start="
        )
    initial = validate.array(initial, "env.unwrapped.initial_state_distrib", shape=(S,))
    absorb = terminal == "absorb"
    n = S + 1 if absorb else S
    s_list, a_list, rows, cols, probs, rewards = [], [], [], [], [], []
    pair = 0
    for s in range(S):
        for a in sorted(table[s]):
            entries = table[s][a]
            reward = 0.0
            for p, nxt, r, done in entries:
                reward += p * r
                if done and absorb:
                    rows.append(pair), cols.append(S), probs.append(p)
                elif done:
                    mass = np.flatnonzero(initial)
                    rows.extend([pair] * mass.size), cols.extend(mass)
                    probs.extend(p * initial[mass])
                else:
                    rows.append(pair), cols.append(nxt), probs.append(p)
            s_list.append(s), a_list.append(a), rewards.append(reward)
            pair += 1
    if absorb:
        for a in sorted(table[S - 1]):  # the absorbing state takes every action, reward 0
            s_list.append(S), a_list.append(a), rewards.append(0.0)
            rows.append(pair), cols.append(S), probs.append(1.0)
            pair += 1
    # duplicate successors are summed (COO -> CSR adds them)
    P = sp.csr_array((np.asarray(probs, dtype=float), (rows, cols)), shape=(pair, n))
    start = np.zeros(n)
    start[:S] = initial
    a_idx = np.asarray(a_list)
    return {
        "s_indices": np.asarray(s_list),
        "a_indices": a_idx,
        "P": P,
        "costs": {"reward": np.asarray(rewards)},
        "start": start,
        "actions": tuple(str(a) for a in range(int(a_idx.max()) + 1)),
        "labels": {"terminated": [n - 1]} if absorb else {},
    }


def storm_pairs(model) -> dict:
    """:meth:`MDP.from_pairs`' arguments (``s_indices, a_indices, P, costs, labels, start,
    actions``) of a stormpy sparse MDP or DTMC (module docstring): a metric per reward model.

    Examples
    --------
    >>> import stormpy, stormpy.examples.files as files                # doctest: +SKIP
    >>> prog = stormpy.parse_prism_program(files.prism_mdp_coin_2_2)   # doctest: +SKIP
    >>> f = storm_pairs(stormpy.build_model(prog))                     # doctest: +SKIP
    >>> f["P"].shape, sorted(f["costs"]), f["labels"]["finished"].sum()  # doctest: +SKIP
    ((400, 272), ['steps'], 16)
    """
    matrix = getattr(model, "transition_matrix", None)
    kind = str(getattr(model, "model_type", "")).rsplit(".", 1)[-1]
    if matrix is None or kind not in ("MDP", "DTMC"):
        raise InputError(
            "model must be a stormpy sparse MDP or DTMC (stormpy.build_model of a PRISM or "
            f"JANI program), found {type(model).__name__}" + (f" of type {kind}" if kind else "")
        )
    S, rows = int(model.nr_states), int(matrix.nr_rows)
    if kind == "MDP":
        starts = np.asarray(list(model.nondeterministic_choice_indices), dtype=np.int64)
    else:
        starts = np.arange(S + 1, dtype=np.int64)
    s_idx = np.repeat(np.arange(S), np.diff(starts))
    local = np.arange(rows) - starts[s_idx]
    P = _storm_matrix(matrix, rows, S)
    metrics = {}
    for name, rm in model.reward_models.items():
        r = np.zeros(rows)
        if rm.has_state_rewards:
            r += np.asarray(list(rm.state_rewards), dtype=float)[s_idx]
        if rm.has_state_action_rewards:
            r += np.asarray(list(rm.state_action_rewards), dtype=float)
        if rm.has_transition_rewards:
            R = _storm_matrix(rm.transition_rewards, rows, S)
            r += np.asarray(P.multiply(R).sum(axis=1)).ravel()
        metrics[name or "default"] = r
    labels = {name: _storm_states(model.labeling.get_states(name), S)
              for name in sorted(model.labeling.get_labels())}  # fmt: skip
    initial = _storm_states(model.initial_states, S)
    start = initial / initial.sum() if initial.sum() > 1 else int(np.argmax(initial))
    names = _storm_choice_names(model, s_idx, rows)
    if names is None:
        actions = tuple(str(a) for a in range(int(local.max()) + 1))
        a_idx = local
    else:
        actions = tuple(sorted(set(names)))
        a_idx = np.searchsorted(actions, names)
    return {"s_indices": s_idx, "a_indices": a_idx, "P": P, "costs": metrics,
            "labels": labels, "start": start, "actions": actions}  # fmt: skip


def _storm_matrix(matrix, rows: int, S: int) -> sp.csr_array:
    """A stormpy sparse matrix as CSR (row by row: stormpy exposes nothing faster)."""
    indptr, cols, vals = [0], [], []
    for r in range(rows):
        for entry in matrix.get_row(r):
            cols.append(entry.column)
            vals.append(float(entry.value))
        indptr.append(len(cols))
    return sp.csr_array((np.asarray(vals, dtype=float), np.asarray(cols, dtype=np.int64),
                         np.asarray(indptr, dtype=np.int64)), shape=(rows, S))  # fmt: skip


def _storm_states(bits, S: int) -> np.ndarray:
    mask = np.zeros(S, dtype=bool)
    mask[np.fromiter((int(i) for i in bits), dtype=np.int64)] = True
    return mask


def _storm_choice_names(model, s_idx: np.ndarray, rows: int) -> list[str] | None:
    """Each choice's labels joined by ``+``, where they tell every state's choices apart."""
    if not model.has_choice_labeling():
        return None
    labelling = model.choice_labeling
    names = ["+".join(sorted(labelling.get_labels_of_choice(r))) for r in range(rows)]
    pairs = set(zip(s_idx.tolist(), names, strict=True))
    if "" in names or len(pairs) != rows:
        return None
    return names
