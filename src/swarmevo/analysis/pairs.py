"""Several prepared populations (docs/spec.md §5.1, §7): each contrast per prepared pair,
a mixed model with the prepared population as a random effect, a forest plot.

When the preparation selected ``pairs = K`` matched (P, H) pairs, replicate r
of a treatment started from pair ``r mod K``, so every ranking of the paper's
model is conditional on one prepared population unless the pairs are looked
at apart. Written only when K > 1:

- ``pair_contrasts.csv``: per endpoint, contrast (a, b) and prepared pair (and
  ``all``), the mean of ln(performance) of a minus that of b with its 95%
  confidence interval (Welch), and the Wilcoxon rank-sum z and p (as
  ``stats.rank_sum``); zeros are left out of the log means, as in Table II;
- ``mixed_model.csv``: ``statsmodels`` MixedLM of ln(performance) with the
  prepared pair as the random intercept: for the 2 x 2 x 2 factorial the
  fixed part of Table II, else one coefficient per treatment against the
  endpoint's first (treatment contrasts); the last row is the variance of the
  pair intercepts;
- ``forest`` (figure): each contrast per prepared pair and pooled, with its
  confidence interval.

The contrasts are the paper's rank-sum claims whose treatments are present
(H-Rec-Struct against H-Struct, H-Rec and H), else the endpoint's first
treatment against each other one.
"""

from __future__ import annotations

import json
import math
import warnings as pywarnings
from pathlib import Path

import numpy as np
import pandas as pd

from swarmevo.analysis import paper
from swarmevo.analysis.load import Results
from swarmevo.analysis.model import FORMULA, factorial_cells
from swarmevo.analysis.stats import rank_sum

CONTRAST_COLUMNS = ["endpoint", "endpoint_tick", "a", "b", "pair", "n_a", "n_b", "diff", "lo",
                    "hi", "z", "p"]
MIXED_COLUMNS = ["endpoint", "endpoint_tick", "term", "estimate", "se", "z", "p"]


def prepared_pairs(res: Results) -> int:
    """K of the preparation the runs started from: the embedded preparation's
    ``pairs``, else the ``selection.json`` of the embedded or the configured
    prepared folder; 1 when none says more."""
    prep = res.config.get("preparation")
    if isinstance(prep, dict) and isinstance(prep.get("pairs"), int):
        return max(1, prep["pairs"])
    if not any(str(t).startswith("prepared:") for t in _populations(res)):
        return 1
    places = [res.directory / "preparation" / "prepared" / "selection.json"]
    if isinstance(res.config.get("prepared_dir"), str):
        places.append(Path(res.config["prepared_dir"]) / "prepared" / "selection.json")
    for path in places:
        try:
            k = json.loads(path.read_text("utf-8")).get("pairs", 1)
        except (OSError, ValueError, AttributeError):
            continue
        return k if isinstance(k, int) and k >= 1 else 1
    return 1


def _populations(res: Results) -> list[str]:
    return [t.get("population", "random") for t in res.config.get("treatments", [])
            if isinstance(t, dict)]


def contrasts(order: list[str]) -> list[tuple[str, str]]:
    """The contrasts of one endpoint (see the module docstring)."""
    published = [(c.a, c.b) for c in paper.STRUCTURAL_RANKSUMS if c.a in order and c.b in order]
    return published or [(order[0], b) for b in order[1:]]


