"""secopt: secure transmission scheduling for remote state estimation.

Modules: model (:mod:`~secopt.system`, :mod:`~secopt.channel`, :mod:`~secopt.known`,
:mod:`~secopt.unknown`, :mod:`~secopt.mdp`), solvers (:mod:`~secopt.lp`, :mod:`~secopt.rvi`,
:mod:`~secopt.pi`, :mod:`~secopt.finite`, :mod:`~secopt.measurement`), design
(:mod:`~secopt.design`), evaluation (:mod:`~secopt.evaluate`, :mod:`~secopt.threshold`,
:mod:`~secopt.simulate`, :mod:`~secopt.bounds`, :mod:`~secopt.structure`), problems and
files (:mod:`~secopt.problem`, :mod:`~secopt.formulation`), CLI (:mod:`~secopt.cli`,
:mod:`~secopt.report`, :mod:`~secopt.reproduce`).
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
