"""A Gilbert-Elliott link: how much is it worth to see the channel state before deciding?

Solves the information trade-off on a two-state link where the eavesdropper hears best
when the link is good, once with the current channel state observed and once with only
the previous one (learned from feedback), prints the thresholds per channel state and the
value of the better information, then evaluates a hand-made channel-dependent threshold
policy exactly (no truncation).

    python examples/markov_channel.py
"""

import warnings

from secopt import MarkovChannel, Objective, Problem, System, TruncationWarning
from secopt.analysis.structure import check_thresholds
from secopt.models.link_theory import evaluate_link_threshold

system = System([[1.2, 0.2], [0.3, 0.8]], [[1, 1]], [[1, 0], [0, 1]], [[1]])
objective = Objective.information_tradeoff(0.05)
optimum = {}
for observed in ("current", "previous"):
    link = MarkovChannel(
        [[0.9, 0.1], [0.3, 0.7]],
        reception=[0.9, 0.4],
        eavesdrop=[0.7, 0.2],
        states=["good", "bad"],
        observed=observed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncationWarning)
        res = Problem(system, link, objective, truncation=60, method="all").solve()
    optimum[observed] = res.objective
    print(f"observed = {observed}: objective {res.objective:.10f} ({res.status})")
    grid, mass = res.grid(), res.model.layout.grid(res.distribution)
    for c, name in enumerate(link.states):
        t = check_thresholds(grid[..., c], mass[..., c] > 0).n_threshold[:10]
        print(f"  {name:>4}: transmit iff n > T(n_e), T(0..9) = {' '.join(map(str, t))}")
print(f"value of seeing the current state: {optimum['previous'] - optimum['current']:.3g}")

exact = evaluate_link_threshold(system, link, (2, 0))  # wait two steps when good, none when bad
print("threshold (good: n >= 2, bad: n >= 0), exact:")
for m, v in exact.metrics.items():
    print(f"  {m:<20s} {v:.10g} ({exact.status[m]})")
