"""The cvxpy adapter: status table, the compiled LP reused."""

import pytest

from secopt import Channel
from secopt.solvers.cvxpy_lp import LP_STATUS


def test_status_table_maps_dual_status_to_the_problem():
    assert LP_STATUS["unbounded"] == "infeasible" and LP_STATUS["optimal"] == "optimal"


def test_compiled_lp_is_reused_and_gives_the_cold_answer(paper_system):
    """Three objectives on one model share one compiled LP (the costs are a parameter of
    it); each answer equals the solve on a freshly compiled LP (cache cleared first)."""
    from secopt import Objective, known_model, solve_lp
    from secopt.solvers import cvxpy_lp

    model = known_model(paper_system, Channel(0.6, 0.5), 20)
    objectives = [Objective.information_tradeoff(beta) for beta in (0.3, 0.5, 0.7)]
    warm = [solve_lp(model, obj).truncated.objective for obj in objectives]
    assert len(cvxpy_lp._COMPILED[model]) == 1
    for obj, value in zip(objectives, warm, strict=True):
        cvxpy_lp._COMPILED.pop(model, None)
        assert solve_lp(model, obj).truncated.objective == pytest.approx(value, rel=1e-12)
