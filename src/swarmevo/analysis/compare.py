"""Our results beside the paper's (docs/spec.md §5, end; numbers in ``paper.py``).

A comparison is made when the experiment's treatments match the paper's by
name *and* factors (network, structural, recombination from the config):
the structural experiment (Fig. 9, Table II) and the incremental one (Fig. 11).
Only claims whose treatments are all present are checked, so a reduced
experiment such as ``quick`` is compared as far as it goes.

Verdict rule, for a test or a model term with a sign (z or estimate) and a p:

- the paper found a significant effect (p < 0.05): *agrees* if ours is
  significant with the same sign; *partly* if same sign but not significant;
  *disagrees* if the sign is opposite;
- the paper found none: *agrees* if ours is not significant either, else
  *disagrees*;
- a tie (our z or estimate exactly 0, no sign at all) where the paper found an
  effect: *no difference*, neither agreeing in direction nor opposite.

Verdict stability: every claim is also judged at the windows just before and
just after its endpoint (for 3M with windows of 100,000 ticks: 2.9M and 3.1M,
where the run has them); ``stable`` says *flips* when a neighbour's verdict
differs (:func:`stability`).

Endpoints are matched by ``tick / scale`` to the paper's tick (2M; 3M and 5M);
failing that, by their treatment set and then the latest endpoint, with a note.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from swarmevo.analysis import paper
from swarmevo.analysis.load import Endpoint, Results, format_ticks
from swarmevo.analysis.model import ModelFit
from swarmevo.analysis.stats import Kruskal

COLUMNS = ["experiment", "endpoint", "claim", "paper", "ours", "verdict"]
STABILITY_COLUMNS = ["before", "after", "stable"]
#: the verdicts that judge a claim (the others: "not tested", "n/a")
JUDGED = ("agrees", "partly", "no difference", "disagrees")


@dataclass
class EndpointResult:
    """Everything computed at one endpoint."""

    endpoint: Endpoint
    order: list[str]
    values: pd.DataFrame
    summary: pd.DataFrame
    ranksums: pd.DataFrame
    kruskal: Kruskal | None
    model: ModelFit | None


def matched(res: Results, published: dict[str, tuple[str, bool, bool]],
            notes: list[str]) -> list[str]:
    """Our treatments that are the paper's by name and factors (note name-only matches)."""
    out = []
    for t in res.treatments:
        if t.name in published:
            if t.factors == published[t.name]:
                out.append(t.name)
            else:
                notes.append(f"treatment {t.name} has a name from the paper but factors "
                             f"{t.factors}, not {published[t.name]}; not compared")
    return out


def verdict(paper_sign: float, paper_p: float, sign: float, p: float) -> str:
    if not np.isfinite(p) or not np.isfinite(sign):
        return "not tested"
    ours_sig = p < paper.ALPHA
    if paper_p < paper.ALPHA:
        if sign == 0:
            return "no difference"
        if np.sign(sign) != np.sign(paper_sign):
            return "disagrees"
        return "agrees" if ours_sig else "partly"
    return "disagrees" if ours_sig else "agrees"


def lookup(ranksums: pd.DataFrame, a: str, b: str) -> tuple[float, float]:
    """(z, p) for a against b, whichever order the table holds them in."""
    r = ranksums[(ranksums["a"] == a) & (ranksums["b"] == b)]
    if len(r):
        return float(r["z"].iloc[0]), float(r["p"].iloc[0])
    r = ranksums[(ranksums["a"] == b) & (ranksums["b"] == a)]
    if len(r):
        return -float(r["z"].iloc[0]), float(r["p"].iloc[0])
    return float("nan"), float("nan")


def _ours(e: EndpointResult, a: str, b: str, z: float, p: float) -> str:
    """Our z and p; where no test was possible, at least the medians."""
    if np.isfinite(z):
        return f"z = {z:+.2f}, {_fmt_p(p)}"
    med = e.summary.set_index("treatment")["median"]
    return f"not tested (medians {med.get(a, np.nan):g} vs {med.get(b, np.nan):g})"


