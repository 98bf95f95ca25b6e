"""The robustness report of a sweep: each published claim under each variant (docs/spec.md §6).

For every finished variant of a sweep folder (``sweep.json``, written by
:mod:`swarmevo.experiment.sweep`) the ordinary analysis runs (endpoints,
rank-sum tests, Kruskal-Wallis, Table II, the comparison with the paper).
The report then puts the claims side by side:

- ``robustness.csv``: one row per claim, one column per variant, the verdict
  and our figure (z and p, or the estimate);
- ``treatments.csv``: per variant and endpoint, each treatment's median and the
  share of its endpoint values that are 0;
- ``robustness.png`` (and the other formats asked for): the verdicts as a heat map;
- ``report.md``: the tables, and every verdict that differs from the base's in words.

A folder whose subfolders are sweeps (the built-in ``assumptions``: structural
and incremental) gets one report with a section per sweep.
"""

from __future__ import annotations

import json
import warnings as pywarnings
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from swarmevo.analysis.compare import compare
from swarmevo.analysis.figures import short_label
from swarmevo.analysis.load import ResultsError, load_results
from swarmevo.analysis.markdown import table
from swarmevo.analysis.report import analyse_endpoints
from swarmevo.errors import ConfigError
from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.sweep import check_name
from swarmevo.io.files import save_figure

VERDICT_CODE = {"agrees": 3, "partly": 2, "no difference": 2, "disagrees": 1}
# Okabe-Ito: bluish green, yellow, vermillion; grey for n/a and not tested
VERDICT_COLORS = ("#BBBBBB", "#D55E00", "#F0E442", "#009E73")


def sweep_folders(folder: Path) -> list[Path]:
    """``folder`` itself if it is a sweep, else its subfolders that are."""
    folder = Path(folder)
    if (folder / "sweep.json").is_file():
        return [folder]
    if folder.is_dir():
        return sorted(p for p in folder.iterdir() if (p / "sweep.json").is_file())
    return []


def is_sweep(folder: Path) -> bool:
    return bool(sweep_folders(folder))


def _read_record(folder: Path) -> dict:
    path = folder / "sweep.json"
    try:
        record = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError, RecursionError) as err:
        raise ResultsError(f"{path}: cannot read ({type(err).__name__}: {str(err)[:120]})"
                           ) from None
    if not isinstance(record, dict) or not isinstance(record.get("variants", []), list):
        raise ResultsError(f"{path}: not a swarmevo sweep record")
    for v in record.get("variants", []):  # each names a folder inside this one
        name = v.get("name") if isinstance(v, dict) else None
        try:
            check_name(name, "variant name", str(path))
        except ConfigError as err:
            raise ResultsError(str(err)) from None
    return record




def _labelled(sweeps: list[Path]) -> list[tuple[str, dict, Path]]:
    """(label, record, folder) per sweep: the sweep's name, or its folder's name
    where two sweeps of the folder carry the same name (two sweeps of one
    experiment), so no two sweeps' figures, files or rows share a label."""
    records = [_read_record(sw) for sw in sweeps]
    names = [r.get("name", sw.name) for r, sw in zip(records, sweeps, strict=True)]
    if len(set(names)) < len(names):
        names = [sw.name for sw in sweeps]
    return list(zip(names, records, sweeps, strict=True))


def finished_variants(folder: Path) -> list[tuple[str, str, Path]]:
    """(sweep label, variant, folder) of every finished variant under ``folder`` (a
    sweep or a folder of sweeps), in the sweeps' order."""
    out = []
    for label, record, sw in _labelled(sweep_folders(Path(folder))):
        for v in record.get("variants", []):
            if ResultsDir(sw / v["name"]).complete():
                out.append((label, v["name"], sw / v["name"]))
    return out


