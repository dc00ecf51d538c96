"""
Your own MDP and CMDP
=====================

secopt's core knows nothing of sensors or eavesdroppers: any finite MDP, with metrics of
your own names, under the average-cost (unichain or multichain), discounted or
finite-horizon criterion, with budgets on any metric. This tutorial poses the textbook
machine-replacement model (the :doc:`own-models guide </own-models>` has the API
tables) and checks every answer against a brute-force computation written here with
numpy and scipy alone.

Machine replacement: wear 0..3; keeping costs wear² and wears the machine by one with
probability 1/2 (wear 3 stays); repairing costs 6, counts one unit of downtime and
restores wear 0.
"""

# %%
# The model
# ---------
import itertools

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linprog

import secopt

S = 4
keep = np.zeros((S, S))
for s in range(S):
    keep[s, s] += 0.5
    keep[s, min(s + 1, S - 1)] += 0.5
repair = np.zeros((S, S))
repair[:, 0] = 1.0
P = np.stack([keep, repair])  # (A, S, S)
cost = np.column_stack([np.arange(S) ** 2.0, np.full(S, 6.0)])  # (S, A)
downtime = np.column_stack([np.zeros(S), np.ones(S)])
machine = secopt.MDP.from_arrays(
    P, {"cost": cost, "downtime": downtime}, actions=("keep", "repair")
)
objective = secopt.Objective({"cost": 1.0})

# %%
# Average cost, three methods
# ---------------------------
# ``secopt.solve`` defaults to multichain policy iteration; the LP and RVI are independent
# methods on the same model.
result = secopt.solve(machine, objective)
print(result.summary())
gains = {m: secopt.solve(machine, objective, method=m).objective for m in ("pi", "lp", "rvi")}
print(gains)


# %%
# Brute force: the machine has :math:`2^4 = 16` deterministic policies. For each, the
# stationary law :math:`p` solves :math:`p P_\pi = p`, :math:`\sum p = 1` (every policy
# here has one recurrent class, so it is unique), and the gain is :math:`p \cdot c_\pi`.
def brute_force_gain(actions):
    P_pi = P[list(actions), np.arange(S), :]
    c_pi = cost[np.arange(S), list(actions)]
    system = np.vstack([P_pi.T - np.eye(S), np.ones(S)])
    p = np.linalg.lstsq(system, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    return float(p @ c_pi)


best = min(itertools.product((0, 1), repeat=S), key=brute_force_gain)
print("best deterministic policy", [machine.actions[a] for a in best], brute_force_gain(best))
for value in gains.values():
    assert abs(value - brute_force_gain(best)) <= 1e-12

# %%
# Discounted and finite horizon
# -----------------------------
# With ``discount=0.9`` the values are discounted totals (QuantEcon's ``DiscreteDP``
# convention). Plain value iteration, 600 sweeps (:math:`0.9^{600} < 10^{-27}`), is the
# reference; a 5-step horizon from a new machine is checked by backward induction.
discounted = secopt.solve(machine, objective, discount=0.9)
v = np.zeros(S)
for _ in range(600):
    v = np.min(cost + 0.9 * np.einsum("ast,t->sa", P, v), axis=1)
print("secopt", np.round(discounted.values, 9))
print("VI    ", np.round(v, 9))
assert np.allclose(discounted.values, v, rtol=1e-12, atol=0)

finite = secopt.solve(machine, objective, horizon=5)
J = np.zeros(S)
for _ in range(5):
    J = np.min(cost + np.einsum("ast,t->sa", P, J), axis=1)
print("5 steps from wear 0:", finite.objective, "backward induction:", J[0])
assert abs(finite.objective - J[0]) <= 1e-12 * J[0]

# %%
# QuantEcon's state-action form
# -----------------------------
# The same model as a list of admissible pairs (``s_indices``, ``a_indices``), with one
# row of P and one value per metric for each pair, gives the same answers.
s_idx, a_idx = np.repeat(np.arange(S), 2), np.tile([0, 1], S)
pairs = secopt.MDP.from_pairs(
    s_idx,
    a_idx,
    P[a_idx, s_idx, :],
    {"cost": cost[s_idx, a_idx], "downtime": downtime[s_idx, a_idx]},
)
again = secopt.solve(pairs, objective, discount=0.9)
assert np.allclose(again.values, discounted.values, rtol=1e-13, atol=0)

# %%
# A CMDP: a budget on the downtime
# --------------------------------
# At most 0.1 repairs per step. The optimum randomizes in one state (one binding budget,
# Altman 1999, Theorem 3.8); the multiplier is the budget's shadow price, and a duality
# certificate computed by policy iteration on the Lagrangian bounds the gap.
budget = secopt.Constraint("downtime", at_most=0.1)
design = secopt.solve(machine, objective, budget)
print(design.summary())

# %%
# The reference is the occupation-measure LP written out by hand and solved by HiGHS
# (scipy): variables :math:`x(s,a) \ge 0` with :math:`\sum_a x(j,a) = \sum_{s,a}
# P(j|s,a)\,x(s,a)`, :math:`\sum x = 1` and :math:`\sum d \cdot x \le 0.1`. Its inequality
# marginal is minus the multiplier.
flow = np.zeros((S, S * 2))
for s, a in itertools.product(range(S), range(2)):
    flow[s, 2 * s + a] += 1.0
    flow[:, 2 * s + a] -= P[a, s, :]
reference = linprog(
    cost.ravel(),
    A_ub=downtime.ravel()[None, :],
    b_ub=[0.1],
    A_eq=np.vstack([flow, np.ones(2 * S)]),
    b_eq=np.r_[np.zeros(S), 1.0],
    method="highs",
)
print("HiGHS", reference.fun, "multiplier", -reference.ineqlin.marginals[0])
print("secopt", design.objective, "multiplier", design.bounds[0].multiplier)
assert abs(design.objective - reference.fun) <= 1e-12 * reference.fun
assert (
    abs(design.bounds[0].multiplier + reference.ineqlin.marginals[0])
    <= 1e-9 * design.bounds[0].multiplier
)

# %%
# The (downtime, cost) trade-off
# ------------------------------
# :func:`secopt.frontier` works on any two metrics of any model: the exact convex boundary
# of what the machine can achieve, and the budget design on it.
front = secopt.frontier(machine, "downtime", "cost", x_max=0.5)
print(front.vertices)
fig, ax = plt.subplots(figsize=(5, 3.6))
ax.plot(front.points[:, 0], front.points[:, 1], "-", label="exact frontier")
ax.plot(front.vertices[:, 0], front.vertices[:, 1], "o", ms=4, label="deterministic optima")
ax.plot([0.1], [design.objective], "s", color="C3", label="downtime <= 0.1")
ax.set_xlabel("downtime per step")
ax.set_ylabel("cost per step")
ax.legend()
ax.grid(alpha=0.3)
assert (
    abs(np.interp(0.1, front.vertices[:, 0], front.vertices[:, 1]) - design.objective)
    <= 1e-12 * design.objective
)
