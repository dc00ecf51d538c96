"""secopt: secure transmission scheduling for remote state estimation.

The package is layered; each layer imports only from the ones below it (checked by
import-linter, see ``[tool.importlinter]`` in pyproject.toml):

=================  ==========================================================================
layer              what it holds
=================  ==========================================================================
``apps``           the command line, ``secopt reproduce``, sweeps on Dask
``io``             formulation files, the JSON contract and human reports, figures
``problem``        :class:`Problem`: specification, classification, dispatch, annotation
``analysis``       frontiers, structure checks, Monte Carlo
``solvers``        result types, LP (cvxpy adapter + crossover), RVI, PI, DP, constrained
                   designs, cross-checks, the method registry
``models``         known and unknown eavesdropper, finite horizons, measurement words
``mdp``            the generic state-action core (:class:`MDP`, :class:`StateLayout`),
                   exact policy evaluation, biases, chain structure
``plant``          system, channel, objectives, the paper's theory, closed forms
``base``           errors, input validation, tolerances, citations
=================  ==========================================================================

Everything a user needs is importable from ``secopt`` itself.
"""

from secopt.analysis.frontier import Frontier, frontier
from secopt.analysis.simulate import simulate
from secopt.base.errors import (
    CrosscheckError,
    InfeasibleError,
    InputError,
    SecoptError,
    SolverError,
    TruncationWarning,
)
from secopt.io import contract as _contract  # noqa: F401  (registers to_dict())
from secopt.io import report as _report  # noqa: F401  (registers summary())
from secopt.io.formulation import load
from secopt.mdp.core import MDP, StateLayout
from secopt.mdp.evaluate import evaluate_policy
from secopt.models.finite import finite_model
from secopt.models.known import known_model
from secopt.models.link_theory import evaluate_link_threshold
from secopt.models.unknown import unknown_model
from secopt.plant.channel import Channel
from secopt.plant.link import MarkovChannel
from secopt.plant.objective import METRICS, Constraint, Objective
from secopt.plant.system import System
from secopt.plant.threshold import evaluate_threshold
from secopt.problem import Problem
from secopt.solvers.dp import solve_dp
from secopt.solvers.lp import solve_lp
from secopt.solvers.pi import solve_pi
from secopt.solvers.result import (
    STATUSES,
    FiniteResult,
    MeasurementResult,
    Result,
    StationaryResult,
)
from secopt.solvers.rvi import solve_rvi

__version__ = "0.2.0"


def __getattr__(name: str):
    """``secopt.sweep`` loads on first use (it needs pandas and, to run in parallel, dask)."""
    if name == "sweep":
        from secopt.apps.sweep import sweep

        return sweep
    raise AttributeError(f"module 'secopt' has no attribute {name!r}")


__all__ = [
    "Channel",
    "Constraint",
    "CrosscheckError",
    "FiniteResult",
    "Frontier",
    "InfeasibleError",
    "InputError",
    "MDP",
    "METRICS",
    "MarkovChannel",
    "MeasurementResult",
    "Objective",
    "Problem",
    "Result",
    "STATUSES",
    "SecoptError",
    "sweep",
    "SolverError",
    "StateLayout",
    "StationaryResult",
    "System",
    "TruncationWarning",
    "evaluate_link_threshold",
    "evaluate_policy",
    "evaluate_threshold",
    "finite_model",
    "frontier",
    "known_model",
    "load",
    "simulate",
    "solve_dp",
    "solve_lp",
    "solve_pi",
    "solve_rvi",
    "unknown_model",
]
