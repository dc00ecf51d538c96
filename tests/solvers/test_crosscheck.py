"""Cross-checks raise on a planted disagreement (so the ones that pass can fail)."""

import numpy as np
import pytest

from secopt import (
    CrosscheckError,
    Objective,
    finite_model,
    known_model,
    solve_dp,
    solve_lp,
    solve_rvi,
)
from secopt.solvers.crosscheck import check_forward, crosscheck
from secopt.solvers.result import TruncatedValues


def test_crosscheck_reports_agreement_and_raises_on_a_planted_mismatch(paper_system, channel):
    m = known_model(paper_system, channel, 20)
    obj = Objective.information_tradeoff(0.05)
    lp, rvi = solve_lp(m, obj), solve_rvi(m, obj)
    cc = crosscheck(lp, rvi)
    assert set(cc.objectives) == {"lp", "rvi"} and cc.relative_difference <= 1e-12
    visited = int(np.flatnonzero(rvi.distribution > 0)[3])
    flipped = rvi.policy.copy()
    flipped[visited] = flipped[visited, ::-1]
    with pytest.raises(CrosscheckError, match="policy mismatch"):
        crosscheck(lp, rvi.replace(policy=flipped, tied_states=np.array([], dtype=int)))
    with pytest.raises(CrosscheckError, match="relative"):
        off = TruncatedValues(rvi.truncated.objective * (1 + 1e-6), rvi.truncated.metrics)
        crosscheck(lp, rvi.replace(truncated=off))


def test_forward_check_raises_on_a_wrong_value(paper_system, channel):
    r = solve_dp(finite_model(paper_system, channel, 5), Objective.trace_tradeoff(0.7), 5)
    assert check_forward(r) is r
    with pytest.raises(CrosscheckError, match="forward evaluation"):
        check_forward(r.replace(objective=r.objective + 1e-6))
