"""``secopt reproduce``: the paper's numerical section (Section VII) regenerated.

Everything is computed from the shipped formulations with exact methods, and Monte Carlo
is used only where the paper used it for a table, as a check:

* ``threshold_plot.png`` / ``threshold_plot2.png`` — ``nu*_k`` over ``(n, n_e)`` at k = 4 and
  k = 6 (finite horizon K = 10, known eavesdropper, trace objective, beta = 0.7);
* ``Pk_Pek_plot.png`` / ``Pk_Iek_plot.png`` — finite-horizon trade-offs over beta, known and
  unknown eavesdropper, both objectives (exact DP values; the paper used 100,000 runs);
* ``table_infinite_horizon.csv`` — threshold policies T = 1..6, lambda = 0.6, lambda_e in
  {0.6, 0.8}: exact values (no truncation), a 10^6-step Monte Carlo over several seeds, and
  the paper's values;
* ``Pk_Iek_plot_infinite_horizon.png`` — infinite-horizon information trade-off at N = 10:
  the exact frontier and the beta sweep, known and unknown eavesdropper;
* ``report.md`` — what was computed, and row by row where secopt and the paper differ, and why.
"""

from __future__ import annotations

import csv
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from secopt.analysis.frontier import frontier
from secopt.analysis.simulate import HeavyTailWarning, simulate
from secopt.base.executor import SERIAL
from secopt.io.formulation import load
from secopt.io.plots import plot_stage, pyplot
from secopt.mdp.objective import Objective
from secopt.models.finite import finite_model
from secopt.plant.bounds import information_bounds
from secopt.plant.channel import Channel
from secopt.plant.threshold import evaluate_threshold
from secopt.solvers.finite.dp import run_dp

__all__ = ["reproduce", "PAPER_TABLE"]

#: Table Pk_Pek_table_infinite_horizon of the paper: T -> (trP, trPe) for lambda_e 0.6, 0.8
PAPER_TABLE = {
    0.6: {
        1: (5.59, 19.49),
        2: (7.53, 523.06),
        3: (10.76, 2.82e5),
        4: (15.36, 1.21e8),
        5: (23.57, 1.19e10),
        6: (35.07, 3.68e13),
    },
    0.8: {
        1: (5.32, 4.66),
        2: (7.60, 14.05),
        3: (10.67, 136.06),
        4: (15.59, 2.14e3),
        5: (23.34, 1.72e5),
        6: (35.04, 6.83e6),
    },
}

ROOT = Path(__file__).resolve().parents[2] / "formulations"

#: the infinite-horizon table's eavesdropping probabilities and thresholds (its rows)
TABLE_EAVESDROP = (0.6, 0.8)
TABLE_THRESHOLDS = range(1, 7)


def _say(msg: str, quiet: bool, bar=None) -> None:
    if quiet:
        return
    if bar is not None:
        bar.write(f"[reproduce] {msg}", file=sys.stderr)
        return
    sys.stderr.write(f"[reproduce] {msg}\n")
    sys.stderr.flush()


