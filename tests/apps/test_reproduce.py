"""secopt reproduce: files, table rows against independent numbers, report text."""

import math
import shutil

import pytest

pytest.importorskip("matplotlib")

from secopt.apps.reproduce import PAPER_TABLE, reproduce  # noqa: E402
from tests.helpers import FORMULATIONS  # noqa: E402


def test_reproduce_small(tmp_path, capsys):
    """Everything is written; the frontiers on truncation 6 instead of 10 (their exactness is
    tests/analysis/test_frontier.py's), the table is the paper's system and links. The
    progress bar counts 1 + 4 x 2 + 12 + 2 = 23 units (the plots, 2 betas x 2 objectives x
    2 patterns, the table's rows, 2 frontiers) and reaches its end."""
    forms = tmp_path / "formulations"
    shutil.copytree(FORMULATIONS, forms)
    for pat in ("known", "unknown"):
        f = forms / f"paper-infinite-information-{pat}.toml"
        f.write_text(f.read_text().replace("truncation = 10", "truncation = 6"))
    out = reproduce(
        tmp_path,
        formulations=forms,
        mc_steps=4000,
        mc_seeds=2,
        betas=[0.3, 0.7],
        quiet=True,
        frontier_points=8,
        frontier_betas=[0.1, 0.7],
        progress=True,
    )
    err = capsys.readouterr().err
    assert "reproduce:" in err and " 0/23 " in err and " 23/23 " in err
    for name in (
        "threshold_plot.png",
        "threshold_plot2.png",
        "Pk_Pek_plot.png",
        "Pk_Iek_plot.png",
        "Pk_Iek_plot_infinite_horizon.png",
        "table_infinite_horizon.csv",
        "report.md",
        "finite_tradeoffs.csv",
    ):
        assert (tmp_path / name).stat().st_size > 100, name
    rows = out["table"]
    assert len(rows) == 12
    # paper's condition (eq. lambda_e_condition_infinite_horizon): t >= 2 for lambda_e = 0.6,
    # t >= 3 for 0.8 (Section VII-B); those rows must be exactly infinite
    for r in rows:
        t_star = 2 if r["lambda_e"] == 0.6 else 3
        assert r["paper_condition"] == (r["T"] >= t_star)
        if r["T"] >= t_star:
            assert math.isinf(r["exact_trPe"])
        # the paper's single-run MC is off by up to 6% (5.32 vs 5.65 at lambda_e = 0.8, T = 1)
        assert abs(r["exact_trP"] - PAPER_TABLE[r["lambda_e"]][r["T"]][0]) / r["exact_trP"] < 0.07
    text = (tmp_path / "report.md").read_text()
    assert "Pk_Pek_table_infinite_horizon" in text and "threshold_plot" in text
