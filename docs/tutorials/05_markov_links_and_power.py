"""
Markov-modulated links and power levels
=======================================

Real links are bursty: a Gilbert–Elliott channel (Gilbert 1960, Elliott 1963) alternates
between a good and a bad state, and the receiver and the eavesdropper hear differently in
each. Sensors often have several power levels too. secopt models both, beyond the paper's
i.i.d. link: the state is :math:`(n, n_e, c)` with the channel state c, and the decision
may depend on what the sensor knows of c (``observed``: ``"current"`` or ``"previous"``).
The eavesdropper may be known or unknown (the last section). The docs'
:doc:`conventions page </conventions>` gives the timing.
"""

# %%
# A Gilbert–Elliott link
# ----------------------
import warnings

import matplotlib.pyplot as plt
import numpy as np

import secopt
from secopt.models.extension import estimation

system = secopt.System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], [[1, 0], [0, 1]], [[1]])
link = secopt.MarkovChannel(
    [[0.9, 0.1], [0.3, 0.7]],
    reception=[0.9, 0.4],
    eavesdrop=[0.7, 0.2],
    states=["good", "bad"],
    observed="current",
)
objective = secopt.Objective.information_tradeoff(0.1)
problem = secopt.Problem(system, link, objective, truncation=40)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    result = problem.solve()
print(result.summary())

# %%
# The decisions per channel state: the sensor transmits sooner when the link is bad,
# where the eavesdropper hears little.
grid = result.grid()  # (n, n_e, c)
fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
for c, ax in enumerate(axes):
    ax.imshow(grid[:12, :12, c], origin="lower", cmap="Greys", vmin=0, vmax=1)
    ax.set_title(f"channel {link.states[c]}: black = transmit")
    ax.set_xlabel("n_e")
    ax.set_ylabel("n")
fig.tight_layout()

# %%
# A threshold per channel state, exact
# ------------------------------------
# :func:`secopt.evaluate_link_threshold` evaluates "transmit iff n >= T(c)" without any
# truncation. It is checked here against the same policy on a large truncated model
# (N = 150), where the truncation error is far below the tolerance: a different
# computation (the truncated chain's stationary law).
thresholds = (2, 0)
exact = secopt.evaluate_link_threshold(system, link, thresholds)
big = secopt.known_model(system, link, 150)
n, c = big.layout.coordinate("n"), big.layout.coordinate("c")
policy = (n >= np.asarray(thresholds)[c]).astype(float)
truncated = secopt.evaluate_policy(big, policy).metrics
for metric in ("estimation_error", "information", "transmission_rate"):
    print(f"{metric:18} exact {exact.metrics[metric]:.12f}   N = 150 {truncated[metric]:.12f}")
    assert abs(exact.metrics[metric] - truncated[metric]) <= 1e-8 * abs(exact.metrics[metric])

# %%
# One channel state is the paper's link
# -------------------------------------
# A Markov link whose two states are identical is the i.i.d. link: the optimum must be the
# paper's model's, to rounding. This checks the whole Markov construction against the
# i.i.d. one.
same = secopt.MarkovChannel([[0.5, 0.5], [0.2, 0.8]], reception=[0.6, 0.6], eavesdrop=[0.6, 0.6])
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    markov = secopt.solve_lp(secopt.known_model(system, same, 30), objective)
    iid = secopt.solve_lp(secopt.known_model(system, secopt.Channel(0.6, 0.6), 30), objective)
print(f"Markov link with identical states {markov.truncated.objective:.14f}")
print(f"i.i.d. link                      {iid.truncated.objective:.14f}")
assert abs(markov.truncated.objective - iid.truncated.objective) <= 1e-12 * iid.truncated.objective

# %%
# Two power levels under two budgets
# ----------------------------------
# ``formulations/power-two-levels-energy-budget.toml``: level 2 costs three times the
# power of level 1 and is heard better by both; the sensor learns the channel state from
# feedback (``observed = "previous"``). Minimise the information leaked subject to
# :math:`\mathrm{tr}\,E[P] \le 6.5` and an energy budget of 0.55 per step. Both budgets
# bind, so the optimum randomizes in (at most) two states; the report shows the level per
# state (``0`` wait, ``1``/``2`` the level, ``p`` randomized).
from pathlib import Path  # noqa: E402

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
power = secopt.load(ROOT / "formulations" / "power-two-levels-energy-budget.toml")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    design = power.solve()
for b in design.bounds:
    print(
        f"{b.metric} {b.sense} {b.bound}: truncated value {b.truncated_value:.12f}, "
        f"multiplier {b.multiplier:.6g}"
    )
print("randomized states:", [power.model().layout.coordinates(s) for s in design.basis.randomized])
assert len(design.basis.randomized) <= 2
assert all(abs(b.truncated_value - b.bound) <= 1e-9 * b.bound for b in design.bounds if b.active)

# %%
# Monte Carlo of the design
# -------------------------
# :func:`secopt.simulate` runs on these links too: the observed channel state picks the
# action (the randomized states are followed with their probability), the slot's state and
# the outcomes are drawn from the link. The means must lie within five half-widths of the
# design's exact values (its untruncated evaluation): an independent check of the model's
# transition structure. ``eavesdropper_error`` is infinite here (heavy-tailed), so it is
# left out.
grid = design.policy.reshape(design.model.layout.shape + (design.model.n_actions,))
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.HeavyTailWarning)
    sim = secopt.simulate(power.system, power.channel, grid, steps=20000, runs=40, seed=3)
for metric in ("estimation_error", "information", "transmission_rate", "energy"):
    mean, hw, ref = sim.mean[metric], sim.half_width[metric], design.metrics[metric]
    print(f"{metric:18} Monte Carlo {mean:.5f} +- {hw:.5f}   exact {ref:.5f}")
    assert abs(mean - ref) <= 5 * hw, metric

# %%
# The eavesdropper unknown on this link
# -------------------------------------
# When the sensor cannot tell what the eavesdropper heard, it tracks a belief over the
# eavesdropper's counter, moved at each slot by that slot's eavesdrop probability
# :math:`\lambda_e(\ell, c)` (:mod:`secopt.models.unknown`). The state is then
# (n, belief, channel state), and the beliefs are the histories of the distinct eavesdrop
# probabilities: ``(Q^{N+1} - 1)/(Q - 1)`` of them with ``Q - 1`` distinct values. Two
# checks: knowing the eavesdropper's counter can only help (the known optimum is never
# worse, to rounding), and the unknown model on a link with identical states is the i.i.d.
# unknown model.
gilbert = secopt.load(ROOT / "formulations" / "markov-unknown-gilbert-elliott.toml")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", secopt.TruncationWarning)
    comparison = gilbert.compare_known("rvi")
    same_unknown = secopt.solve_rvi(secopt.unknown_model(system, same, 6), objective)
    iid_unknown = secopt.solve_rvi(
        secopt.unknown_model(system, secopt.Channel(0.6, 0.6), 6), objective
    )
beliefs = estimation(gilbert.model()).params.beliefs  # the counter model's own data
print(f"{beliefs.vectors.shape[0]} beliefs over symbols {beliefs.alphabet.tolist()}")
print(f"unknown - known = {comparison.value_of_information:.3g} (value of knowing P_e)")
assert beliefs.vectors.shape[0] == (3**6 - 1) // 2 and comparison.value_of_information >= 0
print(
    f"identical states {same_unknown.truncated.objective:.14f}, i.i.d. {iid_unknown.truncated.objective:.14f}"
)
assert abs(same_unknown.truncated.objective - iid_unknown.truncated.objective) <= 1e-12 * abs(
    iid_unknown.truncated.objective
)