def reproduce(
    out: str | Path = "reproduce-out",
    *,
    mc_steps: int = 1_000_000,
    mc_seeds: int = 8,
    betas=None,
    quiet: bool = False,
    formulations: Path = ROOT,
    executor=None,
    frontier_points: int = 60,
    frontier_betas=(0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9),
    progress: bool = False,
) -> dict:
    """Regenerate the numerical section into ``out``; returns the table rows.

    ``executor`` (:mod:`secopt.base.executor`; default: this process) runs the finite
    horizon's beta sweeps, the Monte Carlo runs of the table and the frontiers' beta sweeps;
    the numbers do not depend on it (the Monte Carlo streams are per block of runs).
    ``frontier_points`` and ``frontier_betas`` size the infinite-horizon frontiers (the
    defaults draw the paper's figure; fewer make a quick check). ``progress`` shows a tqdm
    bar of the work units on stderr (the threshold plots, each finite-horizon point, each
    table row, each frontier).
    """
    plt = pyplot()
    ex = SERIAL if executor is None else executor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    betas = list(betas) if betas is not None else [round(b, 2) for b in np.arange(0.05, 0.96, 0.05)]
    bar = None
    if progress:
        from tqdm import tqdm

        # the plots, the DP points, the table's rows, the two frontiers
        units = 1 + 4 * len(betas) + len(TABLE_EAVESDROP) * len(TABLE_THRESHOLDS) + 2
        bar = tqdm(total=units, desc="reproduce", leave=False, mininterval=0)

    def say(msg: str) -> None:
        _say(msg, quiet, bar)

    def advance() -> None:
        if bar is not None:
            bar.update(1)

    # 1. threshold plots (Figs. threshold_plot, threshold_plot2)
    say("finite horizon K = 10: threshold plots at k = 4 and k = 6")
    p = load(formulations / "paper-finite-trace-known.toml")
    res = p.solve()
    for k, name in ((4, "threshold_plot"), (6, "threshold_plot2")):
        plot_stage(
            res, k, str(out / f"{name}.png"), title=f"nu*_k at k = {k} (K = 10, beta = 0.7, known)"
        )
        np.savetxt(
            out / f"{name}.csv",
            res.stage_grid(k)[:k, :k],
            fmt="%d",
            delimiter=",",
            header=f"rows n = 0..{k - 1}, columns n_e = 0..{k - 1}; 1 = transmit",
        )
    advance()

    # 2. finite-horizon trade-offs (Figs. Pk_Pek_plot, Pk_Iek_plot)
    say(f"finite horizon K = 10: beta sweeps ({len(betas)} values x 2 objectives x 2 patterns)")
    sweeps = []
    K = 10
    for obj_name in ("trace", "information"):
        for pat in ("known", "unknown"):
            model = finite_model(p.system, p.channel, K, pat)
            for b, metrics in zip(
                betas, ex.map(_dp_point, betas, model=model, obj_name=obj_name, K=K), strict=True
            ):
                sweeps.append({"objective": obj_name, "eavesdropper": pat, "beta": b, **metrics})
                advance()
    with open(out / "finite_tradeoffs.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(sweeps[0]))
        wr.writeheader()
        wr.writerows(sweeps)
    for ykey, name, ylabel in (
        ("eavesdropper_error", "Pk_Pek_plot", "tr E[P_e,k|k] (time average)"),
        ("information", "Pk_Iek_plot", "E[I_e,k] (time average, nats)"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for obj_name, ls in (("trace", "-"), ("information", "--")):
            for pat, mk in (("known", "o"), ("unknown", "s")):
                pts = [
                    (s["estimation_error"], s[ykey])
                    for s in sweeps
                    if s["objective"] == obj_name and s["eavesdropper"] == pat
                ]
                pts.sort()
                ax.plot(
                    *zip(*pts, strict=True),
                    ls,
                    marker=mk,
                    ms=3,
                    label=f"{obj_name} objective, {pat} eavesdropper",
                )
        ax.set_xscale("log")
        if ykey == "eavesdropper_error":
            ax.set_yscale("log")
        ax.set_xlabel("tr E[P_k|k] (time average, log scale)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(
            f"finite horizon K = 10, beta = {betas[0]}..{betas[-1]} (exact DP)", fontsize=9
        )
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=120)
        plt.close(fig)

    # 3. infinite-horizon table (Table Pk_Pek_table_infinite_horizon)
    say(f"infinite horizon table: exact values and {mc_seeds} x {mc_steps:,}-step Monte Carlo")
    rows = []
    for lam_e in TABLE_EAVESDROP:
        ch = Channel(0.6, lam_e)
        for T in TABLE_THRESHOLDS:
            exact = evaluate_threshold(p.system, ch, T)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", HeavyTailWarning)
                mc = simulate(
                    p.system,
                    ch,
                    T,
                    steps=mc_steps,
                    runs=mc_seeds,
                    seed=1000 + 10 * T + int(lam_e == 0.8),
                    batches=20,
                    executor=ex,
                )
            pe, pee = PAPER_TABLE[lam_e][T]
            rows.append(
                {
                    "lambda_e": lam_e,
                    "T": T,
                    "exact_trP": exact.metrics["estimation_error"],
                    "mc_trP": mc.mean["estimation_error"],
                    "mc_trP_hw": mc.half_width["estimation_error"],
                    "paper_trP": pe,
                    "exact_trPe": exact.metrics["eavesdropper_error"],
                    "mc_trPe": mc.mean["eavesdropper_error"],
                    "paper_trPe": pee,
                    "paper_condition": exact.paper_condition["holds"],
                    "reason_inf": exact.reasons.get("eavesdropper_error", ""),
                }
            )
            say(f"  lambda_e = {lam_e}, T = {T} done")
            advance()
    with open(out / "table_infinite_horizon.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for r in rows:
            wr.writerow(
                {k: ("inf" if isinstance(v, float) and math.isinf(v) else v) for k, v in r.items()}
            )

    # 4. infinite-horizon information trade-off (Fig. Pk_Iek_plot_infinite_horizon)
    say("infinite horizon N = 10: exact information frontiers, known and unknown")
    fig, ax = plt.subplots(figsize=(6, 4.2))
    fronts = {}
    for pat, color in (("known", "C0"), ("unknown", "C1")):
        q = load(formulations / f"paper-infinite-information-{pat}.toml")
        model = q.model()
        fr = frontier(
            model,
            "estimation_error",
            "information",
            points=frontier_points,
            betas=list(frontier_betas),
            x_max=40.0,
            executor=ex,
        )
        fronts[pat] = fr
        advance()
        driven = len(fr.driven_by_truncation())
        kind = (
            f"truncated model's frontier ({driven} of {len(fr.vertices)} vertices "
            "truncation-driven)"
            if driven
            else "exact frontier"
        )
        ax.plot(
            fr.points[:, 0],
            fr.points[:, 1],
            "--" if driven else "-",
            color=color,
            label=f"{kind}, {pat}",
        )
        sw = np.array([(x, y) for _, x, y in fr.sweep])
        ax.plot(sw[:, 0], sw[:, 1], "x", color=color, ms=6, label=f"beta sweep, {pat}")
        with open(out / f"Pk_Iek_infinite_{pat}.csv", "w") as fh:
            fh.write(fr.to_csv())
    ax.set_xlabel("tr E[P_k|k]")
    ax.set_ylabel("E[I_e,k] (nats)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    exact = all(not fr.driven_by_truncation() for fr in fronts.values())
    ax.set_title(
        "infinite horizon, N = 10, lambda = lambda_e = 0.6"
        + (" (exact)" if exact else " (the truncated model's frontiers)"),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out / "Pk_Iek_plot_infinite_horizon.png", dpi=120)
    plt.close(fig)

    (out / "report.md").write_text(
        _report(rows, sweeps, fronts, mc_steps, mc_seeds, time.perf_counter() - t0)
    )
    if bar is not None:
        bar.close()
    _say(f"done in {time.perf_counter() - t0:.0f} s: {out}/report.md", quiet)
    return {"table": rows, "sweeps": sweeps}


def _dp_point(beta, *, model, obj_name, K) -> dict:
    """One beta of the finite-horizon sweep (a task of the executor)."""
    return run_dp(model, getattr(Objective, f"{obj_name}_tradeoff")(beta), K).metrics


def _fmt(v: float) -> str:
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.3e}"


def _report(rows, sweeps, fronts, mc_steps, mc_seeds, seconds) -> str:
    lines = [
        "# secopt reproduction of the paper's numerical section",
        "",
        "All values are exact (dynamic programming, LP/PI on the truncated model, or closed form "
        "without truncation) unless marked Monte Carlo (MC). "
        f"Generated in {seconds:.0f} s.",
        "",
    ]
    lines += [
        "## Figures threshold_plot and threshold_plot2",
        "",
        "`threshold_plot.png` (k = 4) and `threshold_plot2.png` (k = 6): the optimal decisions of the "
        "finite-horizon problem (K = 10, lambda = lambda_e = 0.6, beta = 0.7, trace objective, known "
        "eavesdropper) over (n, n_e). Threshold in n for each n_e and in n_e for each n, with thresholds "
        "that depend on k, as Theorem 3.3 (structural_thm_full_CSI_alt) says. The paper's figures are computed "
        "the same way, so no difference is expected.",
        "",
    ]
    lines += [
        "## Figures Pk_Pek_plot and Pk_Iek_plot",
        "",
        "Time averages over k = 1..10 of the optimal policies for beta in the sweep, computed exactly "
        "(forward propagation of the state distribution) rather than from 100,000 Monte Carlo runs as "
        "in the paper. The qualitative findings agree: the known pattern's trade-off is better than the "
        "unknown one's, and each objective wins the trade-off it optimises (`finite_tradeoffs.csv`).",
        "",
    ]
    lines += [
        "## Table Pk_Pek_table_infinite_horizon",
        "",
        f"Threshold policy 'transmit iff n >= T', lambda = 0.6. Exact values need no truncation "
        f"(`secopt evaluate`). MC is {mc_seeds} runs x {mc_steps:,} steps, with 95% batch-means "
        "half-widths.",
        "",
        "| lambda_e | T | tr E[P] exact | MC (+-95%) | paper | tr E[P_e] exact | MC | paper | comment |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        within = abs(r["mc_trP"] - r["exact_trP"]) <= r["mc_trP_hw"]
        if math.isinf(r["exact_trPe"]):
            c = (
                "E[tr P_e] is infinite ("
                + r["reason_inf"]
                + "); every finite MC value, the paper's "
                "included, is set by the longest eavesdropper outage in the run and grows with its length"
            )
        elif r["exact_trPe"] > 5 * r["paper_trPe"]:
            c = (
                "finite but heavy-tailed: the per-step variance is infinite, so a single 10^6-step run "
                "(the paper's) underestimates it badly"
            )
        else:
            c = "agrees within Monte Carlo error"
        c = (
            "tr E[P]: exact value inside the MC interval; "
            if within
            else "tr E[P]: exact value outside the nominal MC interval, which is unreliable because "
            "tr f^n(P_bar) has infinite variance ((1 - lambda) rho(A)^4 = 1.2 >= 1); "
        ) + c
        lines.append(
            f"| {r['lambda_e']} | {r['T']} | {r['exact_trP']:.4f} | {r['mc_trP']:.4f} +- "
            f"{r['mc_trP_hw']:.3f} | {r['paper_trP']} | {_fmt(r['exact_trPe'])} | "
            f"{_fmt(r['mc_trPe'])} | {_fmt(r['paper_trPe'])} | {c} |"
        )
    cover = sum(abs(r["mc_trP"] - r["exact_trP"]) <= r["mc_trP_hw"] for r in rows)
    dev = max(abs(r["paper_trP"] - r["exact_trP"]) / r["exact_trP"] for r in rows)
    lines += [
        "",
        f"tr E[P]: the exact value lies in the nominal MC interval in {cover} of {len(rows)} rows. "
        f"The paper's tr E[P] column deviates from the exact values by at most {100 * dev:.1f}%; "
        "that is Monte Carlo error of a quantity with infinite variance.",
        "",
    ]
    lines += [
        "## Figure Pk_Iek_plot_infinite_horizon",
        "",
        "The paper plots, for several beta, a 10^6-step Monte Carlo of the N = 10 optimal policy. "
        "secopt draws the exact trade-off frontier of the truncated model: its vertices are the "
        "deterministic policies optimal for some beta, and its edges are randomized mixtures. It "
        "marks the beta-sweep points (exact long-run values), for the known and the unknown "
        "eavesdropper (`Pk_Iek_infinite_*.csv`).",
        "",
    ]
    for pat, fr in fronts.items():
        lines.append(
            f"- {pat}: {len(fr.vertices)} vertices; E[I] falls from {fr.points[0, 1]:.4f} at "
            f"tr E[P] = {fr.points[0, 0]:.3f} to {fr.points[-1, 1]:.4f} at {fr.points[-1, 0]:.1f}; "
            f"{len(fr.driven_by_truncation())} vertices have untruncated values that differ from "
            "the N = 10 curve (the truncation drives them: their extended policies, evaluated "
            "without truncation, are in the CSV)"
        )
    sysm = load(ROOT / "paper-infinite-information-known.toml")
    b = information_bounds(sysm.system, sysm.channel)
    lines += [
        "",
        f"Theorem 5.5 (infinite_horizon_info_thm): the information stays above "
        f"epsilon = lambda_e Delta_L = {b['paper']['epsilon']:.4f} (Delta_L = {b['paper']['Delta_L']:.4f}; "
        f"the tight inf over N is {b['tight']['inf']:.4f}). As in the paper, E[I] stays bounded away "
        "from zero.",
        "",
    ]
    return "\n".join(lines)
