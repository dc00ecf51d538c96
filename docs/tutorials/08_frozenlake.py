"""
FrozenLake from gymnasium: discounted and average reward
========================================================

gymnasium's toy-text environments publish their whole transition table,
``env.unwrapped.P[s][a] = [(p, s', r, terminated), ...]``, so they are finite MDPs that
secopt solves exactly. :meth:`secopt.MDP.from_gymnasium` reads the table (summing the
duplicate successors of slippery moves against a wall) and names the reward ``reward``:
gymnasium *maximises* it, so the objective says ``sense="max"``.

Two readings of an episode's end (``terminated``):

* ``terminal="absorb"`` (default): one added absorbing state of reward 0, so the
  discounted total is the episode's discounted reward;
* ``terminal="restart"``: a new episode starts from the initial distribution, so the
  long-run average reward per step is the success rate per step.

Each answer is checked against value iteration written here in numpy.
"""

# %%
# The model
# ---------
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import secopt

env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
lake = secopt.MDP.from_gymnasium(env)
print(lake.n_states, "states (16 cells and the added end state),", lake.n_pairs, "pairs")
reward = secopt.Objective({"reward": 1.0}, sense="max")

# %%
# Discounted reward (0.99)
# ------------------------
# The value of the start is the discounted probability of reaching the goal.
discounted = secopt.solve(lake, reward, discount=0.99)
print(discounted.status, discounted.objective)


# %%
# The same by value iteration on gymnasium's own table, written here: the Bellman
# operator of the episode (a terminated transition ends it) iterated to a fixed point.
def numpy_vi(P, beta, sweeps=20000):
    v = np.zeros(len(P))
    for _ in range(sweeps):
        q = np.array([[sum(p * (r + beta * v[t] * (not done)) for p, t, r, done in P[s][a])
                       for a in range(4)] for s in range(len(P))])  # fmt: skip
        new = q.max(axis=1)
        if np.max(np.abs(new - v)) < 1e-15:
            break
        v = new
    return v, q.argmax(axis=1)


v_ref, greedy = numpy_vi(env.unwrapped.P, 0.99)
assert np.allclose(discounted.values[:16], v_ref, rtol=1e-9, atol=1e-12)
print("largest difference to numpy VI:", np.max(np.abs(discounted.values[:16] - v_ref)))

# %%
# The policy on the grid
# ----------------------
# ``result.sigma`` is the action per state (gymnasium's 0 left, 1 down, 2 right, 3 up).
desc = env.unwrapped.desc.astype(str)
arrows = {0: (-1, 0), 1: (0, -1), 2: (1, 0), 3: (0, 1)}
fig, ax = plt.subplots(figsize=(4, 4))
ax.imshow(discounted.values[:16].reshape(4, 4), cmap="Blues")
for s in range(16):
    row, col = divmod(s, 4)
    ax.text(col, row + 0.35, desc[row, col], ha="center", va="center", fontsize=8)
    if desc[row, col] in "SF":
        dx, dy = arrows[int(discounted.sigma[s])]
        ax.arrow(col - 0.2 * dx, row + 0.2 * dy, 0.3 * dx, -0.3 * dy, head_width=0.12)
ax.set_xticks([]), ax.set_yticks([])
ax.set_title("FrozenLake 4x4: optimal moves, value (discount 0.99)")
plt.show()

# %%
# Average reward per step (episodes restart)
# ------------------------------------------
# With restarts every policy's chain is one recurrent class, and the average reward per
# step is (success probability per episode) / (expected episode length).
restart = secopt.MDP.from_gymnasium(env, terminal="restart")
rate = secopt.solve(restart, reward)
lp = secopt.solve(restart, reward, method="lp")
print(rate.status, rate.objective, "by PI;", lp.objective, "by the LP")
assert abs(rate.objective - lp.objective) <= 1e-12 * max(1.0, rate.objective)

# %%
# An independent check of that rate: the policy's success probability and episode length
# from numpy's linear solves on the absorbing model (transient cells only).
sigma = rate.sigma
P = env.unwrapped.P
Q, win = np.zeros((16, 16)), np.zeros(16)
for s in range(16):
    for p, t, r, done in P[s][int(sigma[s])]:
        win[s] += p * r
        if not done:
            Q[s, t] += p
start = np.flatnonzero(env.unwrapped.initial_state_distrib)[0]
N = np.linalg.inv(np.eye(16) - Q)
success, length = (N @ win)[start], N.sum(axis=1)[start]
print(f"success {success:.6f} per episode of {length:.4f} steps: rate {success / length:.12f}")
assert abs(success / length - rate.objective) <= 1e-9 * rate.objective
