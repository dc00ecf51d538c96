"""
Moving over from pymdptoolbox or QuantEcon
==========================================

Your model stays as it is: :meth:`secopt.MDP.from_mdptoolbox` takes pymdptoolbox's
``(P, R)`` in every form it accepts, :meth:`secopt.MDP.from_quantecon` a QuantEcon
``DiscreteDP``. Both packages maximise a reward; secopt names it ``reward`` and says so
with ``sense="max"`` (minimising a metric named ``reward`` warns). What changes:

========================================  ==================================================================
pymdptoolbox / QuantEcon                  secopt
========================================  ==================================================================
``PolicyIteration(P, R, 0.96).run()``     ``solve(m, Objective({"reward": 1}, sense="max"), discount=0.96)``
``ddp.solve(method="policy_iteration")``  the same, with ``discount=ddp.beta``
``.V`` / ``res.v``                        ``result.values``
``.policy`` / ``res.sigma``               ``result.sigma`` (``result.policy``: probabilities)
``RelativeValueIteration(...).run()``     ``solve(m, objective)`` (average reward), exact
``.average_reward``                       ``result.objective``
(none)                                    budgets: ``solve(m, objective, [Constraint(...)])``
========================================  ==================================================================
"""

# %%
# pymdptoolbox's forest management example
# ----------------------------------------
import mdptoolbox.example
import mdptoolbox.mdp
import numpy as np
import quantecon as qe

import secopt

P, R = mdptoolbox.example.forest(S=6, r1=4, r2=2, p=0.5)
forest = secopt.MDP.from_mdptoolbox(P, R, actions=("wait", "cut"))
reward = secopt.Objective({"reward": 1.0}, sense="max")

theirs = mdptoolbox.mdp.PolicyIteration(P, R, 0.96)
theirs.run()
ours = secopt.solve(forest, reward, discount=0.96)
print("pymdptoolbox:", theirs.policy, np.round(theirs.V, 6))
print("secopt:      ", tuple(ours.sigma.tolist()), np.round(ours.values, 6))
assert tuple(ours.sigma.tolist()) == tuple(theirs.policy)
assert np.allclose(ours.values, theirs.V, rtol=1e-9)

# %%
# What pymdptoolbox does not pose: the long-run average reward (exact, by multichain
# policy iteration), and a budget on a second metric (how often the forest is cut).
average = secopt.solve(forest, reward)
print("average reward per year:", average.objective, average.sigma_names)
cuts = np.column_stack([np.zeros(6), np.ones(6)])  # 1 each year the forest is cut
forest2 = secopt.MDP.from_arrays([P[0], P[1]], {"reward": R, "cuts": cuts}, actions=("wait", "cut"))
capped = secopt.solve(forest2, reward, [secopt.Constraint("cuts", at_most=0.1)])
print(capped.summary())
assert capped.metrics["cuts"] <= 0.1 + 1e-12 and capped.objective <= average.objective
assert capped.certificate.gap < 1e-9  # certified by the Lagrangian's policy iteration

# %%
# QuantEcon's ``DiscreteDP``, with an inadmissible action
# -------------------------------------------------------
# Product form: ``R[s, a]`` and ``Q[s, a, s']``; ``-inf`` marks an action a state lacks.
# secopt reads the form from the object itself, never from the shapes (here S == A == 2,
# where guessing would read ``Q`` the wrong way round).
R2 = np.array([[5.0, 10.0], [-1.0, -np.inf]])
Q2 = np.array([[[0.5, 0.5], [0.0, 1.0]], [[0.0, 1.0], [0.5, 0.5]]])
ddp = qe.markov.DiscreteDP(R2, Q2, 0.95)
res = ddp.solve(method="policy_iteration")
m = secopt.MDP.from_quantecon(ddp)
mine = secopt.solve(m, reward, discount=ddp.beta)
print("QuantEcon:", res.sigma, res.v, " secopt:", mine.sigma, mine.values)
assert np.array_equal(mine.sigma, res.sigma) and np.allclose(mine.values, res.v, rtol=1e-9)
