"""The claim study's report: the paper's central claim under each reading (docs/spec.md §6.3).

A claim-study folder is a sweep (or a folder of sweeps) over ``structural-h``:
the four H treatments, replicates spread over K independently prepared
populations (replicate r starts from pair r mod K). The paper's central claim
is that H-Rec-Struct is the best of them: at 2M ticks its endpoint ranks above
H-Struct (Wilcoxon z = 2.0), H-Rec (z = 5.0) and H (z = 7.6).

- :func:`claim_rows`: for every finished variant (the sweep report's
  :func:`swarmevo.analysis.sweep.finished_variants`), the rank-sum z of
  H-Rec-Struct against each other treatment at the last endpoint, over all
  replicates and per prepared population, with a 95% interval z +- 1.96 (under
  a location shift the normal approximation's z has unit variance around its
  mean, so this is the interval for the mean z a rerun of the same design
  would give);
- :func:`plot_claim_map` (``claim-map.png``): those z against the setting,
  the pooled z with its interval, one thin line per prepared population, the
  paper's z as reference lines;
- :func:`plot_setting_curves`: Fig. 8-style performance curves (median and
  quartiles over replicates) per setting;
- :func:`composition_curves` / :func:`plot_composition`: genome size and
  hidden neurons over time (from ``evaluations.parquet``, where kept);
- :func:`mutational_load`: a controlled measurement, for each variant's own
  prepared H populations: every member and ``offspring`` mutants of it (the
  variant's mutation, structural on) run as homogeneous teams in the
  preparation's arena and schedule from the same arena seeds; the load is
  1 - (offspring score / parent score), per parent. It runs the arena, so
  ``swarmevo claim-load`` writes it once and the report reads the CSV.

Per-population z rest on 10 + 10 values and so are about sqrt(5) smaller
than a pooled z of the same effect; the map shows both for what they are.
"""

from __future__ import annotations

import warnings as pywarnings
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from swarmevo.analysis.figures import short_label as _short
from swarmevo.analysis.load import load_results
from swarmevo.analysis.pairs import prepared_pairs
from swarmevo.analysis.stats import rank_sum
from swarmevo.io.files import save_figure

__all__ = ["BEST", "CLAIM_COLUMNS", "LOAD_COLUMNS", "PAPER_Z", "claim_rows", "claim_section",
           "composition_curves", "mutational_load", "plot_claim_map", "plot_composition",
           "plot_load", "plot_setting_curves"]

BEST = "H-Rec-Struct"
#: The paper's Fig. 9: H-Rec-Struct against each other H treatment at 2M ticks.
PAPER_Z = {"H-Struct": 2.0, "H-Rec": 5.0, "H": 7.6}
Z95 = 1.959963984540054
CLAIM_COLUMNS = ["sweep", "variant", "endpoint_tick", "other", "population", "n_best",
                 "n_other", "median_best", "median_other", "z", "lo", "hi", "p"]
LOAD_COLUMNS = ["sweep", "variant", "structural_rate", "structural_scope", "pair", "member",
                "parent_score", "offspring_score", "load", "changed_genes", "parent_genes"]


def _endpoint_table(vdir: Path):
    with pywarnings.catch_warnings():
        pywarnings.simplefilter("ignore")
        res = load_results(vdir)
    names = [t.name for t in res.treatments]
    if BEST not in names or not all(o in names for o in PAPER_Z):
        return res, None, None
    tick = max(e.tick for e in res.endpoints) if res.endpoints else res.ticks
    window = tick // res.window_ticks - 1
    rows = res.windows[res.windows["window"] == window]
    return res, rows, tick


