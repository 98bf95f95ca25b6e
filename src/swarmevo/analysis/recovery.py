"""How a run copes with each environmental change: drop, recovery time, genome size
(docs/spec.md §5.5, beyond the paper).

For every run (treatment, replicate) and every change point of its schedule
(:class:`swarmevo.analysis.load.ChangePoint`; a gradual change counts from its
start):

- ``level``: the mean window performance of the ``before`` full windows that
  end before the change starts (ours: 3 windows, so one noisy window does not
  set the level); no such window (a change in the first window) gives no row;
- ``drop``: ``level`` minus the lowest window performance from the change's
  start until the next change starts (or the run ends), and ``drop_share`` =
  ``drop / level`` (NaN for level 0); negative when performance only rose;
- ``recovery_ticks``: ticks from the change's start to the end of the first
  window, among those that start at or after the change's start, whose
  performance is back within ``tolerance`` (10%) of ``level``; 0 when the
  first such window already is; NaN (``recovered`` False) when none is before
  the next change or the end (censored: the statistics rank it last);
- ``final_genome_size`` (per run, when evaluations were recorded): the mean
  over the robots of the genome size (genes) of each robot's last evaluated
  offspring.

:func:`recovery_table` gives one row per (run, change); :func:`recovery_summary`
the per-treatment and per-change medians, the share recovered, and the
Kruskal-Wallis test across treatments of recovery times (censored runs last,
as an infinite time) -- the statistics the paper uses for its endpoints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from swarmevo.analysis.load import ChangePoint, Results, ResultsError

__all__ = ["final_genome_size", "recovery_section", "recovery_summary", "recovery_table",
           "run_recovery"]

#: Full windows before a change that set its level (ours).
BEFORE_WINDOWS = 3
#: Back "within 10%" of the level (the benchmark's definition).
TOLERANCE = 0.10

RECOVERY_COLUMNS = ("treatment", "replicate", "change", "change_tick", "mode", "level", "drop",
                    "drop_share", "recovery_ticks", "recovered")


def run_recovery(windows: pd.DataFrame, changes: Sequence[ChangePoint], end_tick: int,
                 before: int = BEFORE_WINDOWS, tolerance: float = TOLERANCE) -> list[dict]:
    """Rows of :data:`RECOVERY_COLUMNS` (without treatment/replicate) for one run.

    ``windows``: that run's full windows (``tick_first``, ``tick_last``,
    ``performance``), any order. ``end_tick``: the run's length (the last
    change's span ends there).
    """
    w = windows.sort_values("tick_first")
    first = w["tick_first"].to_numpy(np.int64)
    last = w["tick_last"].to_numpy(np.int64)
    perf = w["performance"].to_numpy(np.float64)
    starts = sorted({c.start for c in changes})
    rows = []
    for k, c in enumerate(sorted(changes, key=lambda c: (c.start, c.end, c.mode))):
        prior = perf[last < c.start][-before:]
        if prior.shape[0] == 0:
            continue
        level = float(prior.mean())
        later = [s for s in starts if s > c.start]
        span_end = later[0] if later else end_tick
        after = (first >= c.start) & (first < span_end)
        during = perf[(last >= c.start) & (first < span_end)]
        low = float(during.min()) if during.shape[0] else math.nan
        drop = level - low
        target = (1.0 - tolerance) * level
        hit = np.flatnonzero(after & (perf >= target))
        recovered = hit.shape[0] > 0
        ticks = float(last[hit[0]] + 1 - c.start) if recovered else math.nan
        if recovered and hit[0] == np.flatnonzero(after)[0]:
            ticks = 0.0  # the first window after the change is already back
        rows.append({"change": k, "change_tick": int(c.start), "mode": c.mode, "level": level,
                     "drop": drop, "drop_share": drop / level if level > 0 else math.nan,
                     "recovery_ticks": ticks, "recovered": bool(recovered)})
    return rows


def recovery_table(res: Results, before: int = BEFORE_WINDOWS,
                   tolerance: float = TOLERANCE) -> pd.DataFrame:
    """One row per (run, change point) of every treatment with changes; plus
    ``final_genome_size`` per run when the results have evaluations."""
    rows = []
    for t in res.treatments:
        if not t.change_points:
            continue
        mine = res.windows[res.windows["treatment"] == t.name]
        for rep, w in mine.groupby("replicate", sort=True):
            for row in run_recovery(w, t.change_points, res.ticks, before, tolerance):
                rows.append({"treatment": t.name, "replicate": int(rep), **row})
    table = pd.DataFrame(rows, columns=list(RECOVERY_COLUMNS))
    size = final_genome_size(res)
    if size is not None:
        table = table.merge(size, on=["treatment", "replicate"], how="left")
    return table


#: what a compacted folder keeps of :func:`final_genome_size`: its table, written
#: from the full folder before the evaluations were pruned
FINAL_GENOME_SIZE_FILE = "final_genome_size.csv"
FINAL_GENOME_SIZE_COLUMNS = ["treatment", "replicate", "final_genome_size"]


def final_genome_size(res: Results) -> pd.DataFrame | None:
    """Per run, the mean over robots of the size of each robot's last evaluated
    offspring; without evaluations the folder's kept :data:`FINAL_GENOME_SIZE_FILE`,
    else None."""
    ev = res.evaluations
    if ev is None or ev.empty:
        kept = Path(res.directory) / FINAL_GENOME_SIZE_FILE
        return read_kept_genome_size(kept, res) if kept.is_file() else None
    last = ev.loc[ev.groupby(["treatment", "replicate", "robot"])["tick"].idxmax()]
    return (last.groupby(["treatment", "replicate"], as_index=False)["genome_size"].mean()
            .rename(columns={"genome_size": "final_genome_size"}))


def read_kept_genome_size(path: Path, res: Results) -> pd.DataFrame:
    """A kept :data:`FINAL_GENOME_SIZE_FILE`, checked to hold one row per run of the
    folder's windows; a :class:`ResultsError` if not."""
    try:
        t = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise ResultsError(f"{path}: unreadable ({type(err).__name__})") from None
    runs = res.windows[["treatment", "replicate"]].drop_duplicates()
    if list(t.columns) != FINAL_GENOME_SIZE_COLUMNS or len(t) != len(runs) or \
            set(zip(t["treatment"].astype(str), t["replicate"].tolist(), strict=True)) != \
            set(zip(runs["treatment"].astype(str), runs["replicate"].tolist(), strict=True)):
        raise ResultsError(f"{path}: not one final genome size per run of {res.directory}")
    return t.astype({"treatment": str, "replicate": int})


