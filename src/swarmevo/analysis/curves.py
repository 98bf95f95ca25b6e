"""Curves over time: mean performance per window (Fig. 8, Fig. 12) and, beyond the
paper, genome size, hidden neurons, recombinant share and migrations.

Performance curves: for each treatment and window, the mean over the
replicates that have that window, its standard error and a 95% confidence
interval from Student's t with n - 1 degrees of freedom
(``scipy.stats.t.ppf``); the band is left out (NaN) where n < 2. Missing
windows simply lower n there. The x value of a window is its end tick
(``tick_last + 1``), so the endpoint of docs/spec.md §5 sits at e.g. 2,000,000.

Evolution curves (``evaluations.parquet``, design.md "Results"): each
evaluation is put in the window holding its first tick; per replicate and
window we take the mean genome size (genes), the mean hidden-neuron count
(node genes), the share of recombinant offspring, and the migrations per
robot in that window (the rise of each robot's running ``migrations`` count
since its previous window, averaged over robots). Then mean and standard error
over replicates.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from swarmevo.analysis.load import Results

CURVE_COLUMNS = ["treatment", "window", "tick_end", "n", "mean", "sd", "se", "ci_low", "ci_high"]

EVOLUTION_METRICS = {
    # metric: (axis label with units, panel title)
    "genome_size": ("genome size (genes)", "Genome size"),
    "hidden": ("hidden neurons (node genes)", "Hidden neurons"),
    "recombinant": ("recombinant offspring (% of evaluations)", "Recombinant offspring"),
    "migrations": ("migrations per robot per window", "Migrations"),
}


def _band(g: pd.DataFrame, value: str) -> pd.DataFrame:
    agg = g.groupby(["treatment", "window"], sort=False).agg(
        tick_end=("tick_end", "max"), n=(value, "count"), mean=(value, "mean"),
        sd=(value, "std")).reset_index()
    agg["se"] = agg["sd"] / np.sqrt(agg["n"])
    with np.errstate(invalid="ignore"):
        half = stats.t.ppf(0.975, agg["n"] - 1) * agg["se"]
    half = np.where(agg["n"] >= 2, half, np.nan)
    agg["ci_low"] = agg["mean"] - half
    agg["ci_high"] = agg["mean"] + half
    return agg


def performance_curves(res: Results) -> pd.DataFrame:
    """Mean performance per window and treatment with a 95% t confidence band."""
    w = res.windows.copy()
    w["tick_end"] = w["tick_last"] + 1
    w["performance"] = w["performance"].astype(float)
    out = _band(w, "performance")
    order = {t.name: i for i, t in enumerate(res.treatments)}
    out = out.sort_values(["treatment", "window"], key=lambda s: s.map(order)
                          if s.name == "treatment" else s)
    return out[CURVE_COLUMNS].reset_index(drop=True)


def evolution_curves(res: Results) -> pd.DataFrame:
    """Long table: treatment, window, tick_end, metric, n, mean, se (replicates)."""
    cols = ["treatment", "window", "tick_end", "metric", "n", "mean", "se"]
    if res.evaluations is None or res.evaluations.empty:
        return pd.DataFrame(columns=cols)
    ev = res.evaluations.copy()
    W = res.window_ticks
    ev["window"] = ev["tick"].astype(np.int64) // W
    keys = ["treatment", "replicate", "window"]
    per_rep = ev.groupby(keys).agg(
        genome_size=("genome_size", "mean"), hidden=("hidden", "mean"),
        recombinant=("recombinant", "mean")).reset_index()
    per_rep["recombinant"] *= 100.0
    # migrations: running count per robot -> rise per window, mean over robots
    m = (ev.groupby(["treatment", "replicate", "robot", "window"])["migrations"].max()
         .reset_index().sort_values(["treatment", "replicate", "robot", "window"]))
    m["rise"] = m.groupby(["treatment", "replicate", "robot"])["migrations"].diff()
    m["rise"] = m["rise"].fillna(m["migrations"])
    mig = m.groupby(keys)["rise"].mean().rename("migrations").reset_index()
    per_rep = per_rep.merge(mig, on=keys, how="left")
    per_rep["tick_end"] = (per_rep["window"] + 1) * W
    frames = []
    for metric in EVOLUTION_METRICS:
        b = _band(per_rep, metric)
        b["metric"] = metric
        frames.append(b)
    out = pd.concat(frames, ignore_index=True)
    return out[cols]
