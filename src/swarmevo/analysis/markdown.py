"""report.md: our figures and numbers, and the paper's beside them.

Plain Markdown (GitHub tables), written by hand rather than through
``DataFrame.to_markdown`` so that no optional dependency (tabulate) is needed.
"""

from __future__ import annotations

import math

import pandas as pd

from swarmevo.analysis.compare import JUDGED, EndpointResult
from swarmevo.analysis.load import Results

METHODS = """\
## Methods

- Performance: points dispensed by all stations of an arena in a window of
  {window:,} ticks (docs/spec.md §4; paper IV-A). Curves: mean over replicates per window,
  band = 95% confidence interval of the mean (Student's t, n - 1 df).
- Endpoint: the last full window ending at or before the endpoint tick.
- Wilcoxon rank-sum (two independent samples): normal approximation with the
  tie-corrected variance and a continuity correction of 0.5, two-sided, as JMP
  reports it (`scipy.stats.mannwhitneyu(method="asymptotic", use_continuity=True)`);
  z > 0 when the first treatment ranks higher. `ranksum.csv` also has
  `scipy.stats.ranksums` (no tie or continuity correction) as `z_uncorrected`.
- Kruskal-Wallis: `scipy.stats.kruskal` (tie-corrected H, chi^2 with k - 1 df),
  at every endpoint with three or more treatments.
- Table II: OLS (`statsmodels`) of ln(performance) on Network (H = 1), Struct
  (on = 1), Rec (on = 1) and their two-way interactions, zeros excluded; fitted
  when the treatments form the 2 x 2 x 2 factorial. AIC as R's `AIC(lm)`
  (-2 logLik + 2 (p + 1)); `aic_full` is the model with the three-way term.
- Verdicts: where the paper found a significant effect, *agrees* = ours
  significant (p < 0.05) with the same sign, *partly* = same sign but not
  significant, *no difference* = ours exactly 0 (a tie), *disagrees* = opposite
  sign; where the paper found none, *agrees* = ours not significant either.
- Verdict stability: each claim is judged again at the windows just before and
  after its endpoint (`before`, `after`); `stable` = *flips* where either
  verdict differs, so a verdict that holds in one window only is visible.
- The paper's own inconsistencies: its text names H-Rec as the next best
  treatment after H-Rec-Struct, while Fig. 9's caption and Table II's means
  make it H-Struct (we compare with the figure and the table); Table II prints
  Rec's t and p swapped (t = 0.872, p = 0.16, while 0.012 / 0.074 = 0.16): we
  compare only "not significant".
"""


def _cell(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if v != 0 and abs(v) < 0.001:
            return f"{v:.1e}"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:,.0f}"
    return str(v)


