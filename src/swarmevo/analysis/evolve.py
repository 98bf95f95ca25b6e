"""The report of a ``swarmevo evolve`` folder: learning curves against the baselines.

For every arm (``evolution``, ``random``, ``frozen``; docs/design.md "evolve
folders") and replicate, the curve is the mean score per agent of each
evaluation period, smoothed by a running mean of ``smooth`` periods (default:
a twentieth of the run). The figure draws the mean over replicates and its
95% confidence band (Student's t over replicates; no band with one
replicate). ``report.md`` gives the same in blocks, and compares evolution
with each baseline over the last tenth of the run: the replicates' means, a
two-sided rank-sum test (docs/spec.md §6), and a verdict; a difference of
exactly zero is "no difference".
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from swarmevo.errors import UsageError

__all__ = ["curves", "make_evolve_report"]

COLOURS = {"evolution": "C0", "random": "C7", "frozen": "C1"}
LABELS = {"evolution": "online evolution", "random": "random controllers (same budget)",
          "frozen": "frozen initial population (same budget)"}


def curves(ev: Any, evaluation_steps: int) -> dict[str, np.ndarray]:
    """``{arm: array[replicate, period]}``: the mean score per agent of every period
    (NaN where a replicate lacks a period)."""
    out: dict[str, np.ndarray] = {}
    for arm, df in ev.groupby("treatment", sort=False):
        period = (df.tick // evaluation_steps).astype(int)
        table = df.assign(period=period).groupby(["replicate", "period"]).score.mean() \
            .unstack("period").sort_index()
        out[str(arm)] = table.to_numpy(dtype=float)
    return out


def _smooth(c: np.ndarray, w: int) -> np.ndarray:
    if w <= 1 or c.shape[1] < w:
        return c
    kernel = np.ones(w) / w
    return np.array([np.convolve(row, kernel, mode="valid") for row in c])


def _band(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from scipy import stats

    mean = np.nanmean(c, axis=0)
    n = np.sum(~np.isnan(c), axis=0)
    if c.shape[0] < 2:
        return mean, mean, mean
    sd = np.nanstd(c, axis=0, ddof=1)
    half = stats.t.ppf(0.975, np.maximum(n - 1, 1)) * sd / np.sqrt(np.maximum(n, 1))
    return mean, mean - half, mean + half


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def make_evolve_report(folder: str | Path, formats: tuple[str, ...] = ("png", "svg"),
                       out_dir: str | Path | None = None, smooth: int | None = None) -> Path:
    """Write ``curves.<format>``, ``summary.csv`` and ``report.md`` of an evolve folder
    into ``out_dir`` (default ``FOLDER/report``); returns that folder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    from scipy import stats

    from swarmevo.envs.folder import read_evolve_folder
    from swarmevo.experiment.storage import atomic_write_text
    from swarmevo.io.files import save_figure

    folder = Path(folder)
    bad = [f for f in formats if f not in ("png", "svg", "pdf")]
    if bad or not formats:
        raise UsageError(f"--format takes png, svg or pdf, got {', '.join(bad) or 'nothing'}")
    settings, ev = read_evolve_folder(folder)
    steps = int(settings["evaluation_steps"])
    c = curves(ev, steps)
    arms = [a for a in settings.get("arms", []) if a in c] + \
        [a for a in c if a not in settings.get("arms", [])]
    if not arms:
        raise UsageError(f"{folder}: no finished run to report")
    periods = max(x.shape[1] for x in c.values())
    w = max(1, periods // 20) if smooth is None else max(1, int(smooth))
    out = Path(out_dir) if out_dir is not None else folder / "report"
    out.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for arm in arms:
        s = _smooth(c[arm], w)
        mean, lo, hi = _band(s)
        x = np.arange(s.shape[1]) + w
        ax.plot(x, mean, color=COLOURS.get(arm), label=f"{LABELS.get(arm, arm)}, "
                f"{c[arm].shape[0]} replicate{'s' if c[arm].shape[0] != 1 else ''}")
        if s.shape[0] > 1:
            ax.fill_between(x, lo, hi, color=COLOURS.get(arm), alpha=0.2, lw=0)
    ax.set_xlabel(f"evaluation period ({steps} steps each)")
    ax.set_ylabel(f"score per agent and period\n(running mean of {w})")
    ax.set_title(f"{settings['env']}: mean and 95% confidence band over replicates",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    for f in formats:
        save_figure(fig, out / f"curves.{f}")
    plt.close(fig)

    blocks = min(10, periods)
    edges = np.linspace(0, periods, blocks + 1).astype(int)
    rows = []
    for arm in arms:
        for b in range(blocks):
            per_rep = np.nanmean(c[arm][:, edges[b]:edges[b + 1]], axis=1)
            mean, lo, hi = _band(per_rep[:, None])
            rows.append({"arm": arm, "first_period": int(edges[b]),
                         "last_period": int(edges[b + 1] - 1), "mean": float(mean[0]),
                         "ci_low": float(lo[0]), "ci_high": float(hi[0]),
                         "replicates": int(np.sum(~np.isnan(per_rep)))})
    summary = pd.DataFrame(rows)
    atomic_write_text(out / "summary.csv", summary.to_csv(index=False))

    last = max(1, periods // 10)
    final = {arm: np.nanmean(c[arm][:, -last:], axis=1) for arm in arms}
    lines = [f"# evolve report: {settings['env']}", "",
             f"{settings['replicates']} replicates (seeds {settings['seeds']}), "
             f"{settings['evaluations']} evaluation periods of {steps} steps, "
             f"{len(settings.get('agents', []))} agents; arms: {', '.join(arms)}.", "",
             f"![curves](curves.{formats[0]})", "",
             "Mean score per agent and period (95% confidence interval over replicates):", "",
             "| periods | " + " | ".join(arms) + " |", "| --- |" + " --- |" * len(arms)]
    for b in range(blocks):
        cells = []
        for arm in arms:
            r = summary[(summary.arm == arm) & (summary.first_period == edges[b])].iloc[0]
            ci = "" if r.replicates < 2 else f" ({_fmt(r.ci_low)} to {_fmt(r.ci_high)})"
            cells.append(f"{_fmt(r['mean'])}{ci}")
        lines.append(f"| {edges[b] + 1}-{edges[b + 1]} | " + " | ".join(cells) + " |")
    lines += ["", f"Last {last} periods, evolution against each baseline (replicate means, "
              "two-sided rank-sum test):", ""]
    evo = final.get("evolution")
    for arm in arms:
        if arm == "evolution" or evo is None:
            continue
        base = final[arm]
        diff = float(np.nanmean(evo) - np.nanmean(base))
        if len(evo) >= 2 and len(base) >= 2:
            test = stats.ranksums(evo, base)
            p = float(test.pvalue)
            stat = f"z = {float(test.statistic):.2f}, p = {p:.3g}"
        else:
            p, stat = math.nan, "one replicate: no test"
        if diff == 0 or not (p < 0.05):
            verdict = "no difference" if diff == 0 or math.isfinite(p) else \
                ("higher" if diff > 0 else "lower") + " (untested)"
        else:
            verdict = "evolution higher" if diff > 0 else "evolution lower"
        lines.append(f"- against {arm}: evolution {_fmt(float(np.nanmean(evo)))}, {arm} "
                     f"{_fmt(float(np.nanmean(base)))}; {stat}: **{verdict}**")
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return out
