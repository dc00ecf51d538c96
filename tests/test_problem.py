"""Problem: validation, classify once, dispatch through the registry, annotate."""

import math
import warnings

import numpy as np
import pytest

from secopt import (
    Channel,
    Constraint,
    CrosscheckError,
    FiniteResult,
    InputError,
    Objective,
    Problem,
    SolverError,
    TruncationWarning,
    load,
    solve_pi,
    solve_rvi,
)
from secopt.plant.threshold import evaluate_threshold
from secopt.solvers.result import TruncatedValues
from tests.helpers import FORMULATIONS


def _p(system, channel, **kw):
    return Problem(system, channel, kw.pop("objective", Objective.information_tradeoff(0.7)), **kw)


def test_single_constraint_and_numpy_integers(paper_system, channel):
    p = _p(
        paper_system,
        channel,
        constraints=Constraint("estimation_error", at_most=6.0),
        truncation=np.int64(12),
    )
    assert p.constraints == (Constraint("estimation_error", at_most=6.0),) and p.truncation == 12
    assert _p(paper_system, channel, horizon=np.int32(5)).horizon == 5


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(system="S0"), "system must be a System"),
        (dict(objective={"information": 1.0}), "objective must be a Objective"),
        (dict(constraints=[{"metric": "information"}]), r"constraints\[0\] must be a Constraint"),
        (dict(sends="words"), "model.sends"),
        (dict(eavesdropper="maybe"), "model.eavesdropper"),
        (dict(horizon=0), "model.horizon"),
        (dict(horizon="forever"), "model.horizon"),
        (dict(truncation=0), "model.truncation"),
        (dict(sends="measurement"), "finite horizon only"),
        (dict(method="simplex"), "solve.method"),
        (dict(method="dp"), "one of .pi., .lp., .rvi., .all. for an infinite horizon"),
        (dict(horizon=5, method="lp"), "one of .dp., .all. for a finite horizon"),
    ],
)
def test_bad_problems_name_the_key(paper_system, channel, kwargs, message):
    args = (
        dict(system=paper_system, channel=channel, objective=Objective.information_tradeoff(0.7))
        | kwargs
    )
    with pytest.raises(InputError, match=message):
        Problem(**args)


def test_finite_horizon_without_a_method_solves_by_dp(paper_system, channel):
    r = _p(paper_system, channel, horizon=8).solve()
    assert isinstance(r, FiniteResult) and r.method == "dp" and r.horizon == 8


def test_options_are_validated_before_anything_is_built(paper_system, channel):
    p = _p(paper_system, channel, eavesdropper="unknown", truncation=16)  # 2.2M states: never built
    with pytest.raises(InputError, match="unknown option 'tol'"):
        p.solve("lp", tol=1e-9)
    with pytest.raises(InputError, match="max_iter"):
        p.solve("rvi", max_iter=0)


def test_diverging_problem(paper_system):
    """Reception 0.3 < 1 - 1/rho(A)^2 = 0.4228: every policy has infinite E[tr P]."""
    r = _p(paper_system, Channel(0.3, 0.6), truncation=20).solve("rvi")
    assert r.status == "diverges" and r.objective == math.inf and not r.success
    assert "stability_condition" in r.message
    assert r.artefact.truncated_objective == pytest.approx(
        solve_pi(
            _p(paper_system, Channel(0.3, 0.6), truncation=20).model(),
            Objective.information_tradeoff(0.7),
        ).truncated.objective,
        rel=1e-12,
    )


def test_unbounded_problem_shows_the_artefact_moving_with_N(paper_system, channel):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = _p(
            paper_system, channel, objective=Objective.trace_tradeoff(0.7), truncation=10
        ).solve()
    assert r.status == "unbounded" and r.objective == -math.inf
    assert r.artefact.larger[20] < r.artefact.truncated_objective
    assert any("infinite_horizon_unbounded_thm" in n for n in r.notes)


def test_unbounded_truncations_the_lp_cannot_solve_are_still_reported():
    """At N = 40 the truncated optimum of the paper's trace trade-off sits on the boundary
    (E[tr P_e] ~ rho(A)^(2N)). Whether or not the LP copes, the status is 'unbounded' (a
    theorem) and the truncated value shown is the truncated optimum, checked here by
    policy iteration, an independent algorithm."""
    p = load(FORMULATIONS / "paper-infinite-trace-known.toml").replace(truncation=40)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = p.solve("all")
    assert r.status == "unbounded" and r.objective == -np.inf
    assert r.artefact.truncated_objective == pytest.approx(
        solve_pi(p.model(), p.objective).truncated.objective, rel=1e-9
    )