def _fmt_p(p: float, bound: bool = False) -> str:
    if not np.isfinite(p):
        return "p = n/a"
    if bound:
        return f"p < {p:g}"
    return "p < 0.0001" if p < 0.0001 else f"p = {p:.3g}"


def _pick(res: Results, eps: list[EndpointResult], paper_tick: int, names: list[str],
          notes: list[str]) -> EndpointResult | None:
    having = [e for e in eps if set(names) <= set(e.order)]
    if not having:
        return None
    tol = res.window_ticks
    for e in having:
        if abs(e.endpoint.tick / res.scale - paper_tick) <= tol / res.scale:
            return e
    exact = [e for e in having if set(e.order) == set(names)]
    e = (exact or having)[-1]
    notes.append(f"no endpoint at the paper's {format_ticks(paper_tick)} ticks or its scaled "
                 f"equivalent (this experiment differs in length); compared at "
                 f"{e.endpoint.label}")
    return e


def _rank_sum_claims(exp: str, e: EndpointResult, published, rows: list[dict]) -> None:
    for pub in published:
        if pub.a not in e.order or pub.b not in e.order:
            continue
        z, p = lookup(e.ranksums, pub.a, pub.b)
        rows.append({"experiment": exp, "endpoint": e.endpoint.label,
                     "claim": f"rank-sum {pub.a} vs {pub.b} ({pub.source})",
                     "paper": f"z = {pub.z:+.1f}, {_fmt_p(pub.p, pub.p_is_bound)}",
                     "ours": _ours(e, pub.a, pub.b, z, p),
                     "verdict": verdict(pub.z, pub.p, z, p)})


def _structural(res: Results, eps: list[EndpointResult], notes: list[str]) -> list[dict]:
    names = matched(res, paper.STRUCTURAL_TREATMENTS, notes)
    if len(names) < 2:
        return []
    e = _pick(res, eps, paper.STRUCTURAL_ENDPOINT_TICK, names, notes)
    if e is None:
        return []
    exp, rows = "structural", []
    for h, p in paper.STRUCTURAL_H_OVER_P:
        if h in names and p in names:
            z, pv = lookup(e.ranksums, h, p)
            rows.append({"experiment": exp, "endpoint": e.endpoint.label,
                         "claim": f"{h} above {p} (Fig. 9)", "paper": "H above P",
                         "ours": _ours(e, h, p, z, pv),
                         "verdict": verdict(1.0, 0.0, z, pv)})
    med = e.summary.dropna(subset=["median"]).sort_values("median", ascending=False)
    if paper.STRUCTURAL_BEST in names and len(med) >= 2:
        order = " > ".join(med["treatment"])
        best = med["treatment"].iloc[0]
        rows.append({"experiment": exp, "endpoint": e.endpoint.label,
                     "claim": "best treatment by median (Fig. 9)",
                     "paper": paper.STRUCTURAL_BEST, "ours": f"{best} (order: {order})",
                     "verdict": "agrees" if best == paper.STRUCTURAL_BEST else "disagrees"})
    _rank_sum_claims(exp, e, paper.STRUCTURAL_RANKSUMS, rows)
    if e.model is not None and len(names) == 8:
        coef = e.model.coefficients.set_index("term")
        for pub in paper.TABLE_II:
            est, pv = coef.loc[pub.term, "estimate"], coef.loc[pub.term, "p"]
            rows.append({"experiment": exp, "endpoint": e.endpoint.label,
                         "claim": f"Table II {pub.term}",
                         "paper": f"{pub.estimate:+.3f}, {_fmt_p(pub.p, pub.p_is_bound)}",
                         "ours": f"{est:+.3f}, {_fmt_p(pv)}",
                         "verdict": verdict(pub.estimate, pub.p, est, pv)})
        fit = paper.TABLE_II_FIT
        rows.append({"experiment": exp, "endpoint": e.endpoint.label,
                     "claim": "Table II adj. R^2 (informative only)",
                     "paper": f"{fit['adj_r2']:.3f}", "ours": f"{e.model.adj_r2:.3f}",
                     "verdict": "n/a"})
    return rows


