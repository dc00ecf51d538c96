"""Size checks made before anything large is built (memory estimates and limits).

Each check estimates what a request needs and refuses it with the figure, naming the
argument or key, before any allocation.
"""

from __future__ import annotations

from secopt.base.errors import InputError

__all__ = ["dp_size", "MAX_DP_BYTES"]

#: the largest memory a finite-horizon DP may allocate (values, gaps, distributions)
MAX_DP_BYTES = 4 << 30


def dp_size(K: int, S: int, where: str = "model.horizon") -> None:
    """Refuse backward induction over ``K`` stages and ``S`` states whose tables exceed
    :data:`MAX_DP_BYTES`, before anything is built: the values ``(K+1, S)``, the gaps and
    the forward distributions ``(K, S)`` in float64 and the decisions in int8 (about 25
    bytes per stage and state).

    Examples
    --------
    >>> dp_size(1255, 1256**2)
    Traceback (most recent call last):
    ...
    secopt.base.errors.InputError: model.horizon = 1255 on 1,577,536 states needs 46.1 GiB for the DP tables (limit 4 GiB); use a shorter horizon
    """
    need = 8 * (K + 1) * S + 17 * K * S
    if need > MAX_DP_BYTES:
        raise InputError(
            f"{where} = {K} on {S:,} states needs {need / 2**30:.1f} GiB for the DP tables "
            f"(limit {MAX_DP_BYTES / 2**30:.0f} GiB); use a shorter horizon"
        )
