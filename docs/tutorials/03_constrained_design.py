"""
Constrained design: budgets, randomized basic policies, multipliers, frontiers
==============================================================================

A designer rarely has a weight beta; they have a budget. "Keep my own error
:math:`\\mathrm{tr}\\,E[P] \\le 6` and leak as little information as possible" is a
constrained MDP (Altman 1999). Its optimum is in general *randomized*, in at most as many
states as there are binding budgets (Ross 1989), and each budget has a multiplier: the
shadow price of relaxing it. This tutorial solves the shipped
``formulations/design-min-information-error-budget.toml`` and checks each of those claims
independently.
"""

# %%
# The design
# ----------
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import secopt

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
path = ROOT / "formulations" / "design-min-information-error-budget.toml"
design = secopt.load(path)
result = design.solve()
print(result.summary())

# %%
# The answer's parts
# ------------------
# ``bounds`` holds each budget's value under the design, its multiplier and whether it
# binds; ``basis`` says where the policy randomizes; ``certificate`` is the duality gap
# between the design's value and the Lagrangian dual, computed by policy iteration
# independently of the LP.
bound = result.bounds[0]
print(bound)
print(result.basis)
print(result.certificate)
state = result.basis.randomized[0]
print("randomized state", design.model().layout.coordinates(state), result.policy[state])
assert len(result.basis.randomized) <= sum(b.active for b in result.bounds)  # Ross 1989
assert result.certificate.gap <= 1e-9

# %%
# The multiplier is a shadow price
# --------------------------------
# The optimal value :math:`V(b)` is convex and non-increasing in the budget b, and
# :math:`-V'(b)` is the multiplier where it is differentiable. Convexity brackets it by
# the difference quotients of two more designs, at :math:`b \\pm \\delta`, solved from
# scratch:
delta = 0.05
values = {}
for b in (6.0 - delta, 6.0 + delta):
    values[b] = secopt.load(path, [f"constraint.0.at_most={b}"]).solve().truncated.objective
V = result.truncated.objective
left = (values[6.0 - delta] - V) / delta
right = (V - values[6.0 + delta]) / delta
print(f"{right:.6f} <= multiplier {bound.multiplier:.6f} <= {left:.6f}")
assert right - 1e-9 <= bound.multiplier <= left + 1e-9

# %%
# The design lies on the trade-off frontier
# -----------------------------------------
# :func:`secopt.frontier` computes the exact lower boundary of the achievable
# (own error, information) pairs by weighted unconstrained solves alone. The budget
# design's value must be that boundary at x = 6, an independent route to the same number.
model = design.model()
front = secopt.frontier(model, "estimation_error", "information", points=40, x_max=8.0)
# the boundary is piecewise linear between its vertices (deterministic optima)
on_frontier = np.interp(6.0, front.vertices[:, 0], front.vertices[:, 1])
print(f"frontier at x = 6: {on_frontier:.10f}; the design: {V:.10f}")
assert abs(on_frontier - V) <= 1e-9 * V

fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(front.points[:, 0], front.points[:, 1], "-", label="exact frontier (N = 60)")
ax.plot(front.vertices[:, 0], front.vertices[:, 1], ".", color="C0", label="its vertices")
ax.plot([6.0], [V], "o", color="C3", label="design: tr E[P] <= 6")
ax.axvline(6.0, color="C3", lw=0.8, ls=":")
ax.set_xlabel("tr E[P_k|k]")
ax.set_ylabel("E[I_e,k] (nats)")
ax.set_title("least information leaked under an error budget")
ax.legend()
ax.grid(alpha=0.3)

# %%
# Two budgets, and budgets that cannot hold together
# --------------------------------------------------
# Any number of bounds, on any metric. Too tight a pair is refused with the least value
# one of them can reach under the other (exit code 3 on the command line):
tight = [
    secopt.Constraint("estimation_error", at_most=6.5),
    secopt.Constraint("transmission_rate", at_most=0.55),
]
try:
    secopt.solve_lp(model, design.objective, tight)
except secopt.InfeasibleError as exc:
    print("infeasible:", exc)
    least = float(str(exc).split("least estimation_error is ")[1].split()[0])
    assert least > 6.5

# %%
# With room for both, each design is certified; it randomizes in at most as many states as
# there are binding budgets.
two = secopt.solve_lp(
    model,
    design.objective,
    [
        secopt.Constraint("estimation_error", at_most=6.6),
        secopt.Constraint("transmission_rate", at_most=0.55),
    ],
)
for b in two.bounds:
    print(f"{b.metric} {b.sense} {b.bound}: value {b.value:.10f}, multiplier {b.multiplier:.6g}")
print(two.basis, two.certificate.gap)
assert len(two.basis.randomized) <= sum(b.active for b in two.bounds)
assert all(b.truncated_value <= b.bound * (1 + 1e-9) for b in two.bounds)
