"""
A PRISM model through stormpy: expected steps to a target, then with a budget
=============================================================================

Storm builds PRISM and JANI models into sparse MDPs; :meth:`secopt.MDP.from_storm` reads
one (each reward model a metric of its own name, each label a state mask in
``m.labels``), and ``solve(..., until="label")`` is Storm's ``R{"r"}min=? [F "label"]``:
the expected total until the label is first reached (``sense="max"`` for ``Rmax``).
secopt adds what a CMDP gives: the same query with a budget on a second reward, with its
multiplier and a duality certificate. Every number is compared with Storm's own.
"""

# %%
# Storm's consensus example: minimum and maximum expected steps
# -------------------------------------------------------------
# Two processes flip coins until they agree (``coin2-2.nm``, shipped with stormpy); the
# reward ``steps`` counts the steps, the label ``finished`` marks agreement. Storm's exact
# answers come from its model built over rationals.
import tempfile
from pathlib import Path

import stormpy
import stormpy.examples.files as files

import secopt

program = stormpy.parse_prism_program(files.prism_mdp_coin_2_2)
consensus = secopt.MDP.from_storm(stormpy.build_model(program))
print(consensus.n_states, "states,", consensus.n_pairs, "choices; labels", sorted(consensus.labels))


def storm_exact(program, query):
    props = stormpy.parse_properties(query, program)
    model = stormpy.build_model[stormpy.Rational](program, props)
    return stormpy.model_checking(model, props[0]).get_value(model.initial_states[0])


for sense in ("min", "max"):
    ours = secopt.solve(
        consensus, secopt.Objective({"steps": 1.0}, sense=sense), until="finished"
    ).objective
    theirs = storm_exact(program, f'R{{"steps"}}{sense}=? [F "finished"]')
    print(f"{sense}: secopt {ours!r}, Storm {theirs} (exact)")
    assert abs(ours - float(theirs)) <= 1e-12 * float(theirs)

# %%
# A model with two rewards, and a budget
# --------------------------------------
# A job is done fast (time 1, energy 5) or slowly (time 3, energy 1), and a slow start
# may have to wait in state 2 (time 1 and energy 1 per try, plus 0.5 energy for the
# state). Minimise the expected time to ``done`` with at most 4.5 units of energy expected.
PRISM = """
mdp
module job
  s : [0..3] init 0;
  [fast] s=0 -> 0.9:(s'=3) + 0.1:(s'=1);
  [slow] s=0 -> 0.5:(s'=1) + 0.5:(s'=2);
  [fast] s=1 -> 0.8:(s'=3) + 0.2:(s'=0);
  [slow] s=1 -> 1:(s'=2);
  [try]  s=2 -> 0.6:(s'=3) + 0.4:(s'=2);
  [idle] s=3 -> 1:(s'=3);
endmodule
rewards "time"
  [fast] true : 1; [slow] true : 3; [try] true : 1;
endrewards
rewards "energy"
  [fast] true : 5; [slow] true : 1; [try] true : 1;
  s=2 : 0.5;
endrewards
label "done" = s=3;
"""
path = Path(tempfile.mkdtemp()) / "job.nm"
path.write_text(PRISM)
program = stormpy.parse_prism_program(str(path))
options = stormpy.BuilderOptions()
options.set_build_choice_labels(True)  # the actions keep PRISM's names
options.set_build_all_reward_models(True)
options.set_build_all_labels(True)
job = secopt.MDP.from_storm(stormpy.build_model(program, options=options))
print("actions:", job.actions)

time = secopt.Objective({"time": 1.0})
free = secopt.solve(job, time, until="done")
print(free.summary())
budget = secopt.solve(job, time, [secopt.Constraint("energy", at_most=4.5)], until="done")
print(budget.summary())
assert budget.certificate.gap < 1e-9 and budget.metrics["energy"] <= 4.5 + 1e-12

# %%
# Storm's multi-objective query asks the same question. Its answer is approximate (to
# its default precision, 1e-4 relative); secopt's is the LP's basic optimum, certified by
# the Lagrangian's policy iteration.
query = 'multi(R{"time"}min=? [F "done"], R{"energy"}<=4.5 [F "done"])'
props = stormpy.parse_properties(query, program)
storm_model = stormpy.build_model(program, props)
storm = stormpy.model_checking(storm_model, props[0]).get_value(storm_model.initial_states[0])
print(f"secopt {budget.objective!r}, Storm multi-objective {storm!r}")
assert abs(budget.objective - storm) <= 1e-4 * storm
print("multiplier of the energy budget:", budget.bounds[0].multiplier)
