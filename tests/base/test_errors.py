"""The error hierarchy's helpers (secopt.base.errors)."""

import warnings

from secopt import Channel, Objective, System, TruncationWarning, known_model, solve_lp


def test_a_truncation_warning_points_at_the_users_line():
    """Raised deep inside the finisher of solve_lp, the warning names this file: at N = 3
    a transmission costing 10 is not worth it below the boundary, so all long-run mass
    sits on the truncation corner (and the answer moves when N doubles)."""
    m = known_model(System([[1.2]], [[1.0]], [[1.0]], [[1.0]]), Channel(0.6, 0.5), 3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solve_lp(m, Objective({"estimation_error": 1.0, "transmission_rate": 10.0}))
    (w,) = [w for w in caught if issubclass(w.category, TruncationWarning)]
    assert w.filename == __file__ and "boundary mass 1 " in str(w.message)