@pytest.mark.slow  # 26 s: the known-eavesdropper cases above cover the default suite
def test_unbounded_cases_with_unknown_eavesdropper(paper_system, paper_channel):
    """Theorem 3.4's policy needs no knowledge of P_e, so the unknown pattern is unbounded
    too; showing it must not build a 2N belief model (N + 2 instead)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        r = _p(
            paper_system,
            paper_channel,
            objective=Objective.trace_tradeoff(0.7),
            eavesdropper="unknown",
        ).solve()
        assert r.status == "unbounded" and list(r.artefact.larger) == [12]
        assert r.artefact.larger[12] < r.artefact.truncated_objective
        r = _p(
            paper_system,
            paper_channel,
            objective=Objective({"eavesdropper_error": -1.0}),
            constraints=Constraint("estimation_error", at_most=8.0),
            eavesdropper="unknown",
        ).solve()
    assert r.status == "unbounded" and r.artefact.witness_threshold == 2
    assert r.artefact.witness[20] > 5 * r.artefact.witness[10]


def test_failed_artefact_solve_falls_back_with_a_note(monkeypatch):
    """Forced LP failure. Unconstrained unbounded problem: the truncated values come from
    RVI and a note says so. Constrained one: the witness threshold t = 2 is shown; it meets
    the budget E[tr P] <= 8 (7.53 in the paper's table). Its untruncated metrics are the
    closed-form threshold values; its truncated E[tr P] at N = 30 differs from them by the
    tail, about ((1 - lambda) rho(A)^2)^N = 0.69^30 = 1.5e-5 relative. A problem with a
    finite answer still raises."""
    import secopt.solvers.average.routes as routes

    def broken(*a, **k):
        raise SolverError("forced failure")

    monkeypatch.setattr(routes, "lp_result", broken)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        p = load(FORMULATIONS / "paper-infinite-trace-known.toml")
        r = p.solve("lp")
        assert r.status == "unbounded" and r.method == "rvi"
        assert any("forced failure" in n and "RVI" in n for n in r.notes)
        assert r.artefact.truncated_objective == pytest.approx(
            solve_rvi(p.model(), p.objective).truncated.objective, rel=1e-12
        )
        d = load(FORMULATIONS / "design-max-eavesdropper-error-budget.toml")
        r = d.solve()
        assert r.status == "unbounded" and any("witness threshold policy t=2" in n for n in r.notes)
        exact = evaluate_threshold(d.system, d.channel, 2).metrics
        assert r.metrics["estimation_error"] == pytest.approx(exact["estimation_error"], rel=1e-12)
        assert r.truncated.metrics["estimation_error"] == pytest.approx(
            exact["estimation_error"], rel=5e-5
        )
        assert r.metrics["eavesdropper_error"] == exact["eavesdropper_error"] == math.inf
        assert r.metrics["estimation_error"] <= 8.0 and not r.converged
        with pytest.raises(SolverError, match="forced failure"):
            load(FORMULATIONS / "paper-infinite-information-known.toml").solve("lp")


def test_truncation_warning(paper_system, paper_channel):
    """E[tr P] + 60 x rate at N = 5 moves when N doubles (tests/models/test_annotate.py)."""
    objective = Objective({"estimation_error": 1.0, "transmission_rate": 60.0})
    with pytest.warns(TruncationWarning, match="boundary mass"):
        r = _p(paper_system, paper_channel, objective=objective, truncation=5).solve("rvi")
    assert any("boundary mass" in n and "depends on N" in n for n in r.notes)


def test_compare_known(paper_system, channel):
    p = _p(
        paper_system,
        channel,
        objective=Objective.information_tradeoff(0.05),
        eavesdropper="unknown",
        truncation=6,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        c = p.compare_known()
    assert c.value_of_information > 1e-6
    assert c.value_of_information == c.unknown.truncated.objective - c.known.truncated.objective
    with pytest.raises(InputError, match="compare_known"):
        _p(paper_system, channel).compare_known()


def test_compare_known_raises_when_unknown_looks_better(paper_system, channel, monkeypatch):
    p = _p(paper_system, channel, eavesdropper="unknown", truncation=4)
    real = Problem.solve

    def fake(self, method=None, **kw):
        r = real(self, method, **kw)
        shift = 1.0 if self.eavesdropper == "unknown" else 0.0
        return r.replace(
            truncated=TruncatedValues(r.truncated.objective - shift, r.truncated.metrics)
        )

    monkeypatch.setattr(Problem, "solve", fake)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        with pytest.raises(CrosscheckError, match="better than the known-pattern"):
            p.compare_known()


def test_compare_known_says_whose_warnings_and_when_the_truncation_decides(
    paper_system, paper_channel
):
    """The known benchmark's warnings are its own, prefixed; the same known problem solved
    alone (here) raises them unprefixed. At N = 5 with E[tr P] + 60 x rate the known
    benchmark's answer moves with N (tests/models/test_annotate.py)."""
    objective = Objective({"estimation_error": 1.0, "transmission_rate": 60.0})
    p = _p(paper_system, paper_channel, objective=objective, eavesdropper="unknown", truncation=5)
    with warnings.catch_warnings(record=True) as alone:
        warnings.simplefilter("always")
        p.replace(eavesdropper="known").solve("rvi")
    with warnings.catch_warnings(record=True) as both:
        warnings.simplefilter("always")
        c = p.compare_known("rvi")
    said = [str(w.message) for w in both]
    assert alone
    for w in alone:
        assert f"known-eavesdropper benchmark: {w.message}" in said
    # a note exactly when the extended known policy looks worse than the unknown optimum
    looks_worse = c.known.objective > c.unknown.objective * (1 + 1e-9)
    assert any("the truncation decides this" in n for n in c.notes) == looks_worse


def test_compare_known_notes_a_known_benchmark_that_looks_worse():
    """The paper's unknown eavesdropper at N = 10 (formulations/): the known pattern's
    truncated optimum is the smaller (it sees more), but its policy extended beyond N has
    a larger untruncated objective than the unknown optimum's; the note says the
    truncation decides that."""
    p = load(FORMULATIONS / "paper-infinite-information-unknown.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        c = p.compare_known("rvi")
    assert c.known.truncated.objective <= c.unknown.truncated.objective
    assert c.known.objective > c.unknown.objective
    (note,) = c.notes
    assert "the truncation decides this" in note and "increase model.truncation" in note
