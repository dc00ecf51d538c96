"""
The eavesdropper unknown: beliefs, their number, LP against RVI
===============================================================

When the remote estimator does not know whether the eavesdropper received a packet
(Section IV of the paper), it holds the *belief* :math:`\\pi_e`, the law of the
eavesdropper's error covariance given the decisions so far, eq. (15) (belief_vector),
updated by :math:`\\Phi` at each decision. On an infinite horizon secopt truncates the
belief to N + 1 components by :math:`\\Phi^N` (Remark 4.1, belief_discret_remark) and
enumerates the beliefs reachable from the start. This tutorial counts them, solves the
shipped ``formulations/paper-infinite-information-unknown.toml`` by three methods, and
measures what knowing the eavesdropper's covariance is worth.
"""

# %%
# How many beliefs
# ----------------
# A truncated belief is determined by the last N decisions (each transmission resets the
# eavesdropper's covariance with probability :math:`\\lambda_e`), so from the start
# :math:`\\pi_e = e_0` there are :math:`2^{N+1} - 1` of them (the histories of length
# 0..N, counted by hand: :math:`\\sum_{j=0}^{N} 2^j`), and with the own counter
# :math:`n \\in \\{0..N\\}` the model has :math:`(N+1)(2^{N+1}-1)` states. secopt predicts
# the size before building anything (``Problem.state_count``), and refuses, with that
# size and advice, what would not fit.
import warnings
from pathlib import Path

import secopt

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
problem = secopt.load(ROOT / "formulations" / "paper-infinite-information-unknown.toml")
print(f"{'N':>3} {'states':>9}")
for N in range(4, 14):
    count = problem.replace(truncation=N).state_count()
    print(f"{N:3d} {count:9,d}")
    assert count == (N + 1) * (2 ** (N + 1) - 1)

# %%
# Three methods on one model
# --------------------------
# At N = 8 (4,599 states) the LP (Clarabel, then its Howard crossover), relative value
# iteration and policy iteration agree on the truncated model's optimum; each reports the
# value of its policy extended beyond N without truncation as ``objective``. The warning
# that the answer still depends on N is part of the answer (``notes``).
small = problem.replace(truncation=8)
model = small.model()
answers = {}
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    for solve in (secopt.solve_lp, secopt.solve_rvi, secopt.solve_pi):
        answers[solve.__name__] = solve(model, small.objective)
for name, r in answers.items():
    print(f"{name:9} truncated {r.truncated.objective:.12f}   untruncated {r.objective:.12f}")
print(answers["solve_lp"].notes[-1])
reference = answers["solve_pi"].truncated.objective
assert all(abs(r.truncated.objective - reference) <= 1e-10 * reference for r in answers.values())

# %%
# The policy is a threshold in the own counter for every belief (the analogue of
# Theorem 4.2, fixed_Pi_e_thm_partial_CSI_alt, which the report checks); beliefs are
# named by their decision history, oldest first.
print(answers["solve_lp"].summary())

# %%
# What knowing the eavesdropper is worth
# --------------------------------------
# The known-eavesdropper model on the same truncation can only do better: its policies
# see more. ``compare_known`` solves it as a benchmark; the difference of the truncated
# optima is the value of knowing :math:`P_e`.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    comparison = small.compare_known()
print(f"unknown {comparison.unknown.truncated.objective:.10f}")
print(f"known   {comparison.known.truncated.objective:.10f}")
print(f"value of knowing P_e: {comparison.value_of_information:.6g}")
for note in comparison.notes:
    print("note:", note)
assert comparison.known.truncated.objective <= comparison.unknown.truncated.objective + 1e-12

# %%
# The shipped file, by RVI
# ------------------------
# The shipped formulation's N = 10 has 22,517 states. RVI solves it in well under a second,
# the LP in tens of seconds (README, "Performance", has the measured times).
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    shipped = secopt.solve_rvi(problem.model(), problem.objective)
print(shipped.status, f"{shipped.objective:.12f}", shipped.metrics["transmission_rate"])
