"""Policy iteration against RVI (an independent algorithm)."""

import numpy as np
import pytest

from secopt import InputError, Objective, SolverError, known_model, solve_pi, solve_rvi
from tests.solvers.test_lp import OBJECTIVES


def test_pi_matches_rvi_everywhere(paper_system, channel):
    m = known_model(paper_system, channel, 40)
    for obj in OBJECTIVES:
        pi, rvi = solve_pi(m, obj), solve_rvi(m, obj)
        assert pi.truncated.objective == pytest.approx(rvi.truncated.objective, rel=1e-12)


def test_initial_policy_and_budget(paper_system, channel):
    m = known_model(paper_system, channel, 20)
    obj = Objective.information_tradeoff(0.05)
    waits = m.deterministic(np.zeros(m.n_states, dtype=int))
    waits[m.layout.index(n=20, n_e=20)] = [0.0, 1.0]
    a = solve_pi(m, obj, initial=waits)
    assert a.truncated.objective == pytest.approx(solve_pi(m, obj).truncated.objective, rel=1e-12)
    with pytest.raises(SolverError, match="did not terminate"):
        solve_pi(m, obj, initial=waits, max_iter=1)
    with pytest.raises(InputError, match="initial must have shape"):
        solve_pi(m, obj, initial=np.ones(3))
