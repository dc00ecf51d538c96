"""The layout of a model's states: named coordinates on a rectangular grid.

:class:`StateLayout` owns the state coordinates: every state index is a point of a
rectangular grid of named coordinates (``(n, n_e)``, ``(n, belief)``, ``("state",)`` ...) in
C order, and every report, JSON field and plot goes through it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from functools import cached_property, lru_cache

import numpy as np

from secopt.base import validate
from secopt.base.errors import InputError

__all__ = ["StateLayout", "plain_layout"]


@dataclasses.dataclass(frozen=True, eq=False)
class StateLayout:
    """Named coordinates of the states: state ``s`` is ``np.unravel_index(s, shape)``.

    Parameters
    ----------
    names : tuple of str
        Coordinate names, e.g. ``("n", "n_e")``.
    shape : tuple of int
        Extent of each coordinate; ``prod(shape)`` is the number of states.
    value_labels : mapping, optional
        Coordinate name -> function rendering a value (e.g. a belief index as its
        decision history); other coordinates render as integers.

    Examples
    --------
    >>> lay = StateLayout(("n", "n_e"), (3, 3))
    >>> lay.index(n=1, n_e=2), lay.label(5)
    (5, '(n, n_e) = (1, 2)')
    """

    names: tuple[str, ...]
    shape: tuple[int, ...]
    value_labels: Mapping[str, Callable[[int], str]] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "shape", tuple(int(e) for e in self.shape))
        if len(self.names) != len(self.shape) or not self.names:
            raise InputError(
                f"StateLayout needs one extent per coordinate, found names {self.names} "
                f"and shape {self.shape}"
            )
        if min(self.shape) < 1:
            raise InputError(f"StateLayout extents must be >= 1, found {self.shape}")
        if math.prod(self.shape) > 2**62:
            raise InputError(
                f"StateLayout shape {self.shape} has {math.prod(self.shape):.3g} states, more "
                "than any model can hold"
            )
        unknown = set(self.value_labels) - set(self.names)
        if unknown:
            raise InputError(
                f"StateLayout.value_labels names unknown coordinates {sorted(unknown)}"
            )

    @property
    def n_states(self) -> int:
        return math.prod(self.shape)

    @cached_property
    def _coords(self) -> dict[str, np.ndarray]:
        grids = np.unravel_index(np.arange(self.n_states), self.shape)
        out = {}
        for name, g in zip(self.names, grids, strict=True):
            g.setflags(write=False)
            out[name] = g
        return out

    def coordinate(self, name: str) -> np.ndarray:
        """Value of coordinate ``name`` at every state, shape ``(S,)``."""
        if name not in self._coords:
            raise InputError(f"coordinate must be one of {', '.join(self.names)}, found {name!r}")
        return self._coords[name]

    def coordinates(self, s: int) -> dict[str, int]:
        """``{name: value}`` of state ``s``."""
        s = validate.integer(s, "state", minimum=0, maximum=self.n_states - 1)
        return {n: int(v) for n, v in zip(self.names, np.unravel_index(s, self.shape), strict=True)}

    def index(self, **coords: int) -> int:
        """State index of the given coordinates (all must be given)."""
        if set(coords) != set(self.names):
            raise InputError(
                f"index needs coordinates {', '.join(self.names)}, found {sorted(coords)}"
            )
        return int(np.ravel_multi_index(tuple(coords[n] for n in self.names), self.shape))

    def clipped(self, larger: StateLayout) -> np.ndarray:
        """For each state of ``larger`` (the same coordinates, each range at least this
        one's), the index here of the state with its coordinates clipped to this layout's
        ranges: how a truncated model's states stand for a larger truncation's.

        Examples
        --------
        >>> StateLayout(("n",), (3,)).clipped(StateLayout(("n",), (5,))).tolist()
        [0, 1, 2, 2, 2]
        """
        if larger.names != self.names:
            raise InputError(f"larger must have the coordinates {self.names}, found {larger.names}")
        coords = [
            np.minimum(larger.coordinate(name), size - 1)
            for name, size in zip(self.names, self.shape, strict=True)
        ]
        return np.ravel_multi_index(coords, self.shape)

    def value_label(self, name: str, value: int) -> str:
        """Rendering of one coordinate value (``value_labels`` or the integer)."""
        f = self.value_labels.get(name)
        return f(int(value)) if f is not None else str(int(value))

    def label(self, s: int) -> str:
        """``"(n, n_e) = (1, 2)"``: the state's coordinates, rendered (``"state 3"`` for a
        one-coordinate layout)."""
        c = self.coordinates(s)
        if len(c) == 1:
            ((name, v),) = c.items()
            return f"{name} {self.value_label(name, v)}"
        vals = ", ".join(self.value_label(n, v) for n, v in c.items())
        return f"({', '.join(self.names)}) = ({vals})"

    def grid(self, values: np.ndarray) -> np.ndarray:
        """Per-state ``values`` (first axis ``S``) reshaped to ``shape`` (+ trailing axes)."""
        values = np.asarray(values)
        if values.shape[:1] != (self.n_states,):
            raise InputError(
                f"values must have {self.n_states} rows (one per state), found shape {values.shape}"
            )
        return values.reshape(self.shape + values.shape[1:])


@lru_cache(maxsize=256)
def plain_layout(n_states: int) -> StateLayout:
    """The default layout of ``n_states`` states, one coordinate ``"state"``: one shared
    object per size (a layout is immutable; building and checking one is a tenth of a
    small model's build).

    Examples
    --------
    >>> plain_layout(3).names, plain_layout(3).shape, plain_layout(3) is plain_layout(3)
    (('state',), (3,), True)
    """
    return StateLayout(("state",), (n_states,))
