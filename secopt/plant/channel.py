"""Packet-dropping links: reception probability λ and eavesdrop probability λ_e.

``γ_k ~ Bernoulli(λ)`` (remote estimator receives) and ``γ_{e,k} ~ Bernoulli(λ_e)``
(eavesdropper overhears) are i.i.d. and mutually independent (Section II).
"""

from __future__ import annotations

import dataclasses

from secopt.base import validate

__all__ = ["Channel"]


@dataclasses.dataclass(frozen=True)
class Channel:
    """Reception probability ``reception`` (λ) and eavesdrop probability ``eavesdrop`` (λ_e).

    Examples
    --------
    >>> Channel(reception=0.6, eavesdrop=0.5)
    Channel(reception=0.6, eavesdrop=0.5)
    """

    reception: float
    eavesdrop: float

    def __post_init__(self):
        object.__setattr__(
            self, "reception", validate.probability(self.reception, "channel.reception")
        )
        object.__setattr__(
            self, "eavesdrop", validate.probability(self.eavesdrop, "channel.eavesdrop")
        )