def claim_rows(variants: list[tuple[str, str, Path]]) -> pd.DataFrame:
    """One row per variant, other treatment and population ("all", or the pair)."""
    rows = []
    for sweep, name, vdir in variants:
        res, w, tick = _endpoint_table(vdir)
        if w is None:
            continue
        k = prepared_pairs(res)
        for other in PAPER_Z:
            groups = [("all", w)]
            if k > 1:
                groups += [(str(p), w[w["replicate"] % k == p]) for p in range(k)]
            for label, g in groups:
                a = g.loc[g["treatment"] == BEST, "performance"].to_numpy(float)
                b = g.loc[g["treatment"] == other, "performance"].to_numpy(float)
                rs = rank_sum(a, b, BEST, other)
                rows.append({"sweep": sweep, "variant": name, "endpoint_tick": tick,
                             "other": other, "population": label, "n_best": len(a),
                             "n_other": len(b),
                             "median_best": float(np.median(a)) if len(a) else np.nan,
                             "median_other": float(np.median(b)) if len(b) else np.nan,
                             "z": rs.z, "lo": rs.z - Z95, "hi": rs.z + Z95, "p": rs.p})
    return pd.DataFrame(rows, columns=CLAIM_COLUMNS)


def _labels(table: pd.DataFrame) -> list[str]:
    seen: list[str] = []
    for s, v in zip(table["sweep"], table["variant"], strict=True):
        label = f"{s}: {v}"
        if label not in seen:
            seen.append(label)
    return seen


def _save(fig: Figure, stem: Path, formats: tuple[str, ...]) -> list[Path]:
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        save_figure(fig, path, dpi=150, bbox_inches="tight")
        paths.append(path)
    return paths


def plot_claim_map(table: pd.DataFrame, stem: Path, formats: tuple[str, ...] = ("png",)
                   ) -> list[Path]:
    """``claim-map``: z of H-Rec-Struct against each other treatment per setting."""
    labels = _labels(table)
    x = {lab: i for i, lab in enumerate(labels)}
    fig = Figure(figsize=(max(6.0, 0.55 * len(labels) + 2), 9.5))
    axes = fig.subplots(len(PAPER_Z), 1, sharex=True)
    for ax, (other, paper_z) in zip(axes, PAPER_Z.items(), strict=True):
        sub = table[table["other"] == other]
        sub = sub.assign(label=sub["sweep"] + ": " + sub["variant"])
        for pop, g in sub[sub["population"] != "all"].groupby("population"):
            g = g.sort_values("label", key=lambda s: s.map(x))
            ax.plot(g["label"].map(x), g["z"], color="0.6", lw=0.8, marker=".", ms=4,
                    label="one prepared population" if pop == "0" else None)
        pooled = sub[sub["population"] == "all"]
        xs = pooled["label"].map(x).to_numpy(float)
        ax.errorbar(xs, pooled["z"], yerr=Z95, fmt="o", color="#0072B2", capsize=3,
                    label="all replicates, 95% interval")
        ax.axhline(paper_z, color="#D55E00", ls="--", lw=1.2, label=f"paper: z = {paper_z}")
        ax.axhline(Z95, color="0.3", ls=":", lw=0.8)
        ax.axhline(-Z95, color="0.3", ls=":", lw=0.8)
        ax.axhline(0, color="0.3", lw=0.6)
        ax.set_ylabel(f"z: {BEST} vs {other}")
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xticks(range(len(labels)))
    axes[-1].set_xticklabels([_short(lab) for lab in labels], rotation=60, ha="right",
                             fontsize=7)
    fig.suptitle("The paper's central claim under each reading (Wilcoxon z at the endpoint; "
                 "z > 0: H-Rec-Struct ranks higher)", fontsize=9)
    return _save(fig, stem, formats)


