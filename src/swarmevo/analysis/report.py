"""``make_report``: everything ``swarmevo report DIR`` writes (docs/spec.md §5).

Writes into ``DIR/report/`` (or ``out_dir``):

- ``report.md``: the summary, figures, statistics, the comparison with the
  paper and every warning;
- figures, one file per requested format: ``performance`` (Fig. 8/12),
  ``endpoints`` (Fig. 9/11), ``evolution`` (beyond the paper; needs
  ``evaluations.parquet``), ``model_qq`` (when Table II is fitted), and with
  the gene-flow tables (``lineage.parquet``, ``migrations.parquet``; older
  folders have none and get no such section) ``gene_spread``,
  ``foreign_share`` and ``genealogy`` (``swarmevo.analysis.geneflow``);
- CSV: ``curves.csv``, ``endpoints.csv`` (every endpoint value),
  ``endpoint_summary.csv``, ``ranksum.csv``, ``kruskal.csv``, ``model.csv``
  and ``model_fit.csv`` (Table II), ``comparison.csv``, ``evolution.csv``;
  with the gene-flow tables also ``gene_spread.csv``, ``foreign_share.csv``
  and ``genealogy.csv``.
  When a treatment's schedule has changes: ``recovery.csv`` (per run and
  change: level, drop, recovery time; docs/spec.md §5.5),
  ``recovery_summary.csv`` and ``recovery_tests.csv``, and the section
  "Coping with the changes" (``swarmevo.analysis.recovery``).
  When treatments of one schedule run different algorithms (docs/spec.md §3.8):
  ``algorithms.csv``, ``algorithm_tests.csv`` and the section "Algorithms side
  by side" (``swarmevo.analysis.algorithms``).
  Tables that do not apply are written with their header only, so scripts
  can rely on the file set.

Warnings (collected while loading and analysing) are listed in report.md and
also issued as ``AnalysisWarning``; the report is made whatever the gaps, as
long as there is a config and at least one full window.
"""

from __future__ import annotations

import dataclasses
import warnings as pywarnings
from pathlib import Path

import pandas as pd

from swarmevo.analysis import figures, markdown
from swarmevo.analysis.algorithms import algorithm_section
from swarmevo.analysis.compare import EndpointResult, compare, neighbour, stability
from swarmevo.analysis.curves import evolution_curves, performance_curves
from swarmevo.analysis.geneflow import gene_flow_section
from swarmevo.analysis.load import AnalysisWarning, Results, endpoint_values, load_results
from swarmevo.analysis.model import factorial_cells, fit_table_ii
from swarmevo.analysis.pairs import pairs_section
from swarmevo.analysis.recovery import recovery_section
from swarmevo.analysis.stats import RankSum, endpoint_kruskal, pairwise_rank_sums, summarise
from swarmevo.errors import UsageError

FORMATS = ("png", "svg", "pdf")


def analyse_endpoints(res: Results, endpoints=None, warnings: list[str] | None = None
                      ) -> list[EndpointResult]:
    """Values, summary, rank-sums, Kruskal-Wallis and (for the factorial) Table II, at
    ``endpoints`` (default the configured ones), warnings into ``warnings`` (default
    the results' own)."""
    out = []
    if warnings is not None:  # a side analysis: its warnings apart
        res = dataclasses.replace(res, warnings=warnings)
    for ep in res.endpoints if endpoints is None else endpoints:
        values = endpoint_values(res, ep)
        order = list(ep.treatments)
        label = ep.label
        for name in order:
            if not (values["treatment"] == name).any():
                res.warnings.append(f"endpoint {label}: no values for {name}")
        cells = factorial_cells(res.treatments, order)
        model = fit_table_ii(values, cells, res.warnings, label) if cells else None
        out.append(EndpointResult(
            endpoint=ep, order=order, values=values, summary=summarise(values, order),
            ranksums=pairwise_rank_sums(values, order, res.warnings, label),
            kruskal=endpoint_kruskal(values, order, res.warnings, label), model=model))
    return out


def _shifted_claims(res: Results, eps: list[EndpointResult]) -> dict:
    """The claims at the endpoints moved one window back and forth (compare.stability)."""
    shifted = {}
    for step in (-1, 1):
        moved = {e.endpoint.label: neighbour(res, e.endpoint, step) for e in eps}
        moved = {k: v for k, v in moved.items() if v is not None}
        if not moved:
            continue
        side = analyse_endpoints(res, list(moved.values()), warnings=[])
        claims, _ = compare(res, side)
        shifted[step] = (claims, {k: v.label for k, v in moved.items()})
    return shifted


