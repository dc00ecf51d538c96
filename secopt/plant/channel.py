"""Packet-dropping links: reception probability λ and eavesdrop probability λ_e.

``γ_k ~ Bernoulli(λ)`` (remote estimator receives) and ``γ_{e,k} ~ Bernoulli(λ_e)``
(eavesdropper overhears) are i.i.d. and mutually independent (Section II).
"""

from __future__ import annotations

import dataclasses
import math

from secopt.base.errors import InputError

__all__ = ["Channel"]


def _probability(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number in (0, 1), found {value!r}")
    v = float(value)
    if not (math.isfinite(v) and 0.0 < v < 1.0):
        raise InputError(f"{name} must be in (0, 1), found {value!r}")
    return v


@dataclasses.dataclass(frozen=True)
class Channel:
    """Reception probability ``reception`` (λ) and eavesdrop probability ``eavesdrop`` (λ_e).

    Examples
    --------
    >>> Channel(reception=0.6, eavesdrop=0.6)
    Channel(reception=0.6, eavesdrop=0.6)
    """

    reception: float
    eavesdrop: float

    def __post_init__(self):
        object.__setattr__(self, "reception", _probability("channel.reception", self.reception))
        object.__setattr__(self, "eavesdrop", _probability("channel.eavesdrop", self.eavesdrop))
