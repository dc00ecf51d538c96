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

import importlib

from secopt.base import providers as _providers

__version__ = "0.3.0"

#: where each public name lives; imported on first use (PEP 562), so ``import secopt``
#: and ``secopt --help`` load neither scipy nor cvxpy
_EXPORTS = {
    "Frontier": "secopt.analysis.frontier",
    "frontier": "secopt.analysis.frontier",
    "simulate": "secopt.analysis.simulate",
    "HeavyTailWarning": "secopt.analysis.batch_means",
    "sweep": "secopt.apps.sweep",  # needs pandas and, to run in parallel, dask
    "CrosscheckError": "secopt.base.errors",
    "InfeasibleError": "secopt.base.errors",
    "InputError": "secopt.base.errors",
    "SecoptError": "secopt.base.errors",
    "SolverError": "secopt.base.errors",
    "TruncationWarning": "secopt.base.errors",
    "load": "secopt.io.formulation",
    "MDP": "secopt.mdp.core",
    "StateLayout": "secopt.mdp.core",
    "evaluate_policy": "secopt.mdp.evaluate",
    "finite_model": "secopt.models.finite",
    "known_model": "secopt.models.known",
    "evaluate_link_threshold": "secopt.models.link_theory",
    "unknown_model": "secopt.models.unknown",
    "Channel": "secopt.plant.channel",
    "MarkovChannel": "secopt.plant.link",
    "METRICS": "secopt.plant.metrics",
    "Constraint": "secopt.mdp.objective",
    "Objective": "secopt.mdp.objective",
    "System": "secopt.plant.system",
    "evaluate_threshold": "secopt.plant.threshold",
    "Problem": "secopt.problem",
    "solve": "secopt.solvers.solve",
    "solve_discounted": "secopt.solvers.solve",
    "DiscountedResult": "secopt.solvers.valued",
    "TotalResult": "secopt.solvers.valued",
    "InfeasibleResult": "secopt.solvers.result",
    "solve_dp": "secopt.solvers.solve",
    "solve_lp": "secopt.solvers.solve",
    "solve_pi": "secopt.solvers.solve",
    "STATUSES": "secopt.solvers.result",
    "FiniteResult": "secopt.solvers.result",
    "MeasurementResult": "secopt.models.measurement_dp",
    "Result": "secopt.solvers.result",
    "StationaryResult": "secopt.solvers.result",
    "solve_rvi": "secopt.solvers.solve",
}

# results are shown by the io layer's renderers, imported on the first summary()/to_dict()
_providers.provide("renderers", "secopt.io.contract", "secopt.io.report", "secopt.io.generic")
# the estimation domain finishes the results solved on its models (secopt.solvers.finish)
_providers.provide("finishers", "secopt.models.annotate")


def __getattr__(name: str):
    """Import a public name from its module on first use (the table ``_EXPORTS``)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'secopt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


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
    "HeavyTailWarning",
    "evaluate_link_threshold",
    "evaluate_policy",
    "evaluate_threshold",
    "finite_model",
    "frontier",
    "known_model",
    "load",
    "simulate",
    "solve",
    "solve_discounted",
    "DiscountedResult",
    "TotalResult",
    "InfeasibleResult",
    "solve_dp",
    "solve_lp",
    "solve_pi",
    "solve_rvi",
    "unknown_model",
]
