"""Problem generators shared by the property tests (no tests here)."""

import numpy as np

from secopt import Channel, InputError, Objective, System, known_model


def random_problem(seed: int):
    """A random 1-D or 2-D system with rho(A) in [0.8, 1.3], a reception above the
    critical one, and one of three objectives (none rewards an unbounded metric)."""
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 3))
    A = rng.normal(size=(d, d))
    A *= rng.uniform(0.8, 1.3) / max(abs(np.linalg.eigvals(A)))
    try:
        s = System(
            A=A,
            C=rng.normal(size=(1, d)),
            Q=np.eye(d) * rng.uniform(0.2, 2),
            R=[[rng.uniform(0.2, 2)]],
        )
    except InputError:
        return None
    lo = max(0.05, s.critical_reception() + 0.05) if s.is_unstable else 0.05
    if lo >= 0.95:
        return None
    ch = Channel(rng.uniform(lo, 0.95), rng.uniform(0.05, 0.95))
    obj = [
        Objective.information_tradeoff(rng.uniform(0.01, 0.9)),
        Objective({"estimation_error": 1.0, "transmission_rate": rng.uniform(0.1, 5)}),
        Objective({"information": 1.0, "transmission_rate": rng.uniform(0.01, 1)}),
    ][int(rng.integers(0, 3))]
    return known_model(s, ch, int(rng.choice([10, 20, 30]))), obj