def plot_setting_curves(variants: list[tuple[str, str, Path]], stem: Path,
                        formats: tuple[str, ...] = ("png",)) -> list[Path]:
    """Fig. 8-style curves: one panel per setting, median and quartiles per treatment."""
    colours = {"H": "#999999", "H-Rec": "#E69F00", "H-Struct": "#56B4E9", BEST: "#D55E00"}
    n = len(variants)
    cols = min(4, max(1, n))
    rows = -(-n // cols)
    fig = Figure(figsize=(3.6 * cols, 3.2 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    for ax, (sweep, name, vdir) in zip(axes, variants, strict=False):
        with pywarnings.catch_warnings():
            pywarnings.simplefilter("ignore")
            res = load_results(vdir)
        w = res.windows
        for t in [t.name for t in res.treatments]:
            g = w[w["treatment"] == t].groupby("window")["performance"]
            q = g.quantile([0.25, 0.5, 0.75]).unstack()
            tick = (q.index.to_numpy() + 1) * res.window_ticks
            c = colours.get(t, None)
            ax.plot(tick, q[0.5], color=c, lw=1.2, label=t)
            ax.fill_between(tick, q[0.25], q[0.75], color=c, alpha=0.15, lw=0)
        ax.set_title(_short(f"{sweep}: {name}", wrap=True), fontsize=7)
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend(fontsize=6)
    fig.supxlabel("tick")
    fig.supylabel("performance per window (median, quartiles)")
    return _save(fig, stem, formats)


def composition_curves(variants: list[tuple[str, str, Path]]) -> pd.DataFrame:
    """Median genome size and hidden neurons per window, treatment and setting."""
    out = []
    for sweep, name, vdir in variants:
        with pywarnings.catch_warnings():
            pywarnings.simplefilter("ignore")
            res = load_results(vdir)
        ev = res.evaluations
        if ev is None:
            continue
        ev = ev.assign(window=ev["tick"] // res.window_ticks)
        g = ev.groupby(["treatment", "window"], sort=False)
        agg = g.agg(genome_size=("genome_size", "median"), hidden=("hidden", "median"),
                    evaluations=("score", "size")).reset_index()
        agg.insert(0, "variant", name)
        agg.insert(0, "sweep", sweep)
        agg["tick"] = (agg["window"] + 1) * res.window_ticks
        out.append(agg)
    cols = ["sweep", "variant", "treatment", "window", "genome_size", "hidden", "evaluations",
            "tick"]
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=cols)


def plot_composition(comp: pd.DataFrame, stem: Path, formats: tuple[str, ...] = ("png",)
                     ) -> list[Path]:
    """Genome size and hidden neurons over time: one panel per setting (as the
    setting curves), the two structural treatments in their colours; genes solid
    on the left axis, hidden neurons dotted on the right (both shared by all panels)."""
    colours = {"H-Struct": "#56B4E9", BEST: "#D55E00"}
    struct = comp[comp["treatment"].isin(list(colours))]
    keys = list(dict.fromkeys(zip(struct["sweep"], struct["variant"], strict=True)))
    n = max(1, len(keys))
    cols = min(4, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.6 * cols, 3.2 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    hid_max = float(struct["hidden"].max()) if len(struct) else 1.0
    twins = []
    for ax, (sweep, name) in zip(axes, keys, strict=False):
        g = struct[(struct["sweep"] == sweep) & (struct["variant"] == name)]
        tw = ax.twinx()
        twins.append(tw)
        for t, c in colours.items():
            h = g[g["treatment"] == t]
            ax.plot(h["tick"], h["genome_size"], color=c, lw=1.2, label=f"{t}: genes")
            tw.plot(h["tick"], h["hidden"], color=c, lw=1.0, ls=":", label=f"{t}: hidden neurons")
        tw.set_ylim(0, 1.1 * hid_max)
        ax.set_title(_short(f"{sweep}: {name}", wrap=True), fontsize=7)
    for tw in twins[1:]:
        tw.sharey(twins[0])
    for i, tw in enumerate(twins):
        if i % cols != cols - 1 and i != len(twins) - 1:
            tw.tick_params(labelright=False)
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    if twins:
        h1, l1 = axes[0].get_legend_handles_labels()
        h2, l2 = twins[0].get_legend_handles_labels()
        axes[0].legend(h1 + h2, l1 + l2, fontsize=6, loc="center right")
    fig.supxlabel("tick")
    fig.supylabel("genes (solid; median over evaluations)")
    fig.text(1.0, 0.5, "hidden neurons (dotted; median)", rotation=90, va="center",
             ha="left", fontsize=10)
    return _save(fig, stem, formats)


# -- mutational load ----------------------------------------------------------------
def _changed_genes(a, b) -> int:
    """Genes in one genome and not the other (node ids, then links by their ends)."""
    na, nb = set(a.node_ids.tolist()), set(b.node_ids.tolist())
    la = set(zip(a.link_src.tolist(), a.link_dst.tolist(), strict=True))
    lb = set(zip(b.link_src.tolist(), b.link_dst.tolist(), strict=True))
    return len(na ^ nb) + len(la ^ lb)


def _team_scores(config, seed, schedule, genomes, ticks: int) -> np.ndarray:
    """Mean score per robot of each genome run as a homogeneous team: one arena per
    genome, every arena from the same ``seed`` (common random numbers)."""
    from swarmevo.arena.batch import ArenaBatch

    batch = ArenaBatch(config, [seed] * len(genomes), schedule)
    batch.set_genomes([[g] * config.n_robots for g in genomes])
    batch.run(ticks)
    return batch.scores.mean(axis=1)


def mutational_load(variants: list[tuple[str, str, Path]], offspring: int = 4,
                    ticks: int = 10_000, teams: int = 2, seed: int = 20261224,
                    progress=None) -> pd.DataFrame:
    """The load of each variant's mutation on its own prepared H populations.

    For each prepared pair's H population, each member (parent) runs as a
    homogeneous team in ``teams`` arenas (seeds from ``seed``, the same for
    every genome: common random numbers) for ``ticks`` ticks under the
    preparation's first schedule, and so does each of ``offspring`` mutants
    (the variant's mutation parameters, structural on; generator from
    ``seed``, the pair and the member). The row holds the parent's and the
    offspring's mean score and the load 1 - offspring / parent (NaN where the
    parent scores 0).
    """
    from swarmevo.experiment.populations import prepared_path, read_populations
    from swarmevo.experiment.registry import load_experiment
    from swarmevo.genome import mutate

    rows = []
    for sweep, name, vdir in variants:
        exp = load_experiment(vdir / "experiment.toml")
        prep = exp.preparation
        if prep is None:
            continue
        root = vdir / "preparation"
        k = prep.pairs
        config = prep.arena_config
        schedule = list(prep.treatments[0].schedule)
        params = exp.ea.mutation_params("H", True)
        arena_seeds = [np.random.SeedSequence([seed, 7, a]) for a in range(teams)]
        for pair in range(k):
            path = prepared_path(root, "H", pair)
            members = [g for genomes, _ in read_populations(path, str(path)) for g in genomes]
            kids, parents = [], []
            for m, g in enumerate(members):
                rng = np.random.default_rng([seed, pair, m])
                for _ in range(offspring):
                    kids.append(mutate(g, rng, params))
                    parents.append(m)
            genomes = members + kids
            per = np.mean([_team_scores(config, s, schedule, genomes, ticks)
                           for s in arena_seeds], axis=0)
            parent_score = per[:len(members)]
            kid_score = per[len(members):]
            for m, g in enumerate(members):
                idx = [i for i, p in enumerate(parents) if p == m]
                ps, os_ = float(parent_score[m]), float(kid_score[idx].mean())
                rows.append({
                    "sweep": sweep, "variant": name,
                    "structural_rate": exp.ea.structural_rate,
                    "structural_scope": exp.ea.structural_scope, "pair": pair, "member": m,
                    "parent_score": ps, "offspring_score": os_,
                    "load": 1.0 - os_ / ps if ps > 0 else np.nan,
                    "changed_genes": float(np.mean([_changed_genes(g, kids[i]) for i in idx])),
                    "parent_genes": len(g.node_ids) + len(g.link_src)})
            if progress is not None:
                progress(f"{sweep}: {name}: pair {pair + 1} of {k}")
    return pd.DataFrame(rows, columns=LOAD_COLUMNS)


def plot_load(load: pd.DataFrame, stem: Path, formats: tuple[str, ...] = ("png",)) -> list[Path]:
    """The mutational load (median over parents, quartiles) against the structural rate,
    one line per scope."""
    fig = Figure(figsize=(8, 3.5))
    ax1, ax2 = fig.subplots(1, 2)
    for scope, g in load.groupby("structural_scope", sort=False):
        s = g.groupby("structural_rate")
        q = s["load"].quantile([0.25, 0.5, 0.75]).unstack()
        ax1.errorbar(q.index, q[0.5], yerr=[q[0.5] - q[0.25], q[0.75] - q[0.5]], marker="o",
                     capsize=3, label=f"scope = {scope}")
        c = s["changed_genes"].mean()
        ax2.plot(c.index, c.values, marker="o", label=f"scope = {scope}")
    ax1.set_xlabel("structural rate")
    ax1.set_ylabel("load: 1 - offspring / parent score")
    ax2.set_xlabel("structural rate")
    ax2.set_ylabel("genes gained or lost per offspring (mean)")
    ax1.axhline(0, color="0.3", lw=0.6)
    ax1.legend(fontsize=7)
    return _save(fig, stem, formats)


def claim_section(variants: list[tuple[str, str, Path]], out: Path,
                  formats: tuple[str, ...] = ("png", "svg")) -> list[str]:
    """The claim study's part of a sweep report (markdown lines) over its finished
    variants (sweep, variant, folder); [] when none has the four H treatments."""
    from swarmevo.analysis.markdown import table

    claims = claim_rows(variants)
    if claims.empty:
        return []
    studied = set(zip(claims["sweep"], claims["variant"], strict=True))
    variants = [v for v in variants if (v[0], v[1]) in studied]  # the four H treatments
    claims.to_csv(out / "claim_map.csv", index=False)
    lines = ["## The paper's central claim under each reading", "",
             "H-Rec-Struct against each other H treatment at the endpoint (Wilcoxon z, "
             "95% interval z +- 1.96; the paper: "
             + ", ".join(f"{o} z = {z}" for o, z in PAPER_Z.items())
             + "). Thin lines in the map: one prepared population each (a fraction of the "
               "replicates, so a smaller z for the same effect).", ""]
    files = plot_claim_map(claims, out / "claim-map", formats)
    lines += [f"![claim map]({files[0].name})", ""]
    pooled = claims[claims["population"] == "all"]
    wide = pooled.pivot_table(index=["sweep", "variant"], columns="other", values="z",
                              aggfunc="first", sort=False).reset_index()
    wide.columns.name = None
    best = pooled.groupby(["sweep", "variant"], sort=False).apply(
        lambda g: bool((g["z"] > 0).all() and (g["p"] < 0.05).all()),
        include_groups=False).rename("claim holds").reset_index()
    wide = wide.merge(best, on=["sweep", "variant"])
    lines += ["z per setting, all replicates; *claim holds*: H-Rec-Struct above all "
              "three at p < 0.05.", "", table(wide.round(2)), ""]
    files = plot_setting_curves(variants, out / "setting-curves", formats)
    lines += ["### Performance per setting (Fig. 8 style)", "",
              f"![curves]({files[0].name})", ""]
    comp = composition_curves(variants)
    if not comp.empty:
        comp.to_csv(out / "composition.csv", index=False)
        files = plot_composition(comp, out / "composition", formats)
        lines += ["### Genome composition over time", "", f"![composition]({files[0].name})",
                  ""]
    load_csv = out / "mutational_load.csv"
    if load_csv.is_file():
        load = pd.read_csv(load_csv)
        files = plot_load(load, out / "mutational-load", formats)
        g = load.groupby(["structural_scope", "structural_rate"])
        summary = g["load"].median().rename("median load").to_frame().join(
            g["changed_genes"].mean().rename("genes changed (mean)")).reset_index()
        lines += ["### Mutational load against the rate", "",
                  f"![load]({files[0].name})", "", table(summary.round(3)), ""]
    else:
        lines += ["(No mutational_load.csv in the report folder: `swarmevo mutational-load "
                  "FOLDER` measures it.)", ""]
    return lines
