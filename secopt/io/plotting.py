"""The optional matplotlib import (extra ``plot``), shared by every figure secopt draws."""

from __future__ import annotations

from secopt.base.errors import InputError

__all__ = ["pyplot"]


def pyplot():
    """``matplotlib.pyplot`` with the non-interactive Agg backend, or a clear InputError."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("PNG output needs matplotlib: pip install 'secopt[plot]'") from None
    return plt