def table(df: pd.DataFrame, columns: list[str] | None = None) -> str:
    cols = columns or list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        lines.append("| " + " | ".join(_cell(row[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _figure(files: dict[str, list[str]], key: str, caption: str) -> str:
    names = files.get(key, [])
    if not names:
        return ""
    shown = next((n for n in names if n.endswith(".png")), None)
    also = ", ".join(f"[{n}]({n})" for n in names)
    pic = f"![{caption}]({shown})\n\n" if shown else ""
    return f"{pic}*{caption}* Files: {also}\n\n"


def _overview(res: Results, eps: list[EndpointResult]) -> str:
    reps = res.windows.groupby("treatment")["replicate"].nunique()
    rows = pd.DataFrame([{
        "treatment": t.name, "network": t.network, "structural": "on" if t.structural else "off",
        "recombination": "on" if t.recombination else "off",
        "replicates": int(reps.get(t.name, 0)),
        "schedule changes (ticks)": ", ".join(
            str(c.start) if c.start == c.end else f"{c.start}-{c.end}"
            for c in t.change_points) or "none",
    } for t in res.treatments])
    scale = "" if res.scale >= 1 else (f" **Reduced scale: {res.scale:g} of the full "
                                       f"experiment** (lengths, schedules, windows).")
    return (f"Experiment `{res.name}`: {res.ticks:,} ticks, windows of {res.window_ticks:,} "
            f"ticks, replicates configured: {res.replicates}, seed "
            f"{res.config.get('seed', 'n/a')}.{scale}\n\n" + table(rows))


def _endpoint_section(e: EndpointResult) -> str:
    out = [f"### Endpoint {e.endpoint.label} (window {e.endpoint.window}, ending at tick "
           f"{e.endpoint.tick:,})\n\n", table(e.summary)]
    if len(e.ranksums):
        out.append("\nWilcoxon rank-sum (z > 0: first treatment higher):\n\n")
        out.append(table(e.ranksums, ["a", "b", "n_a", "n_b", "z", "p"]))
    if e.kruskal is not None:
        k = e.kruskal
        out.append(f"\nKruskal-Wallis over {', '.join(k.groups)}: chi^2 = {_cell(k.h)}, "
                   f"df = {k.df}, p = {_cell(k.p)}\n")
    if e.model is not None:
        m = e.model
        out.append("\nTable II model, ln(performance) ~ (Network + Struct + Rec)^2 without "
                   "the three-way term:\n\n")
        out.append(table(m.coefficients))
        out.append(f"\nn = {m.n} ({m.n_zero_excluded} zero value(s) excluded), adj. R^2 = "
                   f"{m.adj_r2:.3f}, F = {m.f:.1f} on {m.df_model} and {m.df_resid} DF, "
                   f"p = {_cell(m.f_p)}, AIC = {m.aic:.2f} (with the three-way term: "
                   f"{m.aic_full:.2f}; "
                   f"{'lower' if m.aic_full < m.aic else 'higher'}).\n")
    return "".join(out) + "\n"


def _comparison(comparison: pd.DataFrame, notes: list[str]) -> str:
    if comparison.empty:
        return ("The treatments do not match the paper's experiments by name and "
                "factors, so there are no published numbers to compare with.\n\n"
                + "".join(f"- {n}\n" for n in notes) + ("\n" if notes else ""))
    counts = comparison["verdict"].value_counts()
    judged = comparison[comparison["verdict"].isin(JUDGED)]
    untested = int(counts.get("not tested", 0))
    ties = int(counts.get("no difference", 0))
    summary = (f"Of {len(judged) + untested} published results, {len(judged)} could be "
               f"checked: {counts.get('agrees', 0)} agree, {counts.get('partly', 0)} agree in "
               f"direction only (not significant here)"
               + (f", {ties} show no difference at all (a tie)" if ties else "")
               + f" and {counts.get('disagrees', 0)} disagree."
               + (f" {untested} could not be tested here (too few values)." if untested else ""))
    if "stable" in comparison:
        flips = comparison[comparison["stable"] == "flips"]
        summary += (f" {len(flips)} verdict(s) flip between adjacent windows (`stable`)."
                    if len(flips) else " No verdict flips between adjacent windows.")
    lines = [summary + "\n\n", table(comparison)]
    bad = comparison[comparison["verdict"] == "disagrees"]
    if len(bad):
        lines.append("\nWhere we do not agree with the paper:\n\n")
        lines += [f"- {r.claim} at {r.endpoint}: paper {r.paper}, ours {r.ours}.\n"
                  for r in bad.itertuples()]
    flips = comparison[comparison["stable"] == "flips"] if "stable" in comparison else []
    if len(flips):
        lines.append("\nVerdicts that flip between adjacent windows:\n\n")
        lines += [f"- {r.claim} at {r.endpoint}: {r.verdict}; {r.before or 'no window before'}"
                  f", {r.after or 'no window after'}.\n" for r in flips.itertuples()]
    if notes:
        lines.append("\nNotes:\n\n" + "".join(f"- {n}\n" for n in notes))
    return "".join(lines) + "\n"


def _selection(directory) -> str:
    """The preparation's choice of prepared populations (docs/spec.md §5.1), if any:
    this folder's own ``prepared/selection.json`` or its embedded preparation's."""
    import json
    from pathlib import Path

    for where, path in (("", Path(directory) / "prepared" / "selection.json"),
                        ("embedded ", Path(directory) / "preparation" / "prepared"
                         / "selection.json")):
        if not path.is_file():
            continue
        try:
            sel = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            return f"## Prepared populations\n\n`{path}` is unreadable.\n\n"
        lines = [f"## Prepared populations ({where}preparation)\n",
                 f"Rule `{sel.get('rule', 'best_last_window')}`"
                 + (f", judged by the mean of the last {sel['judged_windows']} windows"
                    if "judged_windows" in sel else "") + ". "
                 + (sel.get("note", "") or "") + "\n"]
        rows = [{"network": net, "treatment": sel[net]["treatment"],
                 "replicate": sel[net]["replicate"],
                 "figure": sel[net].get("figure", float("nan")),
                 "last window": sel[net].get("last_window_performance", float("nan"))}
                for net in ("P", "H") if net in sel]
        if rows:
            lines.append(table(pd.DataFrame(rows)))
        if len(rows) == 2 and all(r["figure"] == r["figure"] for r in rows):
            lo, hi = sorted(r["figure"] for r in rows)
            lines.append(f"The kept pair differs by {100 * (hi - lo) / hi:.1f}% of the larger "
                         f"figure ({'a matched pair' if sel.get('matched') else 'not matched'})."
                         "\n")
        cands = sel.get("candidates")
        if cands:
            df = pd.DataFrame(cands).sort_values(["network", "figure"], ascending=[True, False])
            lines.append("\nEvery candidate run:\n")
            lines.append(table(df, ["network", "treatment", "replicate", "figure",
                                    "last_window_performance"]))
        return "\n".join(lines) + "\n"
    return ""


def render(res: Results, eps: list[EndpointResult], comparison: pd.DataFrame,
           notes: list[str], files: dict[str, list[str]], extra: str = "") -> str:
    """report.md; ``extra`` (the gene-flow section, or "") goes before the methods."""
    parts = [f"# Report: {res.name}\n\n", _overview(res, eps), "\n"]
    parts.append("## Warnings\n\n")
    parts.append("".join(f"- {w}\n" for w in res.warnings) + "\n" if res.warnings
                 else "None.\n\n")
    parts.append("## Comparison with the paper\n\n" + _comparison(comparison, notes))
    parts.append(_selection(res.directory))
    parts.append("## Performance over time (Fig. 8, Fig. 12)\n\n")
    parts.append(_figure(files, "performance", "Mean performance per window with 95% "
                         "confidence band; dotted lines and shading: schedule changes; "
                         "dashed lines: perceptron (P) treatments.") + "Data: `curves.csv`.\n\n")
    parts.append("## Endpoints (Fig. 9, Fig. 11)\n\n")
    parts.append(_figure(files, "endpoints", "Endpoint performance: median, quartiles, "
                         "whiskers at minimum and maximum, every replicate as a dot, n "
                         "under each box."))
    parts += [_endpoint_section(e) for e in eps]
    parts.append(_figure(files, "model_qq", "Q-Q plot of the Table II model's residuals."))
    parts.append("Data: `endpoints.csv`, `endpoint_summary.csv`, `ranksum.csv`, "
                 "`kruskal.csv`, `model.csv`, `model_fit.csv`, `comparison.csv`.\n\n")
    parts.append("## Beyond the paper: genomes, recombination, migration\n\n")
    parts.append(_figure(files, "evolution", "Mean genome size, hidden neurons, share of "
                         "recombinant offspring and migrations per robot, per window.")
                 or "No evaluations.parquet: left out.\n\n")
    parts.append(extra)
    parts.append(METHODS.format(window=res.window_ticks))
    return "".join(parts)
