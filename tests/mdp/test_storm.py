"""``MDP.from_storm`` on Storm's own example models, against Storm's exact answers.

The references are Storm's: each query is model checked by stormpy on the model built
over exact rationals (``build_model[stormpy.Rational]``: Storm's exact solution, a
fraction), and compared with secopt's ``until=`` solve of the same model read by the
adapter, state by state, to 1e-9 relative. The die's 11/3 is also Knuth and Yao's (1976)
closed form. Storm's multi-objective answer is approximate (its default precision 1e-4), so
the budgeted query is compared to that precision; ``tests/solvers/test_total.py`` checks
budgets exactly against enumerated policies.

stormpy publishes wheels for CPython on x86-64 Linux (glibc 2.34+) and macOS only; the test
extra installs it there, and elsewhere these tests are skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from secopt import MDP, Constraint, Objective, solve
from secopt.base.errors import InputError

stormpy = pytest.importorskip("stormpy", reason="no stormpy wheel for this platform")
files = pytest.importorskip("stormpy.examples.files")

EXAMPLES = Path(files.testfile_dir)


def _storm_values(path, query: str) -> tuple[object, np.ndarray]:
    """Storm's exact values of ``query`` at every state, and the float model."""
    prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(query, prog)
    exact = stormpy.build_model[stormpy.Rational](prog, props)
    res = stormpy.model_checking(exact, props[0])
    values = np.array([float(res.get_value(s)) for s in range(exact.nr_states)])
    return stormpy.build_model(prog), values


@pytest.mark.parametrize(
    "path, reward, label",
    [
        (files.prism_mdp_coin_2_2, "steps", "finished"),
        (EXAMPLES / "mdp" / "csma2-2.nm", "time", "all_delivered"),
        (files.prism_mdp_maze, "", "goal"),
    ],
)
@pytest.mark.parametrize("sense", ["min", "max"])
def test_until_gives_storms_exact_values(path, reward, label, sense):
    braces = f'{{"{reward}"}}' if reward else ""
    model, ref = _storm_values(path, f'R{braces}{sense}=? [F "{label}"]')
    m = MDP.from_storm(model)
    assert m.n_states == model.nr_states and m.n_pairs == model.nr_choices
    metric = reward or "default"
    for method in ("pi", "lp", "vi"):
        r = solve(m, Objective({metric: 1.0}, sense=sense), until=label, method=method)
        assert np.array_equal(np.isinf(r.values), np.isinf(ref)), method
        fin = np.isfinite(ref)
        np.testing.assert_allclose(r.values[fin], ref[fin], rtol=1e-9, atol=1e-12)
        start = model.initial_states[0]
        assert r.objective == pytest.approx(ref[start], rel=1e-9) or r.objective == ref[start]


def test_the_maze_maximum_is_infinite_as_storms():
    """Some policy walks into a wall for ever, so the maximum is +inf (Storm's too)."""
    model, ref = _storm_values(files.prism_mdp_maze, 'Rmax=? [F "goal"]')
    r = solve(MDP.from_storm(model), Objective({"default": 1.0}, sense="max"), until="goal")
    assert r.status == "unbounded" and r.objective == np.inf == ref[0]
    assert set(r.infinite_states) == set(np.flatnonzero(np.isinf(ref)))


def test_the_knuth_yao_die_takes_eleven_thirds_flips():
    model, ref = _storm_values(files.prism_dtmc_die, 'R{"coin_flips"}=? [F "done"]')
    m = MDP.from_storm(model)
    r = solve(m, Objective({"coin_flips": 1.0}), until="done")
    assert r.objective == pytest.approx(11 / 3, rel=1e-12) == ref[0]
    labelling = model.labeling
    for name in labelling.get_labels():
        assert set(np.flatnonzero(m.labels[name])) == set(labelling.get_states(name))


def _prism(tmp_path, text: str) -> Path:
    path = tmp_path / "model.nm"
    path.write_text(text)
    return path


TWO_REWARDS = """
mdp
module m
  s : [0..3] init 0;
  [fast] s=0 -> 0.9:(s'=3) + 0.1:(s'=1);
  [slow] s=0 -> 0.5:(s'=1) + 0.5:(s'=2);
  [fast] s=1 -> 0.8:(s'=3) + 0.2:(s'=0);
  [slow] s=1 -> 1:(s'=2);
  [go]  s=2 -> 0.6:(s'=3) + 0.4:(s'=2);
  [stay] s=3 -> 1:(s'=3);
endmodule
rewards "time"
  [fast] true : 1; [slow] true : 3; [go] true : 1;
endrewards
rewards "energy"
  [fast] true : 5; [slow] true : 1; [go] true : 1;
  s=2 : 0.5;
endrewards
label "goal" = s=3;
"""


def test_choice_labels_name_the_actions_and_rewards_add_up(tmp_path):
    """Built with choice labels, the actions are PRISM's; state and action rewards of one
    structure are summed per pair (energy at s=2: 1 for "go" plus 0.5 for the state)."""
    prog = stormpy.parse_prism_program(str(_prism(tmp_path, TWO_REWARDS)))
    options = stormpy.BuilderOptions()
    options.set_build_choice_labels(True)
    options.set_build_all_reward_models(True)
    options.set_build_all_labels(True)
    m = MDP.from_storm(stormpy.build_model(prog, options=options))
    assert set(m.actions) == {"fast", "slow", "go", "stay"}
    go = np.flatnonzero(np.asarray(m.actions)[m.action_of] == "go")
    assert m.metrics["energy"][go].tolist() == [1.5] and m.metrics["time"][go].tolist() == [1.0]


def test_a_budget_matches_storms_multi_objective_query(tmp_path):
    path = _prism(tmp_path, TWO_REWARDS)
    prog = stormpy.parse_prism_program(str(path))
    query = 'multi(R{"time"}min=? [F "goal"], R{"energy"}<=4 [F "goal"])'
    props = stormpy.parse_properties(query, prog)
    model = stormpy.build_model(prog, props)
    storm = stormpy.model_checking(model, props[0]).get_value(model.initial_states[0])
    m = MDP.from_storm(stormpy.build_model(prog))
    r = solve(m, Objective({"time": 1.0}), [Constraint("energy", at_most=4)], until="goal")
    assert r.objective == pytest.approx(storm, rel=1e-4)  # Storm's precision (docstring)
    assert r.metrics["energy"] == pytest.approx(4.0, rel=1e-12) and r.certificate.gap < 1e-9


def test_several_initial_states_start_uniformly(tmp_path):
    text = TWO_REWARDS.replace("s : [0..3] init 0;", "s : [0..3];").replace(
        'label "goal"', 'init s=0 | s=2 endinit\nlabel "goal"'
    )
    model = stormpy.build_model(stormpy.parse_prism_program(str(_prism(tmp_path, text))))
    m = MDP.from_storm(model)
    initial = np.zeros(m.n_states)
    initial[list(model.initial_states)] = 0.5
    np.testing.assert_array_equal(m.start_distribution, initial)


def test_other_objects_and_continuous_time_models_are_refused():
    with pytest.raises(InputError, match="model must be a stormpy sparse MDP or DTMC"):
        MDP.from_storm(object())
    prog = stormpy.parse_prism_program(str(EXAMPLES / "ctmc" / "tiny.sm"), prism_compatibility=True)
    ctmc = stormpy.build_model(prog)
    with pytest.raises(InputError, match="of type CTMC"):
        MDP.from_storm(ctmc)
