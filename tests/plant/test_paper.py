"""Citations: every theorem, lemma, remark or equation label cited in the code is known."""

import re
from pathlib import Path

import pytest

from secopt.plant.paper import REFERENCES, cite

SOURCE = Path(__file__).resolve().parents[2] / "secopt"
LABELS = re.compile(r"\b([a-z][A-Za-z]*(?:_[A-Za-z0-9]+){2,})\b")


def test_cite_gives_number_and_label():
    assert cite("stability_condition") == "eq. (13) (stability_condition)"
    assert cite("infinite_horizon_thm") == "Theorem 5.7 (infinite_horizon_thm)"
    with pytest.raises(KeyError):
        cite("no_such_label")


def test_every_label_mentioned_in_the_code_is_a_known_reference():
    """Words shaped like the paper's labels (three or more underscore parts ending in
    thm, lemma, remark, condition, eqn, defn, ...) must be entries of REFERENCES."""
    suffixes = ("_thm", "_lemma", "_remark", "_condition", "_eqn", "_defn", "_alt", "_meas")
    unknown = set()
    for path in SOURCE.rglob("*.py"):
        for word in LABELS.findall(path.read_text()):
            if word.endswith(suffixes) and word not in REFERENCES:
                unknown.add(f"{path.name}: {word}")
    assert not unknown, sorted(unknown)