def _log_diff(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Mean ln x minus mean ln y (positive values only) and its 95% Welch interval."""
    from scipy import stats

    lx, ly = np.log(x[x > 0]), np.log(y[y > 0])
    if len(lx) < 2 or len(ly) < 2:
        return math.nan, math.nan, math.nan
    d = float(lx.mean() - ly.mean())
    vx, vy = lx.var(ddof=1) / len(lx), ly.var(ddof=1) / len(ly)
    se = math.sqrt(vx + vy)
    if se == 0:
        return d, d, d
    df = (vx + vy) ** 2 / (vx ** 2 / (len(lx) - 1) + vy ** 2 / (len(ly) - 1))
    q = float(stats.t.ppf(0.975, df))
    return d, d - q * se, d + q * se


def pair_contrasts(values: pd.DataFrame, order: list[str], k: int, label: str = "",
                   tick: int = 0) -> pd.DataFrame:
    """Each contrast per prepared pair (replicate mod ``k``) and pooled (``pair = "all"``)."""
    rows = []
    pair = values["replicate"].to_numpy() % k
    for a, b in contrasts(order):
        for g in [*range(k), "all"]:
            sel = np.ones(len(values), bool) if g == "all" else pair == g
            v = values[sel]
            x = v.loc[v["treatment"] == a, "performance"].to_numpy(float)
            y = v.loc[v["treatment"] == b, "performance"].to_numpy(float)
            d, lo, hi = _log_diff(x, y)
            rs = rank_sum(x, y, a, b)
            rows.append({"endpoint": label, "endpoint_tick": tick, "a": a, "b": b,
                         "pair": str(g), "n_a": len(x), "n_b": len(y), "diff": d, "lo": lo,
                         "hi": hi, "z": rs.z, "p": rs.p})
    return pd.DataFrame(rows, columns=CONTRAST_COLUMNS)


def mixed_model(values: pd.DataFrame, order: list[str], k: int, treatments,
                warnings: list[str], label: str = "", tick: int = 0) -> pd.DataFrame:
    """The MixedLM of ln(performance) with the prepared pair as random intercept."""
    import statsmodels.formula.api as smf

    df = values[values["treatment"].isin(order) & (values["performance"] > 0)].copy()
    df["logp"] = np.log(df["performance"].to_numpy(float))
    df["pair"] = df["replicate"].to_numpy() % k
    cells = factorial_cells(treatments, order)
    if cells is not None:
        codes = np.array([cells[t] for t in df["treatment"]], float).reshape(-1, 3)
        df["Network"], df["Struct"], df["Rec"] = codes[:, 0], codes[:, 1], codes[:, 2]
        formula = FORMULA
    else:
        ref = order[0]
        formula = f"logp ~ C(treatment, Treatment(reference={ref!r}))"
    if df["pair"].nunique() < 2 or len(df) <= len(order) + 2:
        warnings.append(f"endpoint {label}: too few values or prepared pairs for the mixed "
                        "model; not fitted")
        return pd.DataFrame(columns=MIXED_COLUMNS)
    try:
        with pywarnings.catch_warnings(record=True) as caught:
            pywarnings.simplefilter("always")
            fit = smf.mixedlm(formula, df, groups=df["pair"]).fit(reml=True)
    except (ValueError, np.linalg.LinAlgError) as err:
        warnings.append(f"endpoint {label}: mixed model not fitted ({err})")
        return pd.DataFrame(columns=MIXED_COLUMNS)
    if any("converge" in str(w.message).lower() or "boundary" in str(w.message).lower()
           for w in caught):
        warnings.append(f"endpoint {label}: the mixed model's fit is at a boundary or did "
                        "not converge (the pairs' variance may be 0)")
    rows = []
    for term in fit.fe_params.index:
        name = term.replace(f"C(treatment, Treatment(reference={order[0]!r}))[T.", "")
        name = name.rstrip("]") if name != term else term
        rows.append({"endpoint": label, "endpoint_tick": tick, "term": name,
                     "estimate": float(fit.fe_params[term]), "se": float(fit.bse_fe[term]),
                     "z": float(fit.tvalues[term]), "p": float(fit.pvalues[term])})
    rows.append({"endpoint": label, "endpoint_tick": tick, "term": "pair variance",
                 "estimate": float(fit.cov_re.iloc[0, 0]), "se": math.nan, "z": math.nan,
                 "p": math.nan})
    return pd.DataFrame(rows, columns=MIXED_COLUMNS)


def plot_forest(table: pd.DataFrame, stem: Path, formats: tuple[str, ...]) -> list[Path]:
    """Each contrast per prepared pair and pooled: difference of mean ln performance
    with its 95% interval (one panel per endpoint, the last endpoint's at most four)."""
    from matplotlib.figure import Figure

    from swarmevo.analysis.figures import OKABE_ITO, _save

    labels = list(dict.fromkeys(table["endpoint"]))[-4:]
    fig = Figure(figsize=(4.2 * len(labels), 0.32 * table.groupby("endpoint").size().max() + 1.2),
                 layout="constrained")
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    for ax, label in zip(axes, labels, strict=True):
        t = table[table["endpoint"] == label].reset_index(drop=True)
        y = np.arange(len(t))[::-1]
        for (_, row), yy in zip(t.iterrows(), y, strict=True):
            pooled = row["pair"] == "all"
            colour = OKABE_ITO[3] if pooled else OKABE_ITO[4]
            ax.plot([row["lo"], row["hi"]], [yy, yy], color=colour, linewidth=1.2)
            ax.plot(row["diff"], yy, "D" if pooled else "o", color=colour,
                    markersize=5 if pooled else 4)
        ax.axvline(0.0, color="#777777", linewidth=0.8, linestyle=":")
        ax.set_yticks(y, [f"{r.a} vs {r.b}, " + ("pooled" if r.pair == "all" else
                                                   f"pair {r.pair}") for r in t.itertuples()],
                      fontsize=7)
        ax.set_xlabel("difference of mean ln(performance), 95% CI")
        ax.set_title(f"endpoint {label}: each contrast per prepared population", fontsize=9)
    return _save(fig, stem, formats)


def pairs_section(res: Results, eps, out: Path, formats: tuple[str, ...]
                  ) -> tuple[str, dict[str, list[Path]]]:
    """The report's section on several prepared populations, its CSVs and figure
    (both CSVs are written with their header only when K = 1)."""
    from swarmevo.analysis.markdown import table

    k = prepared_pairs(res)
    frames, models = [], []
    if k > 1:
        for e in eps:
            label, tick = e.endpoint.label, e.endpoint.tick
            frames.append(pair_contrasts(e.values, e.order, k, label, tick))
            models.append(mixed_model(e.values, e.order, k, res.treatments, res.warnings,
                                      label, tick))
    con = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=CONTRAST_COLUMNS)
    mix = pd.concat([m for m in models if len(m)], ignore_index=True) if any(
        len(m) for m in models) else pd.DataFrame(columns=MIXED_COLUMNS)
    con.to_csv(out / "pair_contrasts.csv", index=False)
    mix.to_csv(out / "mixed_model.csv", index=False)
    if k == 1 or con.empty:
        return "", {}
    files = {"forest": plot_forest(con, out / "forest", formats)}
    shown = next((p.name for p in files["forest"] if p.suffix == ".png"), None)
    last = eps[-1].endpoint.label
    lines = [f"## Several prepared populations ({k} pairs)\n\n",
             f"Replicate r started from prepared pair r mod {k} (docs/spec.md §5.1). "
             "Each contrast per pair (difference of mean ln performance, 95% Welch "
             "interval; rank-sum z):\n\n",
             table(con[con["endpoint"] == last], ["a", "b", "pair", "n_a", "n_b", "diff", "lo",
                                                  "hi", "z", "p"])]
    if shown:
        lines.append(f"\n![forest plot]({shown})\n\n*Each contrast per prepared population "
                     "and pooled.* Data: `pair_contrasts.csv`.\n\n")
    m = mix[mix["endpoint"] == last]
    if len(m):
        lines.append("Mixed model (statsmodels MixedLM, REML) of ln(performance), the "
                     "prepared pair as random intercept, beside the paper's model:\n\n")
        lines.append(table(m, ["term", "estimate", "se", "z", "p"]))
        lines.append("\nData: `mixed_model.csv`.\n\n")
    return "".join(lines), files


__all__ = ["contrasts", "mixed_model", "pair_contrasts", "pairs_section", "plot_forest",
           "prepared_pairs"]