def analyse_sweep(folder: Path) -> tuple[dict, pd.DataFrame, pd.DataFrame, list[str]]:
    """(record, claims: one row per claim and variant, treatments, notes)."""
    record = _read_record(folder)
    claims, treatments, notes = [], [], []
    for v in record.get("variants", []):
        name = v["name"]
        vdir = folder / name
        if not ResultsDir(vdir).complete():
            notes.append(f"variant {name}: not finished, left out")
            continue
        with pywarnings.catch_warnings():
            pywarnings.simplefilter("ignore")
            res = load_results(vdir)
            eps = analyse_endpoints(res)
            comp, _ = compare(res, eps)
        comp.insert(0, "variant", name)
        claims.append(comp)
        for e in eps:
            vals = e.values
            for t in e.order:
                x = vals.loc[vals["treatment"] == t, "performance"].to_numpy()
                treatments.append({"variant": name, "endpoint": e.endpoint.label,
                                   "treatment": t, "n": len(x),
                                   "median": float(np.median(x)) if len(x) else np.nan,
                                   "zero_fraction": float(np.mean(x == 0)) if len(x) else np.nan})
    cols = ["variant", "experiment", "endpoint", "claim", "paper", "ours", "verdict"]
    claims_df = pd.concat(claims, ignore_index=True) if claims else pd.DataFrame(columns=cols)
    return record, claims_df, pd.DataFrame(treatments), notes


def robustness_table(claims: pd.DataFrame, variants: list[str]) -> pd.DataFrame:
    """Rows: claims (with the paper's figure); columns: variants; cells: 'verdict (ours)'."""
    if claims.empty:
        return pd.DataFrame(columns=["claim", "endpoint", "paper", *variants])
    cell = [o if o.startswith(v) else f"{v} ({o})"
            for v, o in zip(claims["verdict"], claims["ours"], strict=True)]
    claims = claims.assign(cell=cell)
    wide = claims.pivot_table(index=["claim", "endpoint", "paper"], columns="variant",
                              values="cell", aggfunc="first")
    order = list(dict.fromkeys(zip(claims["claim"], claims["endpoint"], claims["paper"],
                                   strict=True)))
    wide = wide.reindex(order)
    present = [v for v in variants if v in wide.columns]
    return wide[present].reset_index()


def verdict_changes(claims: pd.DataFrame, base: str = "base") -> list[str]:
    """Each claim whose verdict under a variant differs from the base's, in words."""
    if claims.empty or base not in set(claims["variant"]):
        return []
    key = ["claim", "endpoint"]
    b = claims[claims["variant"] == base].set_index(key)
    out = []
    for _, row in claims[claims["variant"] != base].iterrows():
        k = (row["claim"], row["endpoint"])
        if k not in b.index or row["verdict"] == "n/a":
            continue
        was = b.loc[k]
        if isinstance(was, pd.DataFrame):
            was = was.iloc[0]
        if row["verdict"] != was["verdict"]:
            out.append(f"{row['claim']} ({row['endpoint']}): {was['verdict']} in the base "
                       f"({was['ours']}), {row['verdict']} with {row['variant']} "
                       f"({row['ours']})")
    return out


def plot_robustness(claims: pd.DataFrame, variants: list[str], title: str, stem: Path,
                    formats: tuple[str, ...]) -> list[Path]:
    rows = list(dict.fromkeys(zip(claims["claim"], claims["endpoint"], strict=True)))
    cols = [v for v in variants if v in set(claims["variant"])]
    grid = np.zeros((len(rows), len(cols)))
    lookup = {(r["claim"], r["endpoint"], r["variant"]): VERDICT_CODE.get(r["verdict"], 0)
              for _, r in claims.iterrows()}
    for i, (c, e) in enumerate(rows):
        for j, v in enumerate(cols):
            grid[i, j] = lookup.get((c, e, v), 0)
    fig = Figure(figsize=(4.0 + 0.3 * max(len(cols), 1), 2.4 + 0.28 * max(len(rows), 1)))
    ax = fig.add_subplot()
    ax.imshow(grid, cmap=ListedColormap(VERDICT_COLORS), vmin=-0.5, vmax=3.5, aspect="auto")
    ax.set_xticks(range(len(cols)), [short_label(c) for c in cols], rotation=60, ha="right",
                  fontsize=7)
    ax.set_yticks(range(len(rows)), [f"{c} [{e}]" for c, e in rows], fontsize=7)
    ax.set_title(f"{title}: verdict on each published claim", fontsize=9)
    handles = [Patch(color=VERDICT_COLORS[k], label=label)
               for label, k in (("agrees", 3), ("partly / no difference", 2), ("disagrees", 1),
                                ("not tested / n/a", 0))]
    ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.06), ncol=2,
              fontsize=7, frameon=False)
    paths = []
    for fmt in formats:
        p = stem.with_suffix(f".{fmt}")
        save_figure(fig, p, dpi=130, bbox_inches="tight")
        paths.append(p)
    return paths


