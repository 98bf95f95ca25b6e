"""Non-parametric tests of endpoint performance (docs/spec.md §5; paper Fig. 9, Fig. 11).

Variants, chosen to match what the paper reports (JMP 9, "Wilcoxon / Kruskal-
Wallis Tests", paper III "For statistical analysis we use JMP"):

- Wilcoxon rank-sum, two independent samples (not the paired signed-rank
  test): the normal approximation with the tie-corrected variance and a
  continuity correction of 0.5 towards zero, two-sided p. This is JMP's
  "2-Sample Test, Normal Approximation" and what
  ``scipy.stats.mannwhitneyu(method="asymptotic", use_continuity=True)``
  computes (U and the rank sum differ by a constant, so z and p are the same).
  scipy returns U and p only, so |z| is recovered as ``norm.isf(p / 2)`` and
  its sign is that of ``U_a - n_a n_b / 2``: positive when sample ``a`` ranks
  higher (the paper's convention, see ``paper.py``). For comparison the CSV
  also carries ``scipy.stats.ranksums`` (no tie and no continuity correction).
- Kruskal-Wallis: ``scipy.stats.kruskal``, H with the tie correction, p from
  chi^2 with k - 1 degrees of freedom (as JMP's "1-way Test, ChiSquare
  Approximation").

Groups with fewer than 2 values are not tested (NaN, with a warning); groups
below 5 values are tested with a warning that the normal approximation is
rough there.
"""

from __future__ import annotations

import warnings as pywarnings
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pandas as pd
from scipy import stats

MIN_N = 2
ROUGH_N = 5


@dataclass(frozen=True)
class RankSum:
    """Rank-sum test of ``a`` against ``b``; z > 0 when ``a`` ranks higher."""

    a: str
    b: str
    n_a: int
    n_b: int
    z: float
    p: float
    z_uncorrected: float
    p_uncorrected: float


@dataclass(frozen=True)
class Kruskal:
    groups: tuple[str, ...]
    ns: tuple[int, ...]
    h: float
    df: int
    p: float


def rank_sum(a, b, a_name: str = "a", b_name: str = "b") -> RankSum:
    """JMP-style Wilcoxon rank-sum (tie- and continuity-corrected normal approximation)."""
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    nan = float("nan")
    if len(x) < MIN_N or len(y) < MIN_N or np.ptp(np.concatenate([x, y])) == 0:
        # too few values, or all values equal (variance 0): no test
        return RankSum(a_name, b_name, len(x), len(y), nan, nan, nan, nan)
    res = stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic",
                             use_continuity=True)
    centre = len(x) * len(y) / 2.0
    sign = np.sign(res.statistic - centre)
    unc = stats.ranksums(x, y)
    if res.pvalue >= 1:
        z = 0.0
    elif res.pvalue > 0:
        z = float(sign * stats.norm.isf(res.pvalue / 2.0))
    else:  # p underflowed (|z| > ~38): the uncorrected z is as good there
        z = float(unc.statistic)
    return RankSum(a_name, b_name, len(x), len(y), z, float(res.pvalue),
                   float(unc.statistic), float(unc.pvalue))


def kruskal(groups: dict[str, np.ndarray]) -> Kruskal:
    """Kruskal-Wallis H test over the groups (tie-corrected, chi^2 approximation)."""
    names = tuple(groups)
    values = [np.asarray(groups[n], dtype=float) for n in names]
    ns = tuple(len(v) for v in values)
    nan = float("nan")
    pooled = np.concatenate(values) if values else np.array([])
    if len(values) < 2 or min(ns) < 1 or len(pooled) == 0 or np.ptp(pooled) == 0:
        return Kruskal(names, ns, nan, len(values) - 1, nan)
    with pywarnings.catch_warnings():
        pywarnings.simplefilter("ignore", RuntimeWarning)
        res = stats.kruskal(*values)
    return Kruskal(names, ns, float(res.statistic), len(values) - 1, float(res.pvalue))


def _groups(values: pd.DataFrame, order: list[str]) -> dict[str, np.ndarray]:
    return {n: values.loc[values["treatment"] == n, "performance"].to_numpy(float)
            for n in order}


def pairwise_rank_sums(values: pd.DataFrame, order: list[str],
                       warnings: list[str], label: str = "") -> pd.DataFrame:
    """Rank-sum test for every pair of treatments (in config order) at one endpoint."""
    groups = _groups(values, order)
    few = [f"{n} ({len(v)})" for n, v in groups.items() if len(v) < MIN_N]
    rough = [f"{n} ({len(v)})" for n, v in groups.items() if MIN_N <= len(v) < ROUGH_N]
    if few:
        warnings.append(f"endpoint {label}: fewer than {MIN_N} values, rank-sum tests left "
                        f"out: {', '.join(few)}")
    if rough:
        warnings.append(f"endpoint {label}: fewer than {ROUGH_N} values, rank-sum p-values "
                        f"are rough: {', '.join(rough)}")
    rows = [rank_sum(groups[a], groups[b], a, b).__dict__ for a, b in combinations(order, 2)]
    cols = list(RankSum.__dataclass_fields__)
    return pd.DataFrame(rows, columns=cols)


def endpoint_kruskal(values: pd.DataFrame, order: list[str], warnings: list[str],
                     label: str = "") -> Kruskal | None:
    """Kruskal-Wallis over the endpoint's treatments when there are at least 3."""
    groups = {n: v for n, v in _groups(values, order).items() if len(v) > 0}
    if len(order) < 3:
        return None
    if len(groups) < len(order):
        warnings.append(f"endpoint {label}: Kruskal-Wallis over {len(groups)} of "
                        f"{len(order)} treatments (others have no values)")
    if len(groups) < 2:
        return None
    return kruskal(groups)


def summarise(values: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """n, mean, sd, median, quartiles, min and max per treatment (Fig. 9 box parts)."""
    rows = []
    for name, v in _groups(values, order).items():
        if len(v) == 0:
            rows.append({"treatment": name, "n": 0})
            continue
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        rows.append({"treatment": name, "n": len(v), "mean": v.mean(),
                     "sd": v.std(ddof=1) if len(v) > 1 else float("nan"),
                     "median": med, "q1": q1, "q3": q3, "min": v.min(), "max": v.max()})
    return pd.DataFrame(rows, columns=["treatment", "n", "mean", "sd", "median", "q1", "q3",
                                       "min", "max"])
