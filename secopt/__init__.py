"""secopt: secure transmission scheduling for remote state estimation.

Model (:class:`System`, :class:`Channel`, :func:`known_model`), solvers
(:func:`solve_lp`, :func:`solve_rvi`) and evaluation (:func:`evaluate_policy`).
"""

from .channel import Channel
from .errors import (
    CrosscheckError,
    InfeasibleError,
    InputError,
    SecoptError,
    SolverError,
    TruncationWarning,
)
from .evaluate import evaluate_policy
from .known import known_model
from .objective import METRICS, Constraint, Objective
from .rvi import solve_rvi
from .system import System

__version__ = "0.1.0"

__all__ = [
    "Channel",
    "Constraint",
    "CrosscheckError",
    "InfeasibleError",
    "InputError",
    "METRICS",
    "Objective",
    "SecoptError",
    "SolverError",
    "System",
    "TruncationWarning",
    "evaluate_policy",
    "known_model",
    "solve_rvi",
]
