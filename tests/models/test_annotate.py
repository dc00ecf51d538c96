"""The estimation domain's notes on a solved model (secopt.models.annotate)."""

import warnings

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from secopt import Channel, Objective, System, known_model, solve_lp, solve_rvi
from secopt.base.errors import TruncationWarning
from secopt.base.tolerances import BOUNDARY_WARN
from secopt.models.extension import estimation


@pytest.mark.parametrize("N", [20, 60])
def test_a_stable_plant_that_stops_transmitting_has_converged_in_n(N):
    """Hand derivation: with A stable and the eavesdropper's error rewarded more than the
    own error costs (weights 0.3 and -0.7; equal channels), the optimum never transmits,
    so both counters grow without end and both errors tend to tr X, X = A X A' + Q (the
    open-loop Lyapunov solution): the long-run objective is -0.4 tr X, whatever N. The
    chain sits at the boundary (mass 1), yet the answer has not moved with N: the note
    says so and no TruncationWarning fires."""
    A = np.array([[0.9, 0.2], [0.0, 0.7]])
    system = System(A=A, C=[[1.0, 1.0]], Q=np.eye(2), R=[[1.0]])
    model = known_model(system, Channel(0.6, 0.6), N)
    objective = Objective({"estimation_error": 0.3, "eavesdropper_error": -0.7})
    X = solve_discrete_lyapunov(A, np.eye(2))
    for solve in (solve_lp, solve_rvi):
        with warnings.catch_warnings():
            warnings.simplefilter("error", TruncationWarning)
            res = solve(model, objective)
        lay = model.layout
        diagonal = lay.coordinate("n") == lay.coordinate("n_e")  # reached from (0, 0) waiting
        assert res.boundary_mass > BOUNDARY_WARN and res.policy[diagonal, 1].max() == 0.0
        assert res.objective == pytest.approx(-0.4 * np.trace(X), rel=1e-12)
        (note,) = [n for n in res.notes if "boundary mass" in n]
        assert "has converged in N" in note and f"N={2 * N}" in note


def test_an_answer_that_moves_with_n_still_warns(paper_system, paper_channel):
    """The paper's unstable plant, E[tr P] + 60 x rate, at N = 5: the optimum solved at
    N = 10 (computed here) has another untruncated objective, so the boundary-mass
    warning stays."""
    objective = Objective({"estimation_error": 1.0, "transmission_rate": 60.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        small = solve_rvi(known_model(paper_system, paper_channel, 5), objective)
        large = solve_rvi(known_model(paper_system, paper_channel, 10), objective)
    assert abs(large.objective - small.objective) > 1e-6 * abs(small.objective)
    assert small.boundary_mass > BOUNDARY_WARN
    with pytest.warns(TruncationWarning, match="the answer depends on N"):
        solve_rvi(known_model(paper_system, paper_channel, 5), objective)


def test_rebuilt_models_are_kept_while_small(paper_system, paper_channel):
    """The 2N model of a convergence check is built once per model (a sweep solves one model
    many times); a model above REBUILT_KEPT_STATES is built anew each time."""
    from secopt.models.extension import REBUILT_KEPT_STATES

    ext = known_model(paper_system, paper_channel, 10).extensions[0]
    assert ext.rebuilt(20) is ext.rebuilt(20) and estimation(ext.rebuilt(20)).truncation == 20
    big = int(REBUILT_KEPT_STATES**0.5)  # (big + 1)^2 states > the limit
    assert ext.rebuilt(big) is not ext.rebuilt(big)
