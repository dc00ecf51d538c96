r"""A maximisation's answer, read from the minimisation solved.

:func:`secopt.solve` solves :math:`\max_\pi \sum_j w_j m_j` as :math:`\min_\pi \sum_j
(-w_j) m_j` (:meth:`~secopt.mdp.objective.Objective.minimized`), by every method of every
criterion unchanged, and :func:`read_as_maximum` turns that answer into the maximum's.
"""

from __future__ import annotations

import dataclasses

from secopt.solvers.parts import TruncatedValues
from secopt.solvers.result import Result

__all__ = ["read_as_maximum"]


def _negated(value):
    return None if value is None else -value + 0.0  # + 0.0: no negative zeros


def read_as_maximum(result: Result) -> Result:
    """The answer of ``max Σ w m`` from that of ``min Σ (-w) m`` (:func:`secopt.solve`
    solves a maximisation so): the objective, the values of every state (relative
    values, bias, discounted or stage values), gains, the duality certificate's values,
    the cross-check's objectives and an artefact's truncated optima change sign; metrics,
    the policy and the multipliers (the objective's improvement per unit of a bound
    relaxed) do not. ``solver.stats`` keep the raw numbers of the minimisation solved.

    Examples
    --------
    >>> import numpy as np
    >>> from secopt import MDP, Objective, solve
    >>> m = MDP.from_arrays(np.ones((2, 1, 1)), {"reward": [[1.0, 3.0]]})
    >>> r = solve(m, Objective({"reward": 1.0}, sense="max"))
    >>> r.objective, r.sense, r.policy.tolist()
    (3.0, 'max', [[0.0, 1.0]])
    """
    names = {f.name for f in dataclasses.fields(result)}
    changes: dict = {"sense": "max", "objective": -result.objective}
    for name in ("values", "gain", "forward_objective"):
        if name in names:
            changes[name] = _negated(getattr(result, name))
    if isinstance(getattr(result, "truncated", None), TruncatedValues):
        t = result.truncated
        changes["truncated"] = TruncatedValues(-t.objective, t.metrics)
    if getattr(result, "certificate", None) is not None:
        c = result.certificate
        changes["certificate"] = dataclasses.replace(
            c,
            lagrangian_value=-c.lagrangian_value,
            dual_value=-c.dual_value,
            primal_value=-c.primal_value,
        )
    if getattr(result, "crosscheck", None) is not None:
        x = result.crosscheck
        objectives = {k: -v for k, v in x.objectives.items()}
        changes["crosscheck"] = dataclasses.replace(x, objectives=objectives)
    if getattr(result, "artefact", None) is not None:
        a = result.artefact
        changes["artefact"] = dataclasses.replace(
            a,
            truncated_objective=-a.truncated_objective,
            larger={k: -v for k, v in a.larger.items()},
        )
    return dataclasses.replace(result, **changes)
