r"""Independent methods must agree: the cross-checks behind ``method = "all"``.

:func:`crosscheck` compares stationary results of different methods on one model: their
truncated-model objectives (``result.truncated.objective``, what each method optimises)
must agree to :data:`~secopt.base.tolerances.CROSSCHECK_RTOL` (relative), and
they must choose the same action on every state either optimal chain visits, except
states where the two actions are tied: RVI finds them tied, or (given the objective)
their Q-values :math:`c(s,a) + \sum_{s'} P(s'|s,a)\,h(s')` under either result's bias
:math:`h` differ by less than :data:`~secopt.base.tolerances.TIE_RTOL` (relative). A tie is
a tie-break, reported in ``ties``, not a mismatch. :func:`check_forward` requires a DP value to equal
the forward evaluation of its own policy (:data:`~secopt.base.tolerances.FORWARD_RTOL`).
Any disagreement is a :class:`~secopt.base.errors.CrosscheckError`, never a silent number.
"""

from __future__ import annotations

import numpy as np

from secopt.base.errors import CrosscheckError
from secopt.base.tolerances import CROSSCHECK_RTOL, FORWARD_RTOL, POLICY_ATOL, TIE_RTOL
from secopt.solvers.result import Crosscheck, FiniteResult, StationaryResult

__all__ = ["crosscheck", "check_forward"]


def crosscheck(
    reference: StationaryResult,
    *others: StationaryResult,
    rtol: float = CROSSCHECK_RTOL,
    objective=None,
) -> Crosscheck:
    """Compare ``reference`` (e.g. the LP) with each of ``others`` (RVI, PI) on one model;
    with ``objective``, actions whose Q-values tie under a result's bias are ties.

    Raises
    ------
    CrosscheckError
        Objectives differ by more than ``rtol`` or policies differ on a visited, untied state.
    """
    ref = reference.truncated.objective
    objectives = {reference.method: ref}
    worst_rel, mismatches, ties = 0.0, 0, 0
    for other in others:
        val = other.truncated.objective
        objectives[other.method] = val
        visited = (reference.distribution > 0) | (other.distribution > 0)
        tied = np.zeros(reference.policy.shape[0], dtype=bool)
        for r in (reference, other):
            if r.tied_states is not None:
                tied[r.tied_states] = True
        differ = np.any(np.abs(reference.policy - other.policy) > POLICY_ATOL, axis=1)
        if objective is not None and np.any(differ & visited & ~tied):
            tied |= _q_tied(reference, other, objective)
        bad = np.flatnonzero(differ & visited & ~tied)
        rel = abs(ref - val) / max(1.0, abs(val))
        if rel > rtol or bad.size:
            raise CrosscheckError(
                f"cross-check failed: {reference.method} {ref:.15g} vs "
                f"{other.method} {val:.15g} (relative {rel:.3g}, tolerance "
                f"{rtol:g}), {bad.size} policy mismatch(es) on visited states "
                f"{[reference.model.layout.label(s) for s in bad[:5]]}"
            )
        worst_rel = max(worst_rel, rel)
        mismatches += int(bad.size)
        ties += int(np.sum(differ & visited & tied))
    return Crosscheck(objectives, mismatches, ties, worst_rel)


def _q_tied(a: StationaryResult, b: StationaryResult, objective) -> np.ndarray:
    """States where ``a``'s and ``b``'s policies are equally good under ``a``'s or ``b``'s
    bias: their expected Q-values differ by at most TIE_RTOL (relative to the larger)."""
    model = a.model
    cost = model.cost(objective)
    tied = np.zeros(model.n_states, dtype=bool)
    for r in (a, b):
        h = getattr(r, "values", None)
        if h is None or np.shape(h) != (model.n_states,) or not np.all(np.isfinite(h)):
            continue
        q = cost + model.expected(h)
        qa = np.bincount(
            model.state_of, a.policy[model.state_of, model.action_of] * q, model.n_states
        )
        qb = np.bincount(
            model.state_of, b.policy[model.state_of, model.action_of] * q, model.n_states
        )
        scale = np.maximum(np.maximum(np.abs(qa), np.abs(qb)), 1.0)
        tied |= np.abs(qa - qb) <= TIE_RTOL * scale
    return tied


def check_forward(res: FiniteResult):
    """A DP value must equal the forward evaluation of its own policy (``FORWARD_RTOL``);
    ``res`` is any finite-horizon result with a ``forward_objective``."""
    rel = abs(res.forward_objective - res.objective) / max(1.0, abs(res.objective))
    if rel > FORWARD_RTOL:
        raise CrosscheckError(
            f"DP value {res.objective:.15g} and the forward evaluation of its policy "
            f"{res.forward_objective:.15g} differ (relative {rel:.2g})"
        )
    return res