def make_sweep_report(folder: str | Path, formats: tuple[str, ...] = ("png", "svg"),
                      out_dir: str | Path | None = None) -> Path:
    """Write ``report/`` for a sweep folder (or a folder of sweeps); returns it."""
    folder = Path(folder)
    sweeps = sweep_folders(folder)
    if not sweeps:
        raise ResultsError(f"{folder}: no sweep.json here or in its subfolders")
    out = Path(out_dir) if out_dir is not None else folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"# Robustness of the paper's claims: {folder.name}", "",
             "Each column is a variant of the base experiment with one setting changed "
             "(docs/spec.md §6); each cell is the verdict on a published claim, with our "
             "figure. Verdicts: *agrees* (significant, same sign, or not significant where "
             "the paper found nothing), *partly* (same sign, not significant), *disagrees*.",
             ""]
    for name, _, sw in _labelled(sweeps):
        record, claims, treatments, notes = analyse_sweep(sw)
        prefix = "" if len(sweeps) == 1 else f"{name}-"
        variants = [v["name"] for v in record.get("variants", [])]
        wide = robustness_table(claims, variants)
        claims.to_csv(out / f"{prefix}claims.csv", index=False)
        wide.to_csv(out / f"{prefix}robustness.csv", index=False)
        treatments.to_csv(out / f"{prefix}treatments.csv", index=False)
        # scale and replicates are recorded only where the sweep set them
        given = ", ".join(f"{k} {record[k]}" for k in ("design", "scale", "replicates")
                          if record.get(k) is not None)
        lines += [f"## {name}: {record.get('experiment')} ({given})", ""]
        if not claims.empty:
            files = plot_robustness(claims, variants, name, out / f"{prefix}robustness",
                                    formats)
            lines += [f"![verdicts]({files[0].name})", ""]
            lines += ["### Claims by variant", "", table(wide), ""]
            agree = claims[claims["verdict"] != "n/a"].groupby(["claim", "endpoint"],
                                                               sort=False)
            counts = agree["verdict"].apply(lambda s: f"{int((s == 'agrees').sum())} of "
                                                      f"{len(s)}").reset_index()
            counts.columns = ["claim", "endpoint", "variants agreeing"]
            lines += ["### How many variants agree", "", table(counts), ""]
        changes = verdict_changes(claims)
        lines += ["### Verdicts that change", ""]
        lines += [f"- {c}" for c in changes] or ["- none: every finished variant gives the "
                                                 "base's verdicts"]
        lines.append("")
        if not treatments.empty:
            t = treatments.pivot_table(index=["endpoint", "treatment"], columns="variant",
                                       values="zero_fraction", aggfunc="first")
            t = t[[v for v in variants if v in t.columns]].reset_index()
            m = treatments.pivot_table(index=["endpoint", "treatment"], columns="variant",
                                       values="median", aggfunc="first")
            m = m[[v for v in variants if v in m.columns]].reset_index()
            lines += ["### Share of endpoint values that are 0", "", table(t), "",
                      "### Treatment medians", "", table(m), ""]
        if notes:
            lines += ["### Notes", ""] + [f"- {n}" for n in notes] + [""]
    from swarmevo.analysis.claim import claim_section

    lines += claim_section(finished_variants(folder), out, formats)
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out
