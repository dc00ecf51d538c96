"""
Reproducing the paper's numerical section
=========================================

Section VII of the paper studies the system
:math:`A = \\begin{bmatrix}1.2 & 0.2\\\\ 0.3 & 0.8\\end{bmatrix}`, :math:`C = [1\\; 1]`,
:math:`Q = I`, :math:`R = 1` with reception probability 0.6. This tutorial regenerates
its infinite-horizon table *exactly* (the paper estimated it by Monte Carlo), its
threshold plots and a finite-horizon trade-off, and the infinite-horizon information
frontier. ``secopt reproduce --out DIR`` does all of it, with the unknown eavesdropper's
frontier and Monte Carlo columns too, in about a minute.
"""

# %%
# The infinite-horizon table, exact
# ---------------------------------
# The threshold policy "transmit iff :math:`n \\ge T`" of Theorem 3.4
# (infinite_horizon_unbounded_thm) has closed-form long-run metrics, without truncation
# (:func:`secopt.evaluate_threshold`). The paper's Table I gives Monte Carlo estimates;
# where its eavesdropper column is large, the exact value is infinite: the series behind
# it diverges (its reason is printed), and a finite simulation can only show a growing
# number.
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import secopt
from secopt.apps.reproduce import PAPER_TABLE

HERE = Path(__file__).parent if "__file__" in globals() else Path.cwd()  # sphinx-gallery: cwd
ROOT = next(p for p in (HERE, *HERE.resolve().parents) if (p / "formulations").is_dir())
paper = secopt.load(ROOT / "formulations" / "paper-finite-trace-known.toml")
system = paper.system
print(f"{'lambda_e':>8} {'T':>2} {'tr P exact':>12} {'paper':>7} {'tr P_e exact':>13} {'paper':>9}")
exact = {}
for lam_e in (0.6, 0.8):
    for T in range(1, 7):
        ev = secopt.evaluate_threshold(system, secopt.Channel(0.6, lam_e), T)
        exact[lam_e, T] = ev
        p_own, p_eve = PAPER_TABLE[lam_e][T]
        e_own, e_eve = ev.metrics["estimation_error"], ev.metrics["eavesdropper_error"]
        print(f"{lam_e:8} {T:2} {e_own:12.6f} {p_own:7.2f} {e_eve:13.6g} {p_eve:9.3g}")
print("why infinite at lambda_e = 0.6, T = 2:", exact[0.6, 2].reasons["eavesdropper_error"])

# %%
# An independent check of the own error: the receiver's post-decision counter has the
# stationary law :math:`\pi(j) = \pi_0` for :math:`j \le T` and
# :math:`\pi_0 (1-\lambda)^{j-T}` beyond, :math:`\pi_0 = \lambda / (1 + \lambda T)`
# (a birth-and-reset chain, derived by hand), so
# :math:`E[\mathrm{tr}\,P] = \sum_j \pi(j)\,\mathrm{tr}\,f^j(\bar P)`. The sum is
# computed here with plain numpy, iterating :math:`f(X) = AXA^T + Q`.
A, Q = np.asarray(system.A), np.asarray(system.Q)
lam = 0.6
for T in range(1, 7):
    pi0 = lam / (1 + lam * T)
    X, total = np.asarray(system.P_bar, dtype=float), 0.0
    for j in range(400):
        weight = pi0 if j <= T else pi0 * (1 - lam) ** (j - T)
        total += weight * np.trace(X)
        X = A @ X @ A.T + Q
    closed = exact[0.6, T].metrics["estimation_error"]
    assert abs(total - closed) <= 1e-9 * closed, (T, total, closed)
print("own error: the closed form agrees with the hand-derived series for T = 1..6")

# %%
# The eavesdropper's error where it is finite (lambda_e = 0.8, T = 1 and 2) is checked
# against the policy's value on a large truncated MDP (N = 150), a different computation:
# the truncated chain's stationary law, no generating function.
model = secopt.known_model(system, secopt.Channel(0.6, 0.8), 150)
n = model.layout.coordinate("n")  # the own counter of every state
for T in (1, 2):
    ev = secopt.evaluate_policy(model, (n >= T).astype(float))
    truncated, closed = (
        ev.metrics["eavesdropper_error"],
        exact[0.8, T].metrics["eavesdropper_error"],
    )
    print(f"T = {T}: truncated N = 150 {truncated:.10f}, closed form {closed:.10f}")
    assert abs(truncated - closed) <= 1e-6 * closed

