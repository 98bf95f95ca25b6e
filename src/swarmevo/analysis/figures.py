"""Figures: performance curves (Fig. 8, Fig. 12), endpoint box plots (Fig. 9,
Fig. 11) and the evolution curves beyond the paper.

Drawn with matplotlib's object API (``matplotlib.figure.Figure``, Agg canvas),
never through pyplot, so no global backend or figure state is touched.
Colours: the Okabe-Ito palette (colour-blind safe). In the 2 x 2 x 2
factorial a treatment's colour is fixed by (structural, recombination), so a
P treatment and its H counterpart share it; as in Fig. 8, P treatments are
drawn dashed and H solid, and in every experiment treatments with network P
are dashed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from swarmevo.analysis.curves import EVOLUTION_METRICS
from swarmevo.analysis.load import Results, Treatment, format_ticks
from swarmevo.io.files import save_figure

OKABE_ITO = (
    "#E69F00",  # orange
    "#56B4E9",  # sky blue
    "#009E73",  # bluish green
    "#D55E00",  # vermillion
    "#0072B2",  # blue
    "#CC79A7",  # reddish purple
    "#000000",  # black
    "#F0E442",  # yellow (last: weak on white)
)
DPI = 150


def styles(treatments: list[Treatment], factorial: bool) -> dict[str, tuple[str, str]]:
    """Treatment name -> (colour, linestyle)."""
    out = {}
    combos: dict[tuple[bool, bool], int] = {}
    for i, t in enumerate(treatments):
        if factorial:
            k = combos.setdefault((t.structural, t.recombination), len(combos))
        else:
            k = i
        out[t.name] = (OKABE_ITO[k % len(OKABE_ITO)], "--" if t.network == "P" else "-")
    return out


def _tick_axis(ax) -> None:
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: format_ticks(int(v)) if v > 0 else "0"))
    ax.set_xlabel("time (ticks)")
    ax.grid(True, color="#dddddd", linewidth=0.5)


def _save(fig: Figure, stem: Path, formats: tuple[str, ...]) -> list[Path]:
    paths = []
    for fmt in formats:
        p = stem.with_suffix("." + fmt)
        save_figure(fig, p, dpi=DPI)
        paths.append(p)
    return paths


def _mark_changes(ax, res: Results, style: dict[str, tuple[str, str]]) -> None:
    """Schedule change points: grey if all treatments share them, else in each colour."""
    sets = {t.change_points for t in res.treatments}
    shared = len(sets) == 1
    labelled = False
    for t in res.treatments:
        colour = "#777777" if shared else style[t.name][0]
        for c in t.change_points:
            label = None if labelled else ("schedule change" if shared else None)
            if c.end > c.start:
                ax.axvspan(c.start, c.end, color=colour, alpha=0.08, linewidth=0, label=label)
            ax.axvline(c.start, color=colour, linestyle=":", linewidth=0.9, label=label if
                       c.end == c.start else None)
            if c.end > c.start:
                ax.axvline(c.end, color=colour, linestyle=":", linewidth=0.9)
            labelled = labelled or label is not None
        if shared:
            break


def plot_performance(res: Results, curves: pd.DataFrame, style: dict[str, tuple[str, str]],
                     stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Fig. 8 / Fig. 12: mean performance per window, 95% band, change points."""
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    _mark_changes(ax, res, style)
    for t in res.treatments:
        c = curves[curves["treatment"] == t.name]
        if c.empty:
            continue
        colour, ls = style[t.name]
        n = int(c["n"].max())
        ax.fill_between(c["tick_end"], c["ci_low"], c["ci_high"], color=colour, alpha=0.15,
                        linewidth=0)
        ax.plot(c["tick_end"], c["mean"], color=colour, linestyle=ls, linewidth=1.6,
                label=f"{t.name} (n={n})")
    _tick_axis(ax)
    ax.set_ylabel(f"performance (points per {res.window_ticks:,} ticks)")
    ax.set_xlim(0, res.ticks)
    ax.set_ylim(bottom=0)
    ax.set_title(f"{res.name}: mean performance, 95% confidence band", fontsize=10)
    # outside the axes: with 8 treatments a legend inside would hide curves
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=7,
               frameon=False)
    return _save(fig, stem, formats)


