"""
Quick start: the paper's infinite-horizon trade-off
===================================================

The first command of the README's quick start solves a shipped formulation,
``formulations/paper-infinite-information-known-converged.toml``: the paper's
infinite-horizon information trade-off (eq. (21), infinite_horizon_problem_full_CSI)

.. math:: \\min\\; 0.7\\,\\mathrm{tr}\\,E[P_{k|k}] + 0.3\\,E[I_{e,k}]

with reception and eavesdrop probabilities 0.6, the eavesdropper's covariance known, on the
truncation N = 100 where the optimum has converged. This tutorial does the same from
Python, reads the report, and reads the JSON that ``secopt solve --json`` prints.
"""

# %%
# Load and solve
# --------------
# :func:`secopt.load` reads a formulation file into a :class:`~secopt.problem.Problem`; its
# ``[solve] method = "all"`` solves by the LP and cross-checks against relative value
# iteration and policy iteration.
import json
from pathlib import Path

import secopt

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
problem = secopt.load(ROOT / "formulations" / "paper-infinite-information-known-converged.toml")
result = problem.solve()
print(result.status, result.objective)

# %%
# The report
# ----------
# ``summary()`` is what ``secopt solve`` prints: the objective and the metrics (values of
# the returned policy on the *untruncated* model), the policy on the state grid
# (``1`` transmit, ``0`` wait; rows are the own counter n, columns the eavesdropper's n_e),
# the truncation, the threshold-structure check (Theorem 5.7, infinite_horizon_thm), the
# chain's structure and the cross-check.
print(result.summary())

# %%
# The JSON
# --------
# ``to_dict()`` is the object ``--json`` prints; its keys are the contract of the
# :doc:`output page </output>`.
record = result.to_dict()
print(sorted(record))
print(json.dumps(record["metrics"], indent=1))
print(json.dumps(record["metric_status"], indent=1))

# %%
# Independent checks
# ------------------
# Three algorithms that share nothing but the exact evaluation of the final policy agree:
# the LP (after its crossover), relative value iteration and policy iteration. They
# optimise the truncated model, so their truncated objectives are compared.
model = problem.model()
objective = problem.objective
lp = secopt.solve_lp(model, objective)
rvi = secopt.solve_rvi(model, objective)
pi = secopt.solve_pi(model, objective)
values = {
    "lp": lp.truncated.objective,
    "rvi": rvi.truncated.objective,
    "pi": pi.truncated.objective,
}
print(values)
spread = max(values.values()) - min(values.values())
assert spread <= 1e-12 * abs(lp.truncated.objective), values

# %%
# The answer is also the one pinned by the regression tests (computed before the layered
# redesign.
pins = json.loads((ROOT / "tests/regression/pinned_formulations.json").read_text())
pinned = pins["formulations"]["paper-infinite-information-known-converged"]
print("pinned objective", pinned["objective"], "now", result.objective)
assert abs(result.objective - pinned["objective"]) <= 1e-9 * abs(pinned["objective"])

# %%
# A less trivial trade-off
# ------------------------
# At beta = 0.7 the own error weighs so much that transmitting in every state is optimal
# (``transmission_rate`` 1). With beta = 0.05 information weighs more and the optimum is
# a threshold policy in the own counter n (Theorem 5.7): wait right after a success
# (n = 0), transmit from n = 1 on. The eavesdropper's error under it is infinite, an exact
# statement about the untruncated model that ``metric_status`` and ``metric_reasons`` give.
leaky = secopt.Objective.information_tradeoff(0.05)
small = secopt.known_model(problem.system, problem.channel, 40)
threshold = secopt.solve_lp(small, leaky)
print(threshold.metric_status)
print(threshold.metric_reasons)
print(threshold.grid()[:8, :12])
check = secopt.solve_pi(small, leaky)
assert abs(check.truncated.objective - threshold.truncated.objective) <= 1e-12 * abs(
    threshold.truncated.objective
)
