"""The paper's published numbers, as data (docs/spec.md §5, last paragraph; paper IV-B, IV-D).

Nothing here is computed: these are the values printed in the paper
(Fig. 9 caption, Table II, Fig. 11 caption) so that the report can set ours
beside them. Conventions used throughout ``swarmevo.analysis``:

- a rank-sum ``z`` for the pair ``(a, b)`` is positive when ``a`` ranks higher,
  which is how the paper words its results ("C is significantly lower than A
  (z = -2.1)");
- factor coding of Table II: Network H = 1 (P = 0), Struct on = 1, Rec on = 1
  (R's default treatment contrasts; the positive intercept of 5.521 is the log
  performance of treatment P).
"""

from __future__ import annotations

from dataclasses import dataclass

ALPHA = 0.05
"""Significance level used to compare "significant or not" with the paper."""


@dataclass(frozen=True)
class PublishedRankSum:
    """One Wilcoxon rank-sum result: ``a`` against ``b`` (z > 0: a higher)."""

    a: str
    b: str
    z: float
    p: float
    p_is_bound: bool = False  # True where the paper prints "p < value"
    source: str = ""


@dataclass(frozen=True)
class PublishedCoefficient:
    """One row of Table II, as printed."""

    term: str
    estimate: float
    se: float
    t: float
    p: float
    p_is_bound: bool = False


# --- structural evolution experiment (paper IV-A/B, Fig. 8, Fig. 9, Table II) ---

STRUCTURAL_TREATMENTS: dict[str, tuple[str, bool, bool]] = {
    # name: (network, structural, recombination)
    "P": ("P", False, False),
    "P-Rec": ("P", False, True),
    "P-Struct": ("P", True, False),
    "P-Rec-Struct": ("P", True, True),
    "H": ("H", False, False),
    "H-Rec": ("H", False, True),
    "H-Struct": ("H", True, False),
    "H-Rec-Struct": ("H", True, True),
}
STRUCTURAL_ENDPOINT_TICK = 2_000_000
STRUCTURAL_REPLICATES = 50
STRUCTURAL_BEST = "H-Rec-Struct"
# "the treatments with perceptrons (P) perform worse than the ones with hidden
# neurons at every treatment" (IV-B): H beats its P counterpart; no z printed.
STRUCTURAL_H_OVER_P: tuple[tuple[str, str], ...] = (
    ("H", "P"),
    ("H-Rec", "P-Rec"),
    ("H-Struct", "P-Struct"),
    ("H-Rec-Struct", "P-Rec-Struct"),
)
STRUCTURAL_RANKSUMS: tuple[PublishedRankSum, ...] = (
    PublishedRankSum("H-Rec-Struct", "H-Struct", 2.0, 0.045, source="Fig. 9"),
    PublishedRankSum("H-Rec-Struct", "H-Rec", 5.0, 0.0001, p_is_bound=True, source="Fig. 9"),
    PublishedRankSum("H-Rec-Struct", "H", 7.6, 0.0001, p_is_bound=True, source="Fig. 9"),
)
TABLE_II: tuple[PublishedCoefficient, ...] = (
    PublishedCoefficient("Intercept", 5.521, 0.056, 97.82, 0.001, p_is_bound=True),
    PublishedCoefficient("Network", 0.754, 0.074, 10.16, 0.001, p_is_bound=True),
    PublishedCoefficient("Struct", 1.07, 0.074, 14.47, 0.001, p_is_bound=True),
    # Printed as t = 0.872, p = 0.16; 0.012 / 0.074 = 0.16, so the printed t and
    # p look swapped. Either way the term is not significant, which is all the
    # comparison uses.
    PublishedCoefficient("Rec", 0.012, 0.074, 0.872, 0.16),
    PublishedCoefficient("Network:Struct", -0.374, 0.086, -4.37, 0.001, p_is_bound=True),
    PublishedCoefficient("Network:Rec", 0.317, 0.086, 3.70, 0.001, p_is_bound=True),
    PublishedCoefficient("Struct:Rec", -0.186, 0.086, -2.17, 0.03),
)
TABLE_II_FIT = {
    "adj_r2": 0.627,
    "f": 112.2,
    "df_model": 6,
    "df_resid": 391,
    "aic": 460.19,
    "n_zero_excluded": 2,
}

# --- incremental evolution experiment (paper IV-C/D, Fig. 11, Fig. 12) ---

INCREMENTAL_TREATMENTS: dict[str, tuple[str, bool, bool]] = {
    name: ("H", True, True) for name in ("A", "B", "C", "D")
}
INCREMENTAL_REPLICATES = 50
INCREMENTAL_EARLY_TICK = 3_000_000  # Fig. 11(a): A, B, C
INCREMENTAL_LATE_TICK = 5_000_000  # Fig. 11(b): A, B, C, D
INCREMENTAL_EARLY_RANKSUMS: tuple[PublishedRankSum, ...] = (
    PublishedRankSum("A", "B", 0.6, 0.556, source="Fig. 11(a)"),
    PublishedRankSum("C", "A", -2.1, 0.036, source="Fig. 11(a)"),
    PublishedRankSum("C", "B", -2.5, 0.011, source="Fig. 11(a)"),
)
INCREMENTAL_LATE_KRUSKAL = {"chi2": 3.1, "df": 3, "p": 0.380, "source": "Fig. 11(b)"}
