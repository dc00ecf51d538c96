"""The direct Clarabel adapter: its status table covers Clarabel's statuses, bad settings
name the key, a limit that stops the solver is a status (not a number), and the compiled
form is built once per scaled dual."""

import clarabel
import numpy as np
import pytest

from secopt import Channel, InputError, Objective, known_model, solve_lp
from secopt.solvers.backends import clarabel as clarabel_lp
from secopt.solvers.backends.scaled_lp import LP_STATUS, scaled_dual


def test_every_clarabel_status_has_a_meaning():
    names = {n for n in dir(clarabel.SolverStatus) if n[0].isupper()}
    assert names <= set(clarabel_lp.CLARABEL_STATUS)
    assert set(clarabel_lp.CLARABEL_STATUS.values()) <= set(LP_STATUS)


def test_a_bad_setting_is_named(paper_system):
    m = known_model(paper_system, Channel(0.6, 0.5), 6)
    obj = Objective.information_tradeoff(0.3)
    with pytest.raises(InputError, match="settings for CLARABEL: unrecognized setting 'tol_gapp'"):
        solve_lp(m, obj, settings={"tol_gapp": 1e-8}, successive=False)
    with pytest.raises(InputError, match="max_iter"):
        solve_lp(m, obj, settings={"max_iter": "many"}, successive=False)


def test_an_iteration_limit_is_a_status_and_the_plain_retry_answers(paper_system):
    """Two iterations cannot solve the LP: the adapter returns "user_limit" (no numbers),
    which solve_lp reports as an error when the settings are the user's."""
    m = known_model(paper_system, Channel(0.6, 0.5), 6)
    obj = Objective.information_tradeoff(0.3)
    dual = scaled_dual(m, [], m.magnitude(obj))
    cost = m.cost(obj)[dual.pair_ok] / dual.ws
    raw = clarabel_lp.solve(dual, cost / np.abs(cost).max(), np.zeros(0), {"max_iter": 2})
    assert (raw.status, raw.z, raw.y) == ("user_limit", None, None)
    assert LP_STATUS[raw.status] == "iteration limit"
    with pytest.raises(Exception, match="iteration limit"):
        solve_lp(m, obj, settings={"max_iter": 2}, successive=False)
    assert "clarabel" in dual.compiled
    before = dual.compiled["clarabel"]
    clarabel_lp.solve(dual, cost / np.abs(cost).max(), np.zeros(0), {})
    assert dual.compiled["clarabel"] is before
