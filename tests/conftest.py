"""Shared fixtures: the paper's example system and two channels.

``paper_channel`` is the paper's λ = λ_e = 0.6, used where the paper is the reference.
``channel`` has λ ≠ λ_e, used wherever swapping the two would change the answer.
"""

import numpy as np
import pytest

from secopt import Channel, System

PAPER = dict(A=[[1.2, 0.2], [0.3, 0.8]], C=[[1.0, 1.0]], Q=np.eye(2), R=[[1.0]])


@pytest.fixture(scope="session")
def paper_system():
    return System(**PAPER)


@pytest.fixture(scope="session")
def paper_channel():
    return Channel(0.6, 0.6)


@pytest.fixture(scope="session")
def channel():
    return Channel(0.65, 0.45)
