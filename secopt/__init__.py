"""secopt: secure transmission scheduling for remote state estimation.

Modules: model (:mod:`~secopt.plant.system`, :mod:`~secopt.plant.channel`, :mod:`~secopt.models.known`,
:mod:`~secopt.models.unknown`, :mod:`~secopt.mdp.core`), solvers (:mod:`~secopt.solvers.lp`, :mod:`~secopt.solvers.rvi`,
:mod:`~secopt.solvers.pi`, :mod:`~secopt.models.finite`, :mod:`~secopt.models.measurement`), design
(:mod:`~secopt.solvers.design`), evaluation (:mod:`~secopt.mdp.evaluate`, :mod:`~secopt.plant.threshold`,
:mod:`~secopt.analysis.simulate`, :mod:`~secopt.plant.bounds`, :mod:`~secopt.analysis.structure`), problems and
files (:mod:`~secopt.problem`, :mod:`~secopt.io.formulation`), CLI (:mod:`~secopt.apps.cli`,
:mod:`~secopt.io.report`, :mod:`~secopt.apps.reproduce`).
"""

from secopt.plant.channel import Channel
from secopt.base.errors import (
    CrosscheckError,
    InfeasibleError,
    InputError,
    SecoptError,
    SolverError,
    TruncationWarning,
)
from secopt.mdp.evaluate import evaluate_policy
from secopt.models.known import known_model
from secopt.plant.objective import METRICS, Constraint, Objective
from secopt.solvers.rvi import solve_rvi
from secopt.plant.system import System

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
