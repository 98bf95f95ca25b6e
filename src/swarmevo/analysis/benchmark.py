"""The benchmark's report (docs/spec.md §5.5 "The benchmark"): algorithms x conditions x
swarm sizes, read from a folder of :func:`swarmevo.experiment.benchmark.run_benchmark`.

Every figure is per run first: a run's *run mean* is the mean performance of
its full windows (the tuning criterion's measure), its *last window* the
performance of its last full window. Then:

- ``performance.csv``: per algorithm, condition and size the median run mean with
  its 95% bootstrap interval (percentile, 2,000 resamples of the runs, seeded
  by the cell's name, so a cell's interval does not move as others are added),
  the median last window;
- ``recovery.csv`` / ``recovery_summary.csv``: the recovery metrics of
  :mod:`swarmevo.analysis.recovery` (level before, drop, time to recover, share
  recovered) per run and change, and their medians;
- ``gene_flow.csv``: per algorithm, condition and size the accepted genome
  transfers (adoptions, migrations, accepted offers: the ``migrations`` column of
  the evaluations) per robot and 10,000 ticks, and, where
  :mod:`swarmevo.analysis.geneflow` can replay the runs (the paper's islands),
  the share of foreign members at the end (a compacted experiment: the rows it
  kept in its own ``gene_flow.csv``, written before its parts were pruned);
- ``ranking.csv``: each algorithm's mean rank over the condition x size cells
  (rank 1: highest median run mean in the cell), with a 95% bootstrap interval
  (the runs of every algorithm and cell resampled together, 1,000 times,
  seeded), overall and per size;
- ``ranking_by_population.csv``: the same mean rank from the runs of each
  prepared population alone (replicate r started from population r mod K), so
  a ranking that hangs on one population shows;
- ``floors.csv``: per algorithm, condition and size the one-sided rank-sum test
  (Mann-Whitney U) of its run means against the frozen floor's, Holm-corrected
  over the algorithm's cells; an algorithm *beats the frozen floor* where the
  corrected p < 0.05; ``floors_random.csv``: the same against the random floor
  (the floor of an algorithm that starts from random genomes);
- ``coping.csv``: per size and condition, among the algorithms (not the floors),
  the highest median run mean with the runner-up and whether their intervals
  overlap, the frozen floor's median and the best one's Holm p against it, and,
  among the algorithms above the random floor's median, the one most often
  recovered after the changes ("none" where no run recovered) and the one with
  the smallest drop (both empty until the random floor is in);
- ``benchmark.png``: median performance per window over time, one line per
  algorithm, one panel per condition (rows) and swarm size (columns);
- ``tuning.csv``: every tuning configuration's score and the choice.
"""

from __future__ import annotations

import json
import math
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from swarmevo.analysis.load import Results, ResultsError, load_results

__all__ = ["is_benchmark_folder", "make_benchmark_report"]

BOOTSTRAP = 2000
RANK_BOOTSTRAP = 1000
ALPHA = 0.05
FLOOR = "frozen"
RANDOM_FLOOR = "random"


def is_benchmark_folder(folder: Path) -> bool:
    return (Path(folder) / "benchmark.json").is_file()


def _record(folder: Path) -> dict:
    path = Path(folder) / "benchmark.json"
    try:
        rec = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError, RecursionError) as err:
        raise ResultsError(f"{path}: unreadable ({type(err).__name__})") from None
    if not isinstance(rec, dict) or rec.get("format") != "swarmevo-benchmark":
        raise ResultsError(f"{path}: not a benchmark record")
    return rec


def _load(folder: Path, rec: dict) -> tuple[dict[tuple[str, int], Results], list[str]]:
    """The finished evaluation folders, by (algorithm, size); what is missing."""
    from swarmevo.experiment.storage import ResultsDir

    found, missing = {}, []
    for a in list(rec.get("algorithms", [])) + list(rec.get("floors", [])):
        for n in rec.get("sizes", []):
            d = Path(folder) / "evaluation" / f"{a}-n{n}"
            if not (d / "experiment.toml").is_file():
                missing.append(f"{a} at {n} robots")
                continue
            if not ResultsDir(d).complete():  # a cell of a few runs would rank as a whole one
                missing.append(f"{a} at {n} robots (unfinished)")
                continue
            try:
                found[(a, int(n))] = load_results(d)
            except ResultsError as err:
                missing.append(f"{a} at {n} robots ({err})")
    if not found:
        raise ResultsError(f"{folder}: no evaluation results yet (run `swarmevo run benchmark "
                           f"--out {folder}` first)")
    return found, missing


