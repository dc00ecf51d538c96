r"""Markov-modulated links with power levels (docs/conventions.md, "Markov channels").

Channel state
    :math:`c_k \in \{0, \dots, M-1\}` is a Markov chain with row-stochastic transition
    matrix :math:`T`, :math:`T_{ij} = \Pr(c_{k+1} = j \mid c_k = i)`. In slot :math:`k`,
    given :math:`c_k` and the action :math:`u_k = \ell`, the receiver gets the packet with
    probability :math:`\lambda(\ell, c_k)` and the eavesdropper with probability
    :math:`\lambda_e(\ell, c_k)`, independently given :math:`c_k`. Action 0 waits
    (:math:`\lambda = \lambda_e = 0`); action :math:`\ell \ge 1` transmits at power level
    :math:`\ell` with power :math:`p_\ell`. An i.i.d. link is the one-state chain
    :math:`T = [1]`.

What the sensor knows (``observed``)
    ``"current"``: :math:`c_k` before deciding :math:`u_k`; ``"previous"``: only
    :math:`c_{k-1}`. The decision state holds the *observed* channel state :math:`o`. With
    :math:`D` the law of the slot's channel given :math:`o` and :math:`E` the law of the next
    observed state given the slot's channel,

    * ``current``: :math:`D = I`, :math:`E = T`;
    * ``previous``: :math:`D = T`, :math:`E = I`,

    so the slot's outcome :math:`(r, e)` (receiver, eavesdropper success) and the next
    observed state :math:`o'` have probability
    :math:`\big(D\, \mathrm{diag}(p_{re}(\ell, \cdot))\, E\big)_{o o'}`.

Stability (Liu, Quevedo, Li, Johansson and Vucetic, IEEE TAC 2022)
    The receiver's counter survives a slot (no reception) with the *failure kernel*
    :math:`F_\ell = D\, \mathrm{diag}(1 - \lambda(\ell(o), \cdot))\, E` of a level rule
    :math:`\ell(o)` (row :math:`o` uses level :math:`\ell(o)`), so
    :math:`\Pr(\text{no reception for } m \text{ slots}) \sim \rho(F_\ell)^m` and
    :math:`\mathrm{tr} f^m(\bar P) \sim \rho(A)^{2m}`. Some policy keeps
    :math:`E[\mathrm{tr}\,P_{k|k}]` bounded iff

    .. math:: \rho(A)^2 \, \min_{\ell(\cdot)} \rho(F_\ell) < 1 ,

    the minimum over the rules that transmit in every slot (the rows of the kernels vary
    independently, so the lower spectral radius of the family is attained by one rule,
    Blondel and Nesterov, SIAM J. Matrix Anal. Appl. 2009). For one channel state it is
    eq. (13) (stability_condition): :math:`(1-\lambda)\rho(A)^2 < 1`. The same holds for the
    eavesdropper with :math:`\lambda_e` in place of :math:`\lambda`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from secopt.base import validate
from secopt.base.errors import InputError
from secopt.plant.channel import Channel

__all__ = ["MarkovChannel", "OBSERVED", "MAX_LEVEL_RULES"]

#: what the sensor knows of the channel state when it decides
OBSERVED = ("current", "previous")

#: largest number of level rules enumerated for the lower spectral radius
MAX_LEVEL_RULES = 1 << 16


def _powers(value) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)):
        raise InputError(f"power.levels must be a list of powers, found {value!r}")
    try:
        powers = tuple(value)
    except TypeError:
        raise InputError(
            f"power.levels must be a list of powers, found {validate.describe(value)}"
        ) from None
    if not powers:
        raise InputError("power.levels must have at least one level, found []")
    return tuple(
        validate.real(p, f"power.levels[{i}]", minimum=0.0, strict_min=True)
        for i, p in enumerate(powers)
    )


@dataclasses.dataclass(frozen=True, eq=False)
class MarkovChannel:
    r"""A Markov-modulated link, optionally with power levels (module docstring).

    Parameters
    ----------
    transition : (M, M) array_like
        Row-stochastic channel transition matrix ``P(next | current)``.
    reception, eavesdrop : array_like
        :math:`\lambda` and :math:`\lambda_e`: ``(M,)`` per channel state for one level, or
        ``(L, M)`` per ``[level][channel state]``; a scalar is the same in every state.
    states : sequence of str, optional
        Channel state names (default ``"0"``, ``"1"``, ...).
    observed : ``"current"`` or ``"previous"``
        What the sensor knows of the channel state when it decides.
    powers : sequence of float, optional
        Power of each level (``L`` entries, > 0). With powers the model has the metric
        ``energy`` (expected power per step); without, one level and no energy metric.
    initial : str, optional
        Observed channel state at the start (default the first state).

    Examples
    --------
    >>> ge = MarkovChannel([[0.9, 0.1], [0.3, 0.7]], reception=[0.95, 0.2],
    ...                    eavesdrop=0.5, states=["good", "bad"])
    >>> ge.n_states, ge.n_levels, ge.stationary().round(3).tolist()
    (2, 1, [0.75, 0.25])
    """

    transition: np.ndarray
    reception: np.ndarray
    eavesdrop: np.ndarray
    states: tuple[str, ...] | None = None
    observed: str = "current"
    powers: tuple[float, ...] | None = None
    initial: str | None = None

    def __post_init__(self):
        given = None if self.states is None or isinstance(self.states, str) else len(self.states)
        T = validate.stochastic(self.transition, "channel.transition", given)
        M = T.shape[0]
        T.setflags(write=False)
        object.__setattr__(self, "transition", T)
        states = tuple(str(i) for i in range(M)) if self.states is None else self.states
        if isinstance(states, str) or not all(isinstance(s, str) and s for s in states):
            raise InputError(
                f"channel.states must be a list of non-empty names, found {validate.describe(states)}"
            )
        states = tuple(states)
        if len(states) != M:
            raise InputError(
                f"channel.states must have {M} names (one per row of channel.transition), "
                f"found {len(states)}"
            )
        if len(set(states)) != M:
            raise InputError(f"channel.states must be distinct, found {list(states)}")
        object.__setattr__(self, "states", states)
        validate.choice(self.observed, "channel.observed", OBSERVED)
        if self.powers is None:
            L, where = 1, "channel"
        else:
            object.__setattr__(self, "powers", _powers(self.powers))
            L, where = len(self.powers), "power"
        layout = (
            "[level][channel state]" if L > 1 or self.powers is not None else "per channel state"
        )
        for attr, key in (("reception", "reception"), ("eavesdrop", "eavesdrop")):
            arr = validate.probabilities(getattr(self, attr), f"{where}.{key}", (L, M), layout)
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        if self.initial is None:
            object.__setattr__(self, "initial", states[0])
        else:
            validate.choice(self.initial, "channel.initial", states)

    # ------------------------------------------------------------ construction
    @classmethod
    def iid(cls, reception, eavesdrop=None, powers=None) -> MarkovChannel:
        """The one-state chain of an i.i.d. link: a :class:`Channel`, or per-level
        ``reception`` and ``eavesdrop`` lists (``[power]`` on an i.i.d. link).

        Examples
        --------
        >>> MarkovChannel.iid(Channel(0.6, 0.5)).reception.tolist()
        [[0.6]]
        >>> MarkovChannel.iid([0.6, 0.9], [0.3, 0.5], powers=[1, 2]).effective()[:, 0].tolist()
        [0.0, 0.6, 0.9]
        """
        if isinstance(reception, Channel):
            reception, eavesdrop = reception.reception, reception.eavesdrop
        if powers is not None:
            powers = _powers(powers)
        L = 1 if powers is None else len(powers)
        where = "channel" if powers is None else "power"
        cols = []
        for key, value in (("reception", reception), ("eavesdrop", eavesdrop)):
            try:
                arr = np.atleast_1d(np.array(value, dtype=float))
            except (TypeError, ValueError):
                arr = None
            if arr is None or arr.shape != (L,):
                raise InputError(
                    f"{where}.{key} must have {L} entr{'y' if L == 1 else 'ies'} (one per level) "
                    f"on an i.i.d. link, found {validate.describe(value)} (per-state values "
                    "need channel.transition)"
                )
            cols.append(
                validate.probabilities(arr.reshape(L, 1), f"{where}.{key}", (L, 1), "per level")
            )
        return cls([[1.0]], cols[0], cols[1], states=("iid",), powers=powers)

    @classmethod
    def product(
        cls,
        receiver: tuple,
        eavesdropper: tuple,
        observed: str = "current",
        powers=None,
        initial: str | None = None,
    ) -> MarkovChannel:
        """Independent receiver and eavesdropper chains, combined into their product.

        Parameters
        ----------
        receiver, eavesdropper : tuple ``(states, transition, probabilities)``
            Each link's state names, transition matrix and success probabilities
            (``(M_r,)`` or ``(L, M_r)``; ``(M_e,)`` or ``(L, M_e)``).

        The product state ``(i, j)`` is named ``"i|j"`` and has index ``i M_e + j``.

        Examples
        --------
        >>> ch = MarkovChannel.product((["g", "b"], [[0.9, 0.1], [0.3, 0.7]], [0.9, 0.2]),
        ...                            (["near"], [[1.0]], [0.4]))
        >>> ch.states, ch.eavesdrop.tolist()
        (('g|near', 'b|near'), [[0.4, 0.4]])
        """
        parts = []
        for name, link in (("receiver", receiver), ("eavesdropper", eavesdropper)):
            if not isinstance(link, (tuple, list)) or len(link) != 3:
                raise InputError(
                    f"channel.{name} must be (states, transition, probabilities), found "
                    f"{validate.describe(link)}"
                )
            states, T, probs = link
            T = validate.stochastic(T, f"channel.{name}.transition")
            M = T.shape[0]
            if states is None:
                states = [str(i) for i in range(M)]
            if isinstance(states, str) or len(states) != M:
                raise InputError(
                    f"channel.{name}.states must have {M} names, found {validate.describe(states)}"
                )
            L = 1 if powers is None else len(tuple(powers))
            key = "reception" if name == "receiver" else "eavesdrop"
            where = f"channel.{name}.{key}" if powers is None else f"power.{key}"
            layout = f"[level][{name} state]" if powers is not None else f"per {name} state"
            parts.append((list(states), T, validate.probabilities(probs, where, (L, M), layout)))
        (sr, Tr, lr), (se, Te, le) = parts
        Mr, Me = len(sr), len(se)
        return cls(
            np.kron(Tr, Te),
            np.repeat(lr, Me, axis=1),
            np.tile(le, (1, Mr)),
            states=tuple(f"{a}|{b}" for a in sr for b in se),
            observed=observed,
            powers=powers,
            initial=initial,
        )

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        """``M``, the number of channel states."""
        return self.transition.shape[0]

    @property
    def n_levels(self) -> int:
        """``L``, the number of transmit levels."""
        return self.reception.shape[0]

    @property
    def has_energy(self) -> bool:
        """Whether the model has the metric ``energy`` (powers were given)."""
        return self.powers is not None

    @property
    def power(self) -> np.ndarray:
        """Power of each action ``(0, p_1, ..., p_L)`` (``p = 1`` without powers)."""
        p = (1.0,) * self.n_levels if self.powers is None else self.powers
        return np.array((0.0, *p))

    @property
    def initial_index(self) -> int:
        return self.states.index(self.initial)

    @property
    def action_names(self) -> tuple[str, ...]:
        """``("wait", "transmit")`` for one level, else ``("wait", "level 1", ...)``."""
        if self.n_levels == 1:
            return ("wait", "transmit")
        return ("wait",) + tuple(f"level {i}" for i in range(1, self.n_levels + 1))

    def stationary(self) -> np.ndarray:
        """A stationary law of the channel chain (the least-squares one if not unique)."""
        M = self.n_states
        A = np.vstack([self.transition.T - np.eye(M), np.ones((1, M))])
        b = np.r_[np.zeros(M), 1.0]
        pi = np.linalg.lstsq(A, b, rcond=None)[0]
        return np.clip(pi, 0.0, None) / np.clip(pi, 0.0, None).sum()

    # ------------------------------------------------------------- the slot law
    @property
    def slot_law(self) -> np.ndarray:
        """``D``: law of the slot's channel state given the observed state (module docstring)."""
        return np.eye(self.n_states) if self.observed == "current" else self.transition

    @property
    def next_law(self) -> np.ndarray:
        """``E``: law of the next observed state given the slot's channel state."""
        return self.transition if self.observed == "current" else np.eye(self.n_states)

    def effective(self, which: str = "reception") -> np.ndarray:
        r"""``(L + 1, M)``: success probability of each action given the observed state,
        :math:`\bar\lambda(\ell, o) = \sum_c D_{oc} \lambda(\ell, c)` (row 0, waiting, is 0)."""
        probs = self.reception if which == "reception" else self.eavesdrop
        return np.vstack([np.zeros(self.n_states), probs @ self.slot_law.T])

    def outcome_kernels(self, level: int) -> np.ndarray:
        """``(4, M, M)``: for transmitting at ``level`` (1-based), the kernels
        ``D diag(p_re) E`` of the outcomes ``(r, e) = (1,1), (1,0), (0,1), (0,0)``."""
        lam, lam_e = self.reception[level - 1], self.eavesdrop[level - 1]
        D, E = self.slot_law, self.next_law
        out = np.empty((4, self.n_states, self.n_states))
        for i, (r, e) in enumerate(((1, 1), (1, 0), (0, 1), (0, 0))):
            p = (lam if r else 1 - lam) * (lam_e if e else 1 - lam_e)
            out[i] = (D * p) @ E
        return out

    # ------------------------------------------------------------- stability
    def failure_kernel(self, rule, which: str = "reception") -> np.ndarray:
        r""":math:`F_\ell = D\,\mathrm{diag}(1-\lambda(\ell(o), \cdot))\,E` row by row, for
        the level rule ``rule[o]`` (1-based levels)."""
        probs = self.reception if which == "reception" else self.eavesdrop
        D, E = self.slot_law, self.next_law
        rows = [(D[o] * (1.0 - probs[rule[o] - 1])) @ E for o in range(self.n_states)]
        return np.array(rows)

    def closed_classes(self) -> list[np.ndarray]:
        """The closed communicating classes of the channel chain reachable from ``initial``
        (where the long-run averages live)."""
        return self.reachable_classes(closed_only=True)

    def reachable_classes(self, closed_only: bool = False) -> list[np.ndarray]:
        """The communicating classes of the channel chain reachable from ``initial``,
        transient ones included unless ``closed_only``."""
        G = sp.csr_array(self.transition > 0)
        n_comp, label = csg.connected_components(G, directed=True, connection="strong")
        reach = np.zeros(self.n_states, dtype=bool)
        reach[
            csg.breadth_first_order(G, self.initial_index, directed=True, return_predecessors=False)
        ] = True
        out = []
        for k in range(n_comp):
            members = np.flatnonzero(label == k)
            leaves = np.any(self.transition[np.ix_(members, np.flatnonzero(label != k))] > 0)
            if reach[members[0]] and not (leaves and closed_only):
                out.append(members)
        return out

    def failure_radius(self, which: str = "reception") -> tuple[float, tuple[int, ...]]:
        r"""``(min_ℓ ρ(F_ℓ), ℓ)``: the lower spectral radius of the failure kernels and a rule
        attaining it (module docstring), the largest over the communicating classes of the
        chain reachable from ``initial``, transient ones included: while the link stays in
        a transient class and fails, the covariance grows like :math:`\rho(A)^{2k}` with
        probability :math:`\rho(F)^k`, so :math:`\rho(A)^2 \rho(F) \ge 1` there makes
        :math:`E[\mathrm{tr}\,P_k]` unbounded even though the class is left for good.
        Within a class the rows vary independently: a level whose failure row is entrywise
        smallest is taken directly; otherwise the undominated rules are enumerated (once)."""
        kept = self.__dict__.setdefault("_kept_failure_radius", {})
        return kept[which] if which in kept else kept.setdefault(which, self._failure_radius(which))

    def _failure_radius(self, which: str) -> tuple[float, tuple[int, ...]]:
        """:meth:`failure_radius`, computed."""
        probs = self.reception if which == "reception" else self.eavesdrop
        M, L = self.n_states, self.n_levels
        D = self.slot_law
        # per observed state, the levels not dominated by another one
        options = []
        for o in range(M):
            fail = 1.0 - probs  # (L, M): failure probability per level and slot state
            support = D[o] > 0
            keep = []
            for a in range(L):
                dominated = any(
                    np.all(fail[b, support] <= fail[a, support])
                    and np.any(fail[b, support] < fail[a, support])
                    for b in range(L)
                )
                if not dominated and not any(
                    np.array_equal(fail[b, support], fail[a, support]) for b in keep
                ):
                    keep.append(a)
            options.append([a + 1 for a in keep])
        rule = [opts[0] for opts in options]
        worst = 0.0
        for members in self.reachable_classes():
            count = math.prod(len(options[o]) for o in members)
            if count > MAX_LEVEL_RULES:
                raise InputError(
                    f"the stability condition needs {count:,} level rules compared (limit "
                    f"{MAX_LEVEL_RULES:,}): power levels whose reception neither dominates the "
                    "other in some channel states; reduce the levels or the channel states"
                )
            best, best_rule = math.inf, None
            for choice in itertools.product(*(options[o] for o in members)):
                trial = list(rule)
                for o, level in zip(members, choice, strict=True):
                    trial[o] = level
                F = self.failure_kernel(trial, which)[np.ix_(members, members)]
                rho = float(np.max(np.abs(np.linalg.eigvals(F))))
                if rho < best:
                    best, best_rule = rho, trial
            rule = best_rule
            worst = max(worst, best)
        return worst, tuple(int(v) for v in rule)

    def best_levels(self, which: str = "reception") -> np.ndarray:
        """Per observed state, the level (1-based) with the largest effective success
        probability (ties: the lowest level)."""
        eff = self.effective(which)[1:]
        return np.argmax(eff, axis=0) + 1

    def describe(self) -> str:
        """One line: states, observation and levels."""
        plain = self.n_levels == 1 and self.powers is None
        lv = "" if plain else f", {self.n_levels} power level(s)"
        return f"Markov channel with states {', '.join(self.states)} (observed {self.observed}){lv}"
