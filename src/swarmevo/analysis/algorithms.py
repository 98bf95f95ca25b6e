"""The on-board algorithms side by side (docs/spec.md §3.8, §5.5; beyond the paper).

Treatments that share a schedule (the same change points) form a *condition*;
within a condition the algorithms are compared on what the paper compares
(the last full window's performance: Kruskal-Wallis across algorithms, and
each algorithm's rank-sum test against the paper's algorithm, z > 0 when it
ranks higher) and on the benchmark's metrics: the mean window performance
over the whole run, and the final genome size (genes of each robot's last
evaluated genome, mean over robots). Recovery after each change is in the
"Coping with the changes" section, where the same treatments are compared per
change.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from swarmevo.analysis.load import Results, Treatment, format_ticks
from swarmevo.analysis.recovery import final_genome_size
from swarmevo.analysis.stats import kruskal, rank_sum

__all__ = ["algorithm_section", "algorithm_table", "conditions"]

ALGORITHM_COLUMNS = ("condition", "treatment", "algorithm", "n", "median_last_window",
                     "median_mean_performance", "median_final_genome_size", "z_vs_paper",
                     "p_vs_paper")


def _label(group: list[Treatment]) -> str:
    """A condition's name: the treatments' common name before the algorithm
    (``sudden-medea`` -> ``sudden``), else its change ticks."""
    names = [t.name for t in group]
    stripped = {n.removesuffix(f"-{t.algorithm}").removesuffix(f".{t.algorithm}")
                for n, t in zip(names, group, strict=True)}
    if len(stripped) == 1:
        return stripped.pop()
    ticks = sorted({c.start for t in group for c in t.change_points})
    return "changes at " + ", ".join(format_ticks(k) for k in ticks) if ticks else "no change"


def conditions(res: Results) -> list[tuple[str, list[Treatment]]]:
    """Treatments grouped by their change points, in file order; only the groups
    holding more than one algorithm."""
    groups: dict[tuple, list[Treatment]] = {}
    for t in res.treatments:
        groups.setdefault(t.change_points, []).append(t)
    return [(_label(g), g) for g in groups.values() if len({t.algorithm for t in g}) > 1]


def algorithm_table(res: Results) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(one row per treatment of every condition, ``ALGORITHM_COLUMNS``; one row
    per condition: Kruskal-Wallis of the last window across its treatments)."""
    w = res.windows
    last = w[w["window"] == w.groupby(["treatment", "replicate"])["window"].transform("max")]
    mean = w.groupby(["treatment", "replicate"])["performance"].mean()
    size = final_genome_size(res)
    sizes = {} if size is None else {
        (str(t), int(r)): float(v) for t, r, v in size.itertuples(index=False)}
    rows, tests = [], []
    for label, group in conditions(res):
        values = {t.name: last[last["treatment"] == t.name]["performance"].to_numpy(float)
                  for t in group}
        paper = next((t.name for t in group if t.algorithm == "paper"), None)
        for t in group:
            reps = sorted(int(r) for r in last[last["treatment"] == t.name]["replicate"])
            z = p = math.nan
            if paper is not None and t.name != paper:
                test = rank_sum(values[t.name], values[paper], t.name, paper)
                z, p = test.z, test.p
            run_sizes = [sizes[(t.name, r)] for r in reps if (t.name, r) in sizes]
            rows.append({
                "condition": label, "treatment": t.name, "algorithm": t.algorithm,
                "n": len(values[t.name]),
                "median_last_window": float(np.median(values[t.name]))
                if len(values[t.name]) else math.nan,
                "median_mean_performance": float(mean.loc[t.name].median())
                if t.name in mean.index.get_level_values(0) else math.nan,
                "median_final_genome_size": float(np.median(run_sizes)) if run_sizes
                else math.nan,
                "z_vs_paper": z, "p_vs_paper": p})
        kw = kruskal(values)
        tests.append({"condition": label, "treatments": len(group), "H": kw.h, "df": kw.df,
                      "p": kw.p})
    return (pd.DataFrame(rows, columns=list(ALGORITHM_COLUMNS)),
            pd.DataFrame(tests, columns=["condition", "treatments", "H", "df", "p"]))


def algorithm_section(res: Results, out: str | Path) -> str:
    """The report's "Algorithms side by side" section (markdown), writing
    ``algorithms.csv`` and ``algorithm_tests.csv``; "" when no condition holds
    more than one algorithm."""
    from swarmevo.analysis.markdown import table as md_table

    rows, tests = algorithm_table(res)
    if rows.empty:
        return ""
    out = Path(out)
    rows.to_csv(out / "algorithms.csv", index=False)
    tests.to_csv(out / "algorithm_tests.csv", index=False)
    parts = ["## Algorithms side by side (docs/spec.md §3.8)\n\n",
             "Per condition (treatments with the same schedule): the last full window's "
             "performance, the mean window performance over the run and the final genome "
             "size (medians over replicates); rank-sum z of each algorithm against the "
             "paper's (z > 0: it ranks higher) and Kruskal-Wallis across the condition's "
             "algorithms.\n\n"]
    for label, sub in rows.groupby("condition", sort=False):
        parts.append(f"### {label}\n\n")
        parts.append(md_table(sub, ["treatment", "algorithm", "n", "median_last_window",
                                    "median_mean_performance", "median_final_genome_size",
                                    "z_vs_paper", "p_vs_paper"]) + "\n")
        test = tests[tests["condition"] == label]
        if len(test) and not math.isnan(float(test["p"].iloc[0])):
            parts.append(f"Kruskal-Wallis over {int(test['treatments'].iloc[0])} algorithms: "
                         f"H = {float(test['H'].iloc[0]):.2f}, "
                         f"p = {float(test['p'].iloc[0]):.3g}.\n\n")
    parts.append("Data: `algorithms.csv`, `algorithm_tests.csv`.\n\n")
    return "".join(parts)
