"""Table II: the linear model of log endpoint performance (docs/spec.md §5; paper IV-B).

The paper (fitted in R 2.13) models log performance on the three factors with
all two-way interactions, the three-way interaction removed because that
lowered the AIC, and excludes the endpoint values of 0 (log undefined; two
in the paper). Ours:

- ``statsmodels.formula.api.ols`` on ``log(performance) ~ Network + Struct +
  Rec + Network:Struct + Network:Rec + Struct:Rec``, ordinary least squares,
  natural log;
- factor coding 0/1 as R's default treatment contrasts: Network H = 1 (P = 0),
  Struct on = 1, Rec on = 1, so the intercept is the log performance of P;
- zeros (and any negative values) excluded and counted;
- AIC in R's convention for ``lm``: ``-2 logLik + 2 (p + 1)``, counting the
  residual variance as a parameter; statsmodels' ``aic`` leaves it out, so
  ours is ``fit.aic + 2``. The full factorial (with the three-way term) is
  fitted too and its AIC reported, to show the paper's model choice.

Whether to fit is decided from the config: the treatments must be the 2 x 2 x
2 factorial of network {P, H} x structural x recombination, one treatment per
cell (``factorial_cells``), whatever they are called.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf

from swarmevo.analysis.load import Treatment

TERMS = ("Intercept", "Network", "Struct", "Rec", "Network:Struct", "Network:Rec", "Struct:Rec")
FORMULA = "logp ~ Network + Struct + Rec + Network:Struct + Network:Rec + Struct:Rec"
FULL_FORMULA = "logp ~ Network * Struct * Rec"


@dataclass
class ModelFit:
    """The fitted Table II model."""

    coefficients: pd.DataFrame  # term, estimate, se, t, p
    n: int
    n_zero_excluded: int
    df_model: int
    df_resid: int
    r2: float
    adj_r2: float
    f: float
    f_p: float
    aic: float
    aic_full: float
    residuals: np.ndarray

    def fit_table(self) -> pd.DataFrame:
        keys = ("n", "n_zero_excluded", "df_model", "df_resid", "r2", "adj_r2", "f", "f_p",
                "aic", "aic_full")
        return pd.DataFrame([{k: getattr(self, k) for k in keys}])


def factorial_cells(treatments: list[Treatment], names: list[str] | None = None
                    ) -> dict[str, tuple[int, int, int]] | None:
    """Map treatment name -> (Network, Struct, Rec) 0/1 codes, or None if not a 2x2x2.

    ``names`` restricts the check to the treatments of one endpoint.
    """
    chosen = [t for t in treatments if names is None or t.name in names]
    if len(chosen) != 8 or any(t.network not in ("P", "H") for t in chosen):
        return None
    cells = {t.name: (int(t.network == "H"), int(t.structural), int(t.recombination))
             for t in chosen}
    if set(cells.values()) != set(product((0, 1), repeat=3)):
        return None
    return cells


def _r_aic(fit) -> float:
    return float(fit.aic + 2.0)


def fit_table_ii(values: pd.DataFrame, cells: dict[str, tuple[int, int, int]],
                 warnings: list[str], label: str = "") -> ModelFit | None:
    """Fit the model to endpoint rows (treatment, performance); None if it cannot be fitted."""
    df = values[values["treatment"].isin(cells)].copy()
    codes = np.array([cells[t] for t in df["treatment"]], dtype=float).reshape(-1, 3)
    df["Network"], df["Struct"], df["Rec"] = codes[:, 0], codes[:, 1], codes[:, 2]
    positive = df["performance"] > 0
    n_zero = int((~positive).sum())
    if n_zero:
        warnings.append(f"endpoint {label}: {n_zero} value(s) of 0 excluded from the "
                        f"log model (the paper excluded 2)")
    df = df[positive]
    df["logp"] = np.log(df["performance"].to_numpy(float))
    missing = [n for n in cells if not (df["treatment"] == n).any()]
    if missing:
        warnings.append(f"endpoint {label}: no positive values for {missing}; "
                        f"Table II model not fitted")
        return None
    if len(df) <= len(TERMS):
        warnings.append(f"endpoint {label}: {len(df)} values for {len(TERMS)} coefficients; "
                        f"Table II model not fitted (needs more replicates)")
        return None
    fit = smf.ols(FORMULA, data=df).fit()
    full = smf.ols(FULL_FORMULA, data=df).fit()
    coef = pd.DataFrame({
        "term": list(TERMS),
        "estimate": [fit.params[t] for t in TERMS],
        "se": [fit.bse[t] for t in TERMS],
        "t": [fit.tvalues[t] for t in TERMS],
        "p": [fit.pvalues[t] for t in TERMS],
    })
    if fit.df_resid < 10:
        warnings.append(f"endpoint {label}: Table II model has only {int(fit.df_resid)} "
                        f"residual degrees of freedom; estimates are rough")
    return ModelFit(
        coefficients=coef, n=int(fit.nobs), n_zero_excluded=n_zero,
        df_model=int(fit.df_model), df_resid=int(fit.df_resid), r2=float(fit.rsquared),
        adj_r2=float(fit.rsquared_adj), f=float(fit.fvalue), f_p=float(fit.f_pvalue),
        aic=_r_aic(fit), aic_full=_r_aic(full), residuals=np.asarray(fit.resid),
    )