def run_table(found: dict[tuple[str, int], Results], pairs: int) -> pd.DataFrame:
    """One row per run: algorithm, size, condition, replicate, population, run mean,
    last window."""
    rows = []
    for (a, n), res in found.items():
        w = res.windows
        last = w.loc[w.groupby(["treatment", "replicate"])["window"].idxmax()]
        mean = w.groupby(["treatment", "replicate"], as_index=False)["performance"].mean()
        m = mean.merge(last[["treatment", "replicate", "performance"]].rename(
            columns={"performance": "last_window"}), on=["treatment", "replicate"])
        for r in m.itertuples(index=False):
            rows.append({"algorithm": a, "size": n, "condition": r.treatment,
                         "replicate": int(r.replicate),
                         "population": int(r.replicate) % max(1, pairs),
                         "run_mean": float(r.performance), "last_window": float(r.last_window)})
    return pd.DataFrame(rows)


def _boot_median(v: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    if len(v) < 2:
        return (math.nan, math.nan)
    idx = rng.integers(0, len(v), size=(BOOTSTRAP, len(v)))
    meds = np.median(v[idx], axis=1)
    return float(np.percentile(meds, 2.5)), float(np.percentile(meds, 97.5))


def cell_rng(a: str, n: int, c: str) -> np.random.Generator:
    """The bootstrap generator of one cell: seeded by the cell's name, so its interval
    is the same whichever other cells the report holds (a benchmark published part
    by part)."""
    return np.random.default_rng([0, zlib.crc32(f"{a}/{int(n)}/{c}".encode())])


def performance_table(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (a, n, c), g in runs.groupby(["algorithm", "size", "condition"], sort=False):
        v = g["run_mean"].to_numpy(np.float64)
        lo, hi = _boot_median(v, cell_rng(a, n, c))
        rows.append({"algorithm": a, "size": n, "condition": c, "n": len(v),
                     "median_run_mean": float(np.median(v)), "ci_low": lo, "ci_high": hi,
                     "median_last_window": float(g["last_window"].median()),
                     "zero_share": float((g["last_window"] == 0).mean())})
    return pd.DataFrame(rows)


def _mean_ranks(medians: pd.DataFrame) -> pd.Series:
    """Mean over cells of each algorithm's rank (1 = best; ties share the mean rank)."""
    ranks = medians.rank(axis=1, ascending=False, method="average")
    return ranks.mean(axis=0)


def ranking(runs: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Mean rank over the (condition, size) cells with a 95% bootstrap interval."""
    if runs.empty:
        return pd.DataFrame(columns=["algorithm", "mean_rank", "ci_low", "ci_high", "cells"])
    cells = runs.groupby(["condition", "size", "algorithm"])["run_mean"].apply(
        lambda s: s.to_numpy(np.float64))
    table = cells.unstack("algorithm")
    table = table.dropna(axis=0, how="any")  # cells every algorithm has
    if table.empty:
        return pd.DataFrame(columns=["algorithm", "mean_rank", "ci_low", "ci_high", "cells"])
    med = table.map(np.median)
    point = _mean_ranks(med)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(RANK_BOOTSTRAP):
        bm = table.map(lambda v: float(np.median(v[rng.integers(0, len(v), len(v))])))
        boots.append(_mean_ranks(bm))
    b = pd.DataFrame(boots)
    out = pd.DataFrame({"algorithm": point.index, "mean_rank": point.to_numpy(),
                        "ci_low": b.quantile(0.025).reindex(point.index).to_numpy(),
                        "ci_high": b.quantile(0.975).reindex(point.index).to_numpy(),
                        "cells": len(table)})
    return out.sort_values(["mean_rank", "algorithm"]).reset_index(drop=True)


def ranking_tables(runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(overall and per size ranking; per prepared population ranking)."""
    parts = [ranking(runs).assign(size="all")]
    for n, g in runs.groupby("size"):
        parts.append(ranking(g).assign(size=str(n)))
    overall = pd.concat(parts, ignore_index=True)
    pops = []
    for p, g in runs.groupby("population"):
        r = ranking(g, seed=1 + int(p))
        pops.append(r.assign(population=int(p)))
    by_pop = pd.concat(pops, ignore_index=True) if pops else pd.DataFrame()
    return overall, by_pop


def _holm(p: np.ndarray) -> np.ndarray:
    order = np.argsort(p)
    out = np.empty_like(p)
    running = 0.0
    m = len(p)
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out


def floor_tests(runs: pd.DataFrame, floor: str = FLOOR) -> pd.DataFrame:
    """One-sided rank-sum of each algorithm's run means against ``floor``'s, per cell;
    Holm over the algorithm's cells."""
    cols = ["algorithm", "size", "condition", "n", "n_floor", "median", "median_floor", "U",
            "p", "p_holm", "beats_floor"]
    if floor not in set(runs.get("algorithm", [])):
        return pd.DataFrame(columns=cols)
    rows = []
    for a in (x for x in runs["algorithm"].unique() if x != floor):
        mine = []
        for (n, c), g in runs[runs["algorithm"] == a].groupby(["size", "condition"]):
            f = runs[(runs["algorithm"] == floor) & (runs["size"] == n)
                     & (runs["condition"] == c)]["run_mean"].to_numpy(np.float64)
            v = g["run_mean"].to_numpy(np.float64)
            if len(f) == 0 or len(v) == 0:
                continue
            u, p = stats.mannwhitneyu(v, f, alternative="greater")
            mine.append({"algorithm": a, "size": int(n), "condition": c, "n": len(v),
                         "n_floor": len(f), "median": float(np.median(v)),
                         "median_floor": float(np.median(f)), "U": float(u), "p": float(p)})
        if mine:
            adj = _holm(np.array([r["p"] for r in mine]))
            for r, q in zip(mine, adj, strict=True):
                rows.append({**r, "p_holm": float(q), "beats_floor": bool(q < ALPHA)})
    return pd.DataFrame(rows, columns=cols)


def coping_table(perf: pd.DataFrame, floors: pd.DataFrame, rec_summary: pd.DataFrame,
                 conditions: list[str] | None = None) -> pd.DataFrame:
    """Per size and condition (in ``conditions``' order), among the algorithms (not
    the floors): the one with the highest median run mean, with its interval, the
    runner-up's median and interval, whether the two intervals overlap, and its
    Holm p against the frozen floor; then, among the algorithms whose median run
    mean is above the random floor's (a level near nothing "recovers" at once), the
    one whose runs recovered most often after the changes (share of runs
    recovered, mean over the condition's changes; ties: the smaller drop; "none"
    where no run recovered) and the one with the smallest median drop share (mean
    over the changes); both left empty where the random floor is not in."""
    cols = ["size", "condition", "best", "best_median", "best_ci_low", "best_ci_high",
            "second", "second_median", "second_ci_low", "second_ci_high", "intervals_overlap",
            "frozen_median", "best_p_holm_vs_frozen", "most_recovered", "recovered_share",
            "smallest_drop", "drop_share"]
    algos = perf[~perf["algorithm"].isin([FLOOR, RANDOM_FLOOR])] if not perf.empty else perf
    order = {c: k for k, c in enumerate(conditions or [])}
    cells = sorted(algos.groupby(["size", "condition"], sort=False).groups,
                   key=lambda k: (k[0], order.get(k[1], len(order))))
    rows = []
    for n, c in cells:
        g = algos[(algos["size"] == n) & (algos["condition"] == c)]
        g = g.sort_values("median_run_mean", ascending=False, kind="stable")
        best = g.iloc[0]
        second = g.iloc[1] if len(g) > 1 else None
        frozen = perf[(perf["algorithm"] == FLOOR) & (perf["size"] == n) & (perf["condition"] == c)]
        p = floors[(floors["algorithm"] == best["algorithm"]) & (floors["size"] == n)
                   & (floors["condition"] == c)] if not floors.empty else floors
        row = {"size": int(n), "condition": c, "best": best["algorithm"],
               "best_median": float(best["median_run_mean"]), "best_ci_low": float(best["ci_low"]),
               "best_ci_high": float(best["ci_high"]),
               "second": second["algorithm"] if second is not None else "",
               "second_median": float(second["median_run_mean"]) if second is not None
               else math.nan,
               "second_ci_low": float(second["ci_low"]) if second is not None else math.nan,
               "second_ci_high": float(second["ci_high"]) if second is not None else math.nan,
               "intervals_overlap": bool(second is not None
                                         and best["ci_low"] <= second["ci_high"]),
               "frozen_median": float(frozen["median_run_mean"].iloc[0]) if len(frozen)
               else math.nan,
               "best_p_holm_vs_frozen": float(p["p_holm"].iloc[0]) if len(p) else math.nan,
               "most_recovered": "", "recovered_share": math.nan, "smallest_drop": "",
               "drop_share": math.nan}
        rand = perf[(perf["algorithm"] == RANDOM_FLOOR) & (perf["size"] == n)
                    & (perf["condition"] == c)]["median_run_mean"]
        # without the random floor nothing is known to be above "near nothing"
        learning = g[g["median_run_mean"] > rand.iloc[0]] if len(rand) else g.iloc[:0]
        if not rec_summary.empty:
            r = rec_summary[(rec_summary["size"] == n) & (rec_summary["condition"] == c)
                            & rec_summary["algorithm"].isin(learning["algorithm"])]
            if not r.empty:
                m = r.groupby("algorithm", sort=False).agg(
                    recovered=("recovered", "mean"), drop=("median_drop_share", "mean"))
                top = m.sort_values(["recovered", "drop"], ascending=[False, True],
                                    kind="stable").iloc[0]
                low = m.sort_values("drop", kind="stable").iloc[0]
                row.update(most_recovered=top.name if top["recovered"] > 0 else "none",
                           recovered_share=float(top["recovered"]),
                           smallest_drop=low.name, drop_share=float(low["drop"]))
        rows.append(row)
    return pd.DataFrame(rows, columns=cols)


def recovery_tables(found: dict[tuple[str, int], Results]) -> tuple[pd.DataFrame, pd.DataFrame]:
    from swarmevo.analysis.recovery import recovery_table

    parts = []
    for (a, n), res in found.items():
        t = recovery_table(res)
        if not t.empty:
            parts.append(t.rename(columns={"treatment": "condition"}).assign(algorithm=a, size=n))
    if not parts:
        return pd.DataFrame(), pd.DataFrame()
    table = pd.concat(parts, ignore_index=True)
    g = table.groupby(["algorithm", "size", "condition", "change", "change_tick", "mode"],
                      sort=False)
    summary = g.agg(n=("replicate", "size"), median_level=("level", "median"),
                    median_drop=("drop", "median"), median_drop_share=("drop_share", "median"),
                    recovered=("recovered", "mean"),
                    median_recovery_ticks=("recovery_ticks", "median")).reset_index()
    return table, summary


#: what a compacted experiment keeps of its gene flow: its rows of ``gene_flow.csv``,
#: written from the full folder before the parts were pruned
GENE_FLOW_FILE = "gene_flow.csv"
GENE_FLOW_COLUMNS = ["algorithm", "size", "condition", "transfers_per_robot_10k_ticks",
                     "final_foreign_share"]


def experiment_gene_flow(a: str, n: int, res: Results) -> pd.DataFrame:
    """The gene-flow rows of one evaluation experiment (``a`` at ``n`` robots): from
    its runs' records where the folder has them, else from its kept
    :data:`GENE_FLOW_FILE` (a compacted folder), else NaN."""
    from swarmevo.analysis.geneflow import foreign_table, load_gene_flow

    names = [t.name for t in res.treatments]
    ev = res.evaluations
    if (ev is None or ev.empty) and (Path(res.directory) / GENE_FLOW_FILE).is_file():
        return read_kept_gene_flow(Path(res.directory) / GENE_FLOW_FILE, a, n, names)
    foreign: dict[str, float] = {}
    if a == "paper":  # the replay follows islands (docs/spec.md §3.4)
        gf = load_gene_flow(res)
        if gf is not None:
            ft = foreign_table(gf.runs, names)
            for c, g in ft.groupby("treatment"):
                foreign[str(c)] = float(g.loc[g["tick"].idxmax(), "mean"])
    rows = []
    for name in names:
        rate = math.nan
        if ev is not None and not ev.empty:
            mine = ev[ev["treatment"] == name]
            runs = mine["replicate"].nunique()
            if runs:  # a robot's ``migrations`` is its running count: its last is its total
                total = mine.groupby(["replicate", "robot"])["migrations"].max().sum()
                rate = float(total) / (runs * n * res.ticks) * 10_000
        rows.append({"algorithm": a, "size": n, "condition": name,
                     "transfers_per_robot_10k_ticks": rate,
                     "final_foreign_share": foreign.get(name, math.nan)})
    return pd.DataFrame(rows, columns=GENE_FLOW_COLUMNS)


def read_kept_gene_flow(path: Path, a: str, n: int, conditions: list[str]) -> pd.DataFrame:
    """A kept :data:`GENE_FLOW_FILE`, checked to be the rows of ``a`` at ``n`` robots,
    one per condition; a :class:`ResultsError` if not."""
    try:
        t = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise ResultsError(f"{path}: unreadable ({type(err).__name__})") from None
    if list(t.columns) != GENE_FLOW_COLUMNS or set(t["algorithm"].astype(str)) != {a} \
            or set(t["size"].tolist()) != {n} or sorted(t["condition"].astype(str)) != \
            sorted(conditions):
        raise ResultsError(f"{path}: not the gene flow of {a} at {n} robots, one row per "
                           f"condition ({', '.join(conditions)})")
    order = {c: k for k, c in enumerate(conditions)}
    t = t.assign(size=int(n)).sort_values("condition", key=lambda c: c.map(order))
    return t.reset_index(drop=True)


def gene_flow_table(found: dict[tuple[str, int], Results]) -> pd.DataFrame:
    return pd.concat([experiment_gene_flow(a, n, res) for (a, n), res in found.items()],
                     ignore_index=True)


def median_curves(found: dict[tuple[str, int], Results]) -> pd.DataFrame:
    parts = []
    for (a, n), res in found.items():
        w = res.windows
        c = w.groupby(["treatment", "tick_last"], as_index=False)["performance"].median()
        parts.append(c.rename(columns={"treatment": "condition"}).assign(
            algorithm=a, size=n, tick_end=c["tick_last"] + 1))
    return pd.concat(parts, ignore_index=True)


def plot_grid(curves: pd.DataFrame, found: dict[tuple[str, int], Results], conditions: list[str],
              sizes: list[int], algorithms: list[str], stem: Path,
              formats: tuple[str, ...]) -> list[Path]:
    """Median performance per window over time: a panel per condition (row) and size
    (column), a line per algorithm (floors dashed), the changes marked."""
    from matplotlib.figure import Figure

    from swarmevo.analysis.figures import _save

    fig = Figure(figsize=(3.4 * len(sizes) + 1.6, 2.3 * len(conditions) + 0.6),
                 layout="constrained")
    axes = fig.subplots(len(conditions), len(sizes), squeeze=False)
    colours = {a: f"C{k % 10}" for k, a in enumerate(algorithms)}
    for i, c in enumerate(conditions):
        for j, n in enumerate(sizes):
            ax = axes[i][j]
            any_res = next((r for (a, m), r in found.items() if m == n), None)
            if any_res is not None:
                t = next((t for t in any_res.treatments if t.name == c), None)
                for cp in (t.change_points if t else ()):
                    if cp.start > 0 and cp.end > cp.start:
                        ax.axvspan(cp.start, cp.end, color="0.85", lw=0)
                    elif cp.start > 0:
                        ax.axvline(cp.start, color="0.6", lw=0.8, ls=":")
            for a in algorithms:
                d = curves[(curves["algorithm"] == a) & (curves["size"] == n)
                           & (curves["condition"] == c)]
                if d.empty:
                    continue
                ax.plot(d["tick_end"], d["performance"], color=colours[a], lw=1.2,
                        ls="--" if a in ("frozen", "random") else "-", label=a)
            if i == 0:
                ax.set_title(f"{n} robots", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{c}\nmedian performance", fontsize=8)
            if i == len(conditions) - 1:
                ax.set_xlabel("tick", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.set_ylim(bottom=0)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)
    return _save(fig, stem, formats)


def markdown_table(df: pd.DataFrame, cols: list[str], fmt: dict[str, str] | None = None) -> str:
    fmt = fmt or {}
    if df.empty:
        return "(none)\n"
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in df[cols].itertuples(index=False):
        cells = []
        for col, v in zip(cols, r, strict=True):
            if isinstance(v, float):
                cells.append("-" if math.isnan(v) else format(v, fmt.get(col, ".3g")))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _floor_section(tests: pd.DataFrame, floor: str, what: str, table: bool) -> list[str]:
    lines = [f"## Beats the {floor} floor ({what}; one-sided rank-sum of run means, Holm "
             "over each algorithm's cells, p < 0.05)", ""]
    if tests.empty:
        return lines + [f"No {floor} floor in these results.", ""]
    for a, g in tests.groupby("algorithm", sort=False):
        wins = g[g["beats_floor"]]
        where = ", ".join(f"{c} at {n}" for c, n in zip(wins["condition"], wins["size"],
                                                       strict=True))
        lines.append(f"- {a}: {'beats it in ' + where if where else 'never beats it'}")
    lines.append("")
    if table:
        lines.append(markdown_table(tests, ["algorithm", "size", "condition", "median",
                                            "median_floor", "p_holm", "beats_floor"]))
    return lines


def make_benchmark_report(folder: str | Path, formats: tuple[str, ...] = ("png", "svg"),
                          out_dir: str | Path | None = None) -> Path:
    """Write the benchmark's report into ``out_dir`` (default FOLDER/report)."""
    from swarmevo.analysis.report import FORMATS
    from swarmevo.errors import UsageError

    formats = tuple(dict.fromkeys(f.lower().lstrip(".") for f in formats))
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise UsageError(f"unknown figure format(s) {bad or formats}; choose from {FORMATS}")
    folder = Path(folder)
    rec = _record(folder)
    found, missing = _load(folder, rec)
    out = Path(out_dir) if out_dir is not None else folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    pairs = int(rec.get("pairs", 1))
    algorithms = [a for a in list(rec.get("algorithms", [])) + list(rec.get("floors", []))
                  if any(k[0] == a for k in found)]
    sizes = [int(n) for n in rec.get("sizes", []) if any(k[1] == int(n) for k in found)]
    first = next(iter(found.values()))
    conditions = [t.name for t in first.treatments]

    runs = run_table(found, pairs)
    runs.to_csv(out / "runs.csv", index=False)
    perf = performance_table(runs)
    perf.to_csv(out / "performance.csv", index=False)
    overall, by_pop = ranking_tables(runs)
    overall.to_csv(out / "ranking.csv", index=False)
    by_pop.to_csv(out / "ranking_by_population.csv", index=False)
    floors = floor_tests(runs)
    floors.to_csv(out / "floors.csv", index=False)
    randoms = floor_tests(runs, RANDOM_FLOOR)
    randoms.to_csv(out / "floors_random.csv", index=False)
    rec_table, rec_summary = recovery_tables(found)
    rec_table.to_csv(out / "recovery.csv", index=False)
    rec_summary.to_csv(out / "recovery_summary.csv", index=False)
    flow = gene_flow_table(found)
    flow.to_csv(out / "gene_flow.csv", index=False)
    coping = coping_table(perf, floors, rec_summary, conditions)
    coping.to_csv(out / "coping.csv", index=False)
    curves = median_curves(found)
    curves.to_csv(out / "curves.csv", index=False)
    files = plot_grid(curves, found, conditions, sizes, algorithms, out / "benchmark", formats)
    choice_path = folder / "tuning" / "choice.json"
    tuning = pd.DataFrame()
    if choice_path.is_file():
        try:
            choice = json.loads(choice_path.read_text("utf-8"))
            tuning = pd.DataFrame(choice["configurations"])
            tuning["settings"] = tuning["settings"].map(json.dumps)
        except (OSError, ValueError, KeyError, TypeError):
            missing.append("tuning/choice.json unreadable")
    tuning.to_csv(out / "tuning.csv", index=False)

    text = [f"# Benchmark {rec['definition'].get('name', '')}", "",
            f"Scale {rec.get('scale')}, {first.ticks:,} ticks per run, windows of "
            f"{first.window_ticks:,}; {rec.get('replicates')} replicates per condition, spread "
            f"over {pairs} prepared populations (replicate r from population r mod {pairs}); "
            f"seeds {rec.get('seeds')}.", ""]
    if missing:
        text += ["Not (yet) in this report: " + "; ".join(missing), ""]
    text += ["## Performance over time", "", f"![benchmark]({files[0].name})", "",
             "## Ranking (mean rank over condition x size cells; 95% bootstrap interval, "
             f"{RANK_BOOTSTRAP} resamples of the runs)", "",
             markdown_table(overall, ["size", "algorithm", "mean_rank", "ci_low", "ci_high", "cells"],
                            {"mean_rank": ".2f", "ci_low": ".2f", "ci_high": ".2f"}),
             "## Ranking per prepared population", "",
             markdown_table(by_pop, ["population", "algorithm", "mean_rank", "ci_low", "ci_high"],
                            {"mean_rank": ".2f", "ci_low": ".2f", "ci_high": ".2f"})]
    if not by_pop.empty:
        tops = by_pop.loc[by_pop.groupby("population")["mean_rank"].idxmin()]
        text += [f"Best per population: {', '.join(f'{p}: {a}' for p, a in zip(tops['population'], tops['algorithm'], strict=True))}.", ""]
    text += ["## Who copes best (per size and change, the algorithms without the floors)", "",
             "Highest median run mean, with the runner-up (95% intervals of the medians) and "
             "the frozen floor's median and the best one's Holm p against it; among the "
             "algorithms above the random floor's median, the one most often recovered "
             "after the changes (\"none\": no run recovered) and the one with the smallest "
             "drop (means over the condition's changes; a negative drop: better after the "
             "change; empty where the random floor is not in).", "",
             markdown_table(coping, ["size", "condition", "best", "best_median", "best_ci_low",
                                     "best_ci_high", "second", "second_median",
                                     "intervals_overlap", "frozen_median",
                                     "best_p_holm_vs_frozen", "most_recovered",
                                     "recovered_share", "smallest_drop", "drop_share"],
                            {"best_median": ".0f", "best_ci_low": ".0f", "best_ci_high": ".0f",
                             "second_median": ".0f", "frozen_median": ".0f",
                             "recovered_share": ".2f", "drop_share": ".2f"})]
    text += _floor_section(floors, "frozen", "the starting genomes, unchanged", True)
    text += _floor_section(randoms, "random", "a fresh random genome each period", False)
    text += ["## Median run mean (95% bootstrap interval of the median)", "",
             markdown_table(perf, ["algorithm", "size", "condition", "n", "median_run_mean",
                                   "ci_low", "ci_high", "median_last_window", "zero_share"]),
             "## Recovery (medians over runs; recovery ticks among the recovered)", "",
             markdown_table(rec_summary, ["algorithm", "size", "condition", "mode", "change_tick",
                                          "median_level", "median_drop", "median_drop_share",
                                          "median_recovery_ticks", "recovered"]),
             "## Gene flow", "",
             markdown_table(flow, ["algorithm", "size", "condition",
                                   "transfers_per_robot_10k_ticks", "final_foreign_share"]),
             "## Tuning (criterion: mean over conditions of the median run mean, at "
             f"{rec['definition'].get('tuning', {}).get('size')} robots, tuning seed)", "",
             markdown_table(tuning, ["algorithm", "configuration", "score", "chosen"])
             if not tuning.empty else "(no tuning record)\n"]
    (out / "report.md").write_text("\n".join(text), encoding="utf-8")
    return out