def recovery_summary(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per treatment and change: n, median drop and drop share, share recovered,
    median recovery ticks among the recovered; per change (tick and mode, so
    treatments with the same schedule share it): Kruskal-Wallis of recovery
    times across treatments, censored runs as infinitely slow)."""
    if table.empty:
        return pd.DataFrame(), pd.DataFrame()
    g = table.groupby(["change_tick", "mode", "treatment"], sort=True)
    summary = g.agg(n=("replicate", "size"), median_drop=("drop", "median"),
                    median_drop_share=("drop_share", "median"),
                    recovered=("recovered", "mean"),
                    median_recovery_ticks=("recovery_ticks", "median")).reset_index()
    tests = []
    for (tick, mode), sub in table.groupby(["change_tick", "mode"], sort=True):
        groups = [np.where(s["recovered"], s["recovery_ticks"], np.inf)
                  for _, s in sub.groupby("treatment", sort=True)]
        row = {"change_tick": tick, "mode": mode, "treatments": len(groups),
               "H": math.nan, "p": math.nan}
        pooled = np.concatenate(groups) if groups else np.zeros(0)
        if len(groups) >= 2 and np.unique(pooled).shape[0] > 1:
            h, p = stats.kruskal(*groups)
            row.update(H=float(h), p=float(p))
        tests.append(row)
    return summary, pd.DataFrame(tests)


def recovery_section(res: Results, out) -> str:
    """The report's "Coping with the changes" section (markdown), writing
    ``recovery.csv``, ``recovery_summary.csv`` and ``recovery_tests.csv`` to
    ``out``; "" when no treatment has a change with a level before it."""
    from pathlib import Path

    from swarmevo.analysis.markdown import table as md_table

    rows = recovery_table(res)
    if rows.empty:
        return ""
    out = Path(out)
    summary, tests = recovery_summary(rows)
    rows.to_csv(out / "recovery.csv", index=False)
    summary.to_csv(out / "recovery_summary.csv", index=False)
    tests.to_csv(out / "recovery_tests.csv", index=False)
    parts = ["## Coping with the changes (docs/spec.md §5.5)\n\n",
             f"Per change: the drop from the level of the {BEFORE_WINDOWS} windows before it, "
             f"the share of runs back within {TOLERANCE:.0%} of that level before the next "
             "change, and the median recovery time of those runs; Kruskal-Wallis across "
             "treatments with the runs that never recover ranked last.\n\n"]
    for (tick, mode), sub in summary.groupby(["change_tick", "mode"], sort=True):
        parts.append(f"### At tick {tick:,}: {mode}\n\n")
        parts.append(md_table(sub, ["treatment", "n", "median_drop", "median_drop_share",
                                    "recovered", "median_recovery_ticks"]) + "\n")
        test = tests[(tests["change_tick"] == tick) & (tests["mode"] == mode)]
        if len(test) and not math.isnan(float(test["p"].iloc[0])):
            parts.append(f"Kruskal-Wallis over {int(test['treatments'].iloc[0])} treatments: "
                         f"H = {float(test['H'].iloc[0]):.2f}, "
                         f"p = {float(test['p'].iloc[0]):.3g}.\n\n")
    if "final_genome_size" in rows.columns:
        size = (rows.drop_duplicates(["treatment", "replicate"])
                .groupby("treatment", as_index=False)["final_genome_size"].median())
        parts.append("Median final genome size (genes, last window):\n\n"
                     + md_table(size, ["treatment", "final_genome_size"]) + "\n")
    parts.append("Data: `recovery.csv`, `recovery_summary.csv`, `recovery_tests.csv`.\n\n")
    return "".join(parts)