# %%
# The threshold plots (finite horizon)
# ------------------------------------
# ``paper-finite-trace-known.toml`` is the paper's K = 10 study with the trace objective at
# beta = 0.7; the optimal decision at stages k = 4 and 6 over the reachable
# :math:`(n, n_e)` is the paper's Figs. threshold_plot and threshold_plot2.
finite = paper.solve()
fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
for ax, k in zip(axes, (4, 6), strict=True):
    grid = finite.stage_grid(k)[:k, :k]
    ax.imshow(grid, origin="lower", cmap="Greys", vmin=0, vmax=1)
    ax.set_title(f"stage k = {k}: black = transmit")
    ax.set_xlabel("n_e")
    ax.set_ylabel("n")
    # Theorem 3.3 (structural_thm_full_CSI_alt): a threshold in n for each n_e
    assert np.all(np.diff(grid, axis=0) >= 0), "not a threshold in n"
fig.tight_layout()

# %%
# The finite-horizon trade-off
# ----------------------------
# Over beta, exact dynamic programming (K = 10) for the known and the unknown
# eavesdropper. Knowing the eavesdropper's covariance can only help: the known optimum is
# never above the unknown one, a check that holds at every beta.
betas = np.round(np.arange(0.05, 0.96, 0.1), 2)
curves = {}
for pattern in ("known", "unknown"):
    fmodel = secopt.finite_model(system, paper.channel, 10, pattern)
    curves[pattern] = [
        secopt.solve_dp(fmodel, secopt.Objective.trace_tradeoff(b), 10) for b in betas
    ]
for known, unknown in zip(curves["known"], curves["unknown"], strict=True):
    assert known.objective <= unknown.objective + 1e-9 * abs(unknown.objective)
fig, ax = plt.subplots(figsize=(6, 4))
for pattern, marker in (("known", "o"), ("unknown", "s")):
    xs = [r.metrics["estimation_error"] for r in curves[pattern]]
    ys = [r.metrics["eavesdropper_error"] for r in curves[pattern]]
    ax.loglog(xs, ys, marker=marker, label=f"{pattern} eavesdropper")
ax.set_xlabel("tr E[P_k|k] (time average)")
ax.set_ylabel("tr E[P_e,k|k] (time average)")
ax.set_title("finite horizon K = 10, trace objective, beta = 0.05..0.95")
ax.legend()
ax.grid(alpha=0.3)

# %%
# The infinite-horizon information frontier
# -----------------------------------------
# :func:`secopt.frontier` traces the exact lower-left boundary of the achievable
# (own error, information) pairs of the truncated model (N = 10, the paper's) by adding
# vertices between weighted optima until no edge moves, and evaluates each vertex's
# policy on the untruncated model too. At N = 10 the two differ (the truncated model
# charges :math:`f^{10}` where the true error keeps growing): the figure shows both. Its
# left end is "always transmit", checked against an independent evaluation of that
# policy on the truncated model and against the closed form on the untruncated one.
known10 = secopt.load(ROOT / "formulations" / "paper-infinite-information-known.toml")
model10 = known10.model()
front = secopt.frontier(model10, "estimation_error", "information", points=20, x_max=40.0)
always_truncated = secopt.evaluate_policy(model10, np.ones(model10.n_states)).metrics
always_exact = secopt.evaluate_threshold(system, known10.channel, 0).metrics
print(
    f"left end, truncated:   {front.points[0, 0]:.12f} (policy evaluated: "
    f"{always_truncated['estimation_error']:.12f})"
)
left = front.untruncated[0].metrics["estimation_error"]
print(f"left end, untruncated: {left:.12f} (closed form: {always_exact['estimation_error']:.12f})")
assert abs(front.points[0, 0] - always_truncated["estimation_error"]) <= 1e-9 * left
assert abs(left - always_exact["estimation_error"]) <= 1e-9 * left
exact_xy = np.array(
    [(u.metrics["estimation_error"], u.metrics["information"]) for u in front.untruncated]
)
fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(front.points[:, 0], front.points[:, 1], "-", label="truncated model's frontier")
ax.plot(exact_xy[:, 0], exact_xy[:, 1], "o", ms=3, label="its vertices, untruncated")
ax.set_xlabel("tr E[P_k|k]")
ax.set_ylabel("E[I_e,k] (nats)")
ax.set_title("infinite horizon, N = 10, known eavesdropper")
ax.legend()
ax.grid(alpha=0.3)