def plot_endpoints(res: Results, endpoint_data: list[tuple[str, list[str], pd.DataFrame]],
                   style: dict[str, tuple[str, str]], stem: Path,
                   formats: tuple[str, ...]) -> list[Path]:
    """Fig. 9 / Fig. 11: box plots (median, quartiles, whiskers at min and max, as the
    paper's captions say) per endpoint, every replicate as a dot, n under each box."""
    k = len(endpoint_data)
    width = max(3.0, sum(0.75 * len(order) + 1.0 for _, order, _ in endpoint_data))
    fig = Figure(figsize=(min(width, 14.0), 4.2), layout="constrained")
    axes = fig.subplots(1, k, squeeze=False)[0]
    rng = np.random.default_rng(0)  # jitter only: fixed so figures are reproducible
    for ax, (label, order, values) in zip(axes, endpoint_data, strict=True):
        data = [values.loc[values["treatment"] == n, "performance"].to_numpy(float)
                for n in order]
        pos = [i + 1 for i, d in enumerate(data) if len(d)]
        if pos:
            bp = ax.boxplot([data[p - 1] for p in pos], positions=pos, whis=(0, 100),
                            widths=0.6, patch_artist=True, showfliers=False,
                            medianprops={"color": "black", "linewidth": 1.5})
            for patch, p in zip(bp["boxes"], pos, strict=True):
                colour = style[order[p - 1]][0]
                # translucent face, solid edge: the edge keeps the exact colour
                patch.set_facecolor(to_rgba(colour, 0.55))
                patch.set_edgecolor(colour)
                patch.set_linewidth(1.5)
                if style[order[p - 1]][1] == "--":
                    patch.set_linestyle("--")
            for p in pos:
                d = data[p - 1]
                ax.scatter(p + rng.uniform(-0.15, 0.15, len(d)), d, s=6, color="#333333",
                           zorder=3, linewidths=0)
        ax.set_xticks(range(1, len(order) + 1))
        ax.set_xticklabels([f"{n}\nn={len(d)}" for n, d in zip(order, data, strict=True)],
                           fontsize=7, rotation=0 if len(order) <= 4 else 35)
        ax.set_xlim(0.4, len(order) + 0.6)
        ax.set_ylim(bottom=0)
        ax.set_title(f"endpoint window ending at {label} ticks", fontsize=9)
        ax.set_ylabel(f"performance (points per {res.window_ticks:,} ticks)")
        ax.grid(True, axis="y", color="#dddddd", linewidth=0.5)
    return _save(fig, stem, formats)


def plot_evolution(res: Results, evo: pd.DataFrame, style: dict[str, tuple[str, str]],
                   stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Beyond the paper: genome size, hidden neurons, recombinant share, migrations."""
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for ax, (metric, (ylabel, title)) in zip(axes, EVOLUTION_METRICS.items(), strict=True):
        m = evo[evo["metric"] == metric]
        for t in res.treatments:
            c = m[m["treatment"] == t.name]
            if c.empty:
                continue
            colour, ls = style[t.name]
            ax.plot(c["tick_end"], c["mean"], color=colour, linestyle=ls, linewidth=1.4,
                    label=t.name)
        _tick_axis(ax)
        ax.set_xlim(0, res.ticks)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_title(title, fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 8),
                   fontsize=7, frameon=False)
    fig.suptitle(f"{res.name}: evolution per {res.window_ticks:,}-tick window "
                 f"(mean over replicates)", fontsize=10)
    return _save(fig, stem, formats)


def plot_gene_spread(res: Results, spread: pd.DataFrame, style: dict[str, tuple[str, str]],
                     stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Gene flow: robots carrying a hidden-neuron id against the id's age
    (median and 90th percentile over ids, per treatment)."""
    fig = Figure(figsize=(8.0, 3.6), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (col, title) in zip(axes, (("median", "median over ids"),
                                       ("p90", "90th percentile over ids")), strict=True):
        for t in res.treatments:
            c = spread[spread["treatment"] == t.name]
            if c.empty:
                continue
            colour, ls = style[t.name]
            ax.step(c["age"], c[col], where="post", color=colour, linestyle=ls,
                    linewidth=1.4, label=t.name)
        _tick_axis(ax)
        ax.set_xlabel("time since the id appeared (ticks)")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("robots carrying the id")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 8),
                   fontsize=7, frameon=False)
    fig.suptitle(f"{res.name}: spread of hidden-neuron ids (populations at window ends)",
                 fontsize=10)
    return _save(fig, stem, formats)


