"""The canonical vertex of a degenerate constrained optimum (secopt.solvers.average.cmdp.face).

The energy budget (min E[tr P] s.t. rate <= 0.5) is degenerate: neither the objective nor
the bound sees the eavesdropper's counter, so the decisions along n_e are free on the
optimal face while E[tr P_e] and E[I_e] move with them.
"""

import numpy as np
import pytest

from secopt import Channel, Constraint, Objective, known_model
from secopt.mdp.evaluate import evaluate_policy
from secopt.mdp.objective import bound_rows
from secopt.models.extension import TIE_BREAK
from secopt.solvers.average.cmdp.certify import certify
from secopt.solvers.average.cmdp.face import canonical_vertex
from tests.helpers import highs_occupation_lp

OBJECTIVE = Objective({"estimation_error": 1.0})
BUDGET = Constraint("transmission_rate", at_most=0.5)


@pytest.fixture(scope="module")
def design(paper_system):
    # N = 8: small enough for the plain LP below to be accurate (its costs reach tr f^N)
    model = known_model(paper_system, Channel(0.6, 0.6), 8)
    return model, certify(model, OBJECTIVE, [BUDGET])


def test_the_canonical_vertex_is_the_lexicographic_optimum_of_an_independent_lp(design):
    """Second algorithm: the plain occupation-measure LP by HiGHS (accurate at N = 8),
    lexicographically: the least E[tr P] under the budget, then the least E[I_e] among
    designs within 1e-9 of it (the rule's second step; its first, E[tr P], is the
    objective itself)."""
    model, res = design
    f_star = highs_occupation_lp(model, OBJECTIVE, [("transmission_rate", "<=", 0.5)])
    info = highs_occupation_lp(
        model,
        Objective({"information": 1.0}),
        [("transmission_rate", "<=", 0.5), ("estimation_error", "<=", f_star * (1 + 1e-9))],
    )
    assert "canonical vertex" in res.basis.method
    assert res.truncated.metrics["estimation_error"] == pytest.approx(f_star, rel=1e-12)
    assert res.truncated.metrics["information"] == pytest.approx(info, rel=1e-8)
    plain = certify(model, OBJECTIVE, [BUDGET], tie_break=())  # whatever vertex the solver
    assert plain.truncated.metrics["information"] >= info * (1 - 1e-8)  # finds leaks no less


def test_the_rule_gives_one_vertex_from_any_optimal_vertex(design):
    """Two other optimal vertices (the most leaking design and the one with the least
    eavesdropper error, each a certified optimum of the same design) lead to the same
    canonical vertex: the answer no longer depends on the vertex a solver happens to
    return."""
    model, res = design
    rows = bound_rows([BUDGET])
    mu = np.array([b.multiplier for b in res.bounds])
    starts = [
        certify(model, OBJECTIVE, [BUDGET], tie_break=(Objective({"information": -1.0}),)),
        certify(model, OBJECTIVE, [BUDGET], tie_break=(Objective({"eavesdropper_error": 1.0}),)),
    ]
    leak = [s.truncated.metrics["information"] for s in starts]
    assert abs(leak[0] - res.truncated.metrics["information"]) > 1e-6  # truly another vertex
    for start in starts:
        assert start.truncated.objective == pytest.approx(res.truncated.objective, rel=1e-12)
        ev = evaluate_policy(model, start.policy)
        policy, canonical, note = canonical_vertex(
            model, OBJECTIVE, rows, mu, start.policy, ev, TIE_BREAK, certify
        )
        assert note is None
        for name, value in res.truncated.metrics.items():
            assert canonical.metrics[name] == pytest.approx(value, rel=1e-9), name
        np.testing.assert_allclose(policy, res.policy, atol=1e-9)


def test_without_a_tie_break_rule_the_solvers_vertex_stays(design):
    model, res = design
    plain = certify(model, OBJECTIVE, [BUDGET], tie_break=())
    assert "canonical" not in plain.basis.method
    assert plain.truncated.objective == pytest.approx(res.truncated.objective, rel=1e-12)


def test_a_non_degenerate_design_is_left_as_found(paper_system):
    """E[I_e] under an error budget binds in one state only (a single basic optimum):
    the rule has nothing to choose, and the answer is the plain solver's."""
    model = known_model(paper_system, Channel(0.6, 0.6), 20)
    budget = [Constraint("estimation_error", at_most=6.0)]
    ruled = certify(model, Objective({"information": 1.0}), budget)
    plain = certify(model, Objective({"information": 1.0}), budget, tie_break=())
    assert "canonical" not in ruled.basis.method
    np.testing.assert_array_equal(ruled.policy, plain.policy)
