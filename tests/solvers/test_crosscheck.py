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


def test_exact_ties_are_ties_and_a_worse_action_is_still_a_mismatch(paper_system):
    """A link state with reception and eavesdropping 0 ('blocked'): transmitting changes
    nothing and the objective does not charge it, so wait and transmit tie exactly there.
    LP and PI may break the tie differently; with the objective the cross-check sees the
    equal Q-values (ties, not mismatches). A flipped action in a state where the actions
    do differ (the good state at n = 3: transmitting resets the receiver's counter) is
    still a mismatch."""
    from secopt import MarkovChannel
    from secopt.solvers.solve import solve_pi

    link = MarkovChannel(
        [[0.8, 0.2], [0.5, 0.5]], [0.9, 0.0], [0.5, 0.0], states=("good", "blocked")
    )
    m = known_model(paper_system, link, 12)
    obj = Objective.information_tradeoff(0.1)
    lp, pi = solve_lp(m, obj), solve_pi(m, obj)
    cc = crosscheck(lp, pi, objective=obj)
    assert cc.policy_mismatches == 0 and cc.ties > 0
    blocked = m.layout.coordinate("c") == 1
    visited = (lp.distribution > 0) | (pi.distribution > 0)
    differ = np.any(np.abs(lp.policy - pi.policy) > 1e-12, axis=1)
    assert cc.ties == int(np.sum(differ & visited)) and np.all(blocked[differ & visited])
    s = int(np.flatnonzero((~blocked) & (m.layout.coordinate("n") == 3) & visited)[0])
    worse = pi.policy.copy()
    worse[s] = worse[s, ::-1]
    with pytest.raises(CrosscheckError, match="policy mismatch"):
        crosscheck(lp, pi.replace(policy=worse), objective=obj)