def plot_foreign_share(res: Results, foreign: pd.DataFrame, style: dict[str, tuple[str, str]],
                       stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Gene flow: the share of a robot's population whose line started elsewhere."""
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.subplots()
    for t in res.treatments:
        c = foreign[foreign["treatment"] == t.name]
        if c.empty:
            continue
        colour, ls = style[t.name]
        ax.plot(c["tick"], c["mean"], color=colour, linestyle=ls, linewidth=1.4, label=t.name)
    _tick_axis(ax)
    ax.set_xlim(0, res.ticks)
    ax.set_ylim(0, 1)
    ax.set_ylabel("foreign share of the population")
    ax.legend(fontsize=7, frameon=False)
    ax.set_title(f"{res.name}: members whose line came from another robot "
                 "(mean over robots and replicates)", fontsize=9)
    return _save(fig, stem, formats)


def plot_genealogy(chain: pd.DataFrame, run: str, stem: Path, formats: tuple[str, ...]
                   ) -> list[Path]:
    """Gene flow: the ancestors of one genome, robot against tick; parent steps
    stay on a robot, migrations jump between robots."""
    fig = Figure(figsize=(6.4, 3.0), layout="constrained")
    ax = fig.subplots()
    c = chain.iloc[::-1]
    ax.plot(c["tick"], c["robot"], color="#999999", linewidth=0.8, drawstyle="steps-post")
    marks = {"initial": ("s", OKABE_ITO[6]), "offspring": ("o", OKABE_ITO[4]),
             "immigrant": ("^", OKABE_ITO[3])}
    for kind, (marker, colour) in marks.items():
        k = c[c["kind"] == kind]
        if len(k):
            ax.scatter(k["tick"], k["robot"], marker=marker, color=colour, s=18, zorder=3,
                       label=f"{kind} ({len(k)})")
    _tick_axis(ax)
    ax.set_xlim(0, max(int(chain["tick"].max()), 1) * 1.05)
    robots = sorted(set(chain["robot"].tolist()) | set(chain["origin_robot"][
        chain["origin_robot"] >= 0].tolist()))
    ax.set_yticks(robots)
    ax.set_ylabel("robot")
    ax.legend(fontsize=7, frameon=False, loc="best")
    ax.set_title(f"genealogy of the best final genome ({run})", fontsize=9)
    return _save(fig, stem, formats)


def plot_residuals(residuals: np.ndarray, stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Normal Q-Q plot of the Table II model's residuals (the paper checks one, IV-B)."""
    from scipy import stats

    fig = Figure(figsize=(4.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    (osm, osr), (slope, intercept, _) = stats.probplot(residuals, dist="norm")
    ax.scatter(osm, osr, s=8, color=OKABE_ITO[4], linewidths=0)
    ax.plot(osm, slope * osm + intercept, color=OKABE_ITO[3], linewidth=1.2)
    ax.set_xlabel("normal quantiles")
    ax.set_ylabel("residuals of log performance")
    ax.set_title("Table II model: Q-Q plot", fontsize=9)
    return _save(fig, stem, formats)


def short_label(label: str, wrap: bool = False) -> str:
    """A variant's label for a figure: the keys without their "ea." section, one
    setting per line where ``wrap`` (a panel title); files keep the full names."""
    text = label.replace("ea.", "")
    return text.replace("+", "\n+") if wrap else text.replace("+", " + ")