def _tables(eps: list[EndpointResult]) -> dict[str, pd.DataFrame]:
    def stack(frames: list[pd.DataFrame], columns: list[str]) -> pd.DataFrame:
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame(columns=["endpoint", "endpoint_tick", *columns])
        return pd.concat(frames, ignore_index=True)

    def tag(df: pd.DataFrame, e: EndpointResult) -> pd.DataFrame:
        df = df.copy()
        df.insert(0, "endpoint_tick", e.endpoint.tick)
        df.insert(0, "endpoint", e.endpoint.label)
        return df

    kw_cols = ["groups", "ns", "h", "df", "p"]
    kws = [tag(pd.DataFrame([{"groups": " ".join(e.kruskal.groups),
                              "ns": " ".join(map(str, e.kruskal.ns)), "h": e.kruskal.h,
                              "df": e.kruskal.df, "p": e.kruskal.p}]), e)
           for e in eps if e.kruskal is not None]
    return {
        "endpoints": stack([tag(e.values, e) for e in eps], ["treatment", "replicate",
                                                               "performance"]),
        "endpoint_summary": stack([tag(e.summary, e) for e in eps], list(summarise(
            pd.DataFrame(columns=["treatment", "performance"]), []).columns)),
        "ranksum": stack([tag(e.ranksums, e) for e in eps], list(RankSum.__dataclass_fields__)),
        "kruskal": stack(kws, kw_cols),
        "model": stack([tag(e.model.coefficients, e) for e in eps if e.model],
                       ["term", "estimate", "se", "t", "p"]),
        "model_fit": stack([tag(e.model.fit_table(), e) for e in eps if e.model],
                           ["n", "n_zero_excluded", "df_model", "df_resid", "r2", "adj_r2",
                            "f", "f_p", "aic", "aic_full"]),
    }


def make_report(results_dir: str | Path, formats: tuple[str, ...] | list[str] = ("png", "svg"),
                out_dir: str | Path | None = None) -> Path:
    """Analyse a results directory and write the report; returns the report folder."""
    formats = tuple(dict.fromkeys(f.lower().lstrip(".") for f in formats))
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise UsageError(f"unknown figure format(s) {bad or formats}; choose from {FORMATS}")
    res = load_results(results_dir)
    out = Path(out_dir) if out_dir is not None else Path(results_dir) / "report"
    out.mkdir(parents=True, exist_ok=True)

    factorial = factorial_cells(res.treatments) is not None
    style = figures.styles(res.treatments, factorial)
    curves = performance_curves(res)
    curves.to_csv(out / "curves.csv", index=False)
    files = {"performance": figures.plot_performance(res, curves, style, out / "performance",
                                                     formats)}

    eps = analyse_endpoints(res)
    for name, table in _tables(eps).items():
        table.to_csv(out / f"{name}.csv", index=False)
    if eps:
        files["endpoints"] = figures.plot_endpoints(
            res, [(e.endpoint.label, e.order, e.values) for e in eps], style,
            out / "endpoints", formats)
    fitted = [e for e in eps if e.model is not None]
    if fitted:
        files["model_qq"] = figures.plot_residuals(fitted[-1].model.residuals,
                                                   out / "model_qq", formats)

    evo = evolution_curves(res)
    evo.to_csv(out / "evolution.csv", index=False)
    if len(evo):
        files["evolution"] = figures.plot_evolution(res, evo, style, out / "evolution",
                                                    formats)

    comparison, notes = compare(res, eps)
    comparison = stability(comparison, _shifted_claims(res, eps))
    comparison.to_csv(out / "comparison.csv", index=False)
    several, pair_files = pairs_section(res, eps, out, formats)
    files.update(pair_files)

    flow, flow_files = gene_flow_section(res, style, out, formats)
    files.update(flow_files)
    coping = recovery_section(res, out)
    side_by_side = algorithm_section(res, out)

    res.warnings[:] = list(dict.fromkeys(res.warnings))
    text = markdown.render(res, eps, comparison, notes, {k: [p.name for p in v]
                                                          for k, v in files.items()},
                           extra=several + side_by_side + coping + flow)
    (out / "report.md").write_text(text, encoding="utf-8")
    for w in res.warnings:
        pywarnings.warn(w, AnalysisWarning, stacklevel=2)
    return out


__all__ = ["make_report", "analyse_endpoints"]