def _incremental(res: Results, eps: list[EndpointResult], notes: list[str]) -> list[dict]:
    names = matched(res, paper.INCREMENTAL_TREATMENTS, notes)
    if len(names) < 2:
        return []
    exp, rows = "incremental", []
    early_names = [n for n in ("A", "B", "C") if n in names]
    early = _pick(res, eps, paper.INCREMENTAL_EARLY_TICK, early_names, notes)
    if early is not None:
        _rank_sum_claims(exp, early, paper.INCREMENTAL_EARLY_RANKSUMS, rows)
    late = _pick(res, eps, paper.INCREMENTAL_LATE_TICK, names, notes)
    if late is not None and late.kruskal is not None and set("ABCD") <= set(late.order):
        kw, pub = late.kruskal, paper.INCREMENTAL_LATE_KRUSKAL
        rows.append({"experiment": exp, "endpoint": late.endpoint.label,
                     "claim": f"Kruskal-Wallis A-D ({pub['source']})",
                     "paper": f"chi^2 = {pub['chi2']}, p = {pub['p']}",
                     "ours": f"chi^2 = {kw.h:.2f}, {_fmt_p(kw.p)}",
                     "verdict": verdict(0.0, pub["p"], 0.0, kw.p)})
    return rows


def compare(res: Results, eps: list[EndpointResult]) -> tuple[pd.DataFrame, list[str]]:
    """Claims table and notes (scale, replicates, endpoint matching)."""
    notes: list[str] = []
    rows = _structural(res, eps, notes) + _incremental(res, eps, notes)
    if rows:
        if res.scale < 1:
            notes.append(f"reduced scale (scale = {res.scale:g}): run length, schedule times "
                         f"and windows are {res.scale:g} of the paper's, so evolution had "
                         f"less time; expect smaller differences than published")
        ns = [int(e.summary["n"].max()) for e in eps if len(e.summary)]
        if ns and max(ns) < 50:
            notes.append(f"at most {max(ns)} replicates per treatment (the paper: 50); "
                         f"tests have less power, so 'partly' (same sign, not "
                         f"significant) is expected more often")
    return pd.DataFrame(rows, columns=COLUMNS), notes


def neighbour(res: Results, ep: Endpoint, step: int) -> Endpoint | None:
    """The endpoint ``step`` windows after ``ep`` (before, for a negative step), or
    None where the run has no such window."""
    window, tick = ep.window + step, ep.tick + step * res.window_ticks
    if window < 0 or tick > res.ticks or tick <= 0:
        return None
    return Endpoint(tick=tick, window=window, treatments=ep.treatments)


def stability(comparison: pd.DataFrame, shifted: dict[int, tuple[pd.DataFrame, dict[str, str]]]
              ) -> pd.DataFrame:
    """The claims table with each claim's verdict at the neighbouring windows.

    ``shifted[step] = (claims, labels)``: the claims computed at the endpoints
    moved by ``step`` windows, and for each original endpoint label its moved
    label. A claim is matched by (experiment, claim) and only at its own moved
    endpoint; ``before``/``after`` read ``verdict at label`` (empty where the run
    has no such window); ``stable`` is *flips* when either differs from the
    claim's verdict, *yes* when both (or the one there is) agree, else *n/a*.
    """
    out = comparison.copy()
    for step, column in ((-1, "before"), (1, "after")):
        claims, labels = shifted.get(step, (pd.DataFrame(columns=COLUMNS), {}))
        index = {(r.experiment, r.claim, r.endpoint): r.verdict for r in claims.itertuples()}
        cells = []
        for r in comparison.itertuples():
            moved = labels.get(r.endpoint)
            v = index.get((r.experiment, r.claim, moved)) if moved else None
            cells.append("" if v is None else f"{v} at {moved}")
        out[column] = cells

    def flag(row) -> str:
        if row["verdict"] not in JUDGED:
            return "n/a"
        seen = [c.split(" at ")[0] for c in (row["before"], row["after"]) if c]
        if not seen:
            return "n/a"
        return "flips" if any(v != row["verdict"] for v in seen) else "yes"

    out["stable"] = [flag(row) for _, row in out.iterrows()] if len(out) else []
    return out
