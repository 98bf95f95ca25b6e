"""Rank-sum and Kruskal-Wallis against hand-computed values (analysis/stats.py)."""

import math

import numpy as np
import pandas as pd
import pytest

from swarmevo.analysis.stats import kruskal, pairwise_rank_sums, rank_sum, summarise


def two_sided_p(z: float) -> float:
    return math.erfc(abs(z) / math.sqrt(2.0))


def test_rank_sum_with_ties_by_hand():
    # x = 1, 2, 2, 4 and y = 3, 5, 6. Pooled ranks: 1 -> 1, 2, 2 -> 2.5 each,
    # 3 -> 4, 4 -> 5, 5 -> 6, 6 -> 7. Rank sum of x: W = 1 + 2.5 + 2.5 + 5 = 11.
    # n1 = 4, n2 = 3, N = 7: E[W] = n1 (N + 1) / 2 = 16.
    # Var without ties = n1 n2 (N + 1) / 12 = 8; with the tie of size 2:
    # n1 n2 / 12 * ((N + 1) - (2^3 - 2) / (N (N - 1))) = 8 - 6/42 = 7.857142857.
    # JMP: z = (W - E + 0.5) / sqrt(Var) = -4.5 / 2.8030596 = -1.605389.
    # Uncorrected (scipy.stats.ranksums): (11 - 16) / sqrt(8) = -1.767767.
    r = rank_sum([1, 2, 2, 4], [3, 5, 6], "x", "y")
    assert (r.n_a, r.n_b) == (4, 3)
    assert r.z == pytest.approx(-4.5 / math.sqrt(8 - 6 / 42), abs=1e-9)
    assert r.z == pytest.approx(-1.605389, abs=1e-6)
    assert r.p == pytest.approx(two_sided_p(-1.605389), abs=1e-6)
    assert r.z_uncorrected == pytest.approx(-5 / math.sqrt(8), abs=1e-12)
    assert r.p_uncorrected == pytest.approx(two_sided_p(-5 / math.sqrt(8)), abs=1e-12)


def test_rank_sum_sign_convention_and_no_ties():
    # x = 1, 2, 3 below y = 4..7: W = 6, E = 3 * 8 / 2 = 12, Var = 3 * 4 * 8 / 12 = 8,
    # z = (6 - 12 + 0.5) / sqrt(8) = -1.944544 (negative: x ranks lower).
    low = rank_sum([1, 2, 3], [4, 5, 6, 7])
    assert low.z == pytest.approx(-5.5 / math.sqrt(8), abs=1e-9)
    high = rank_sum([4, 5, 6, 7], [1, 2, 3])
    assert high.z == pytest.approx(5.5 / math.sqrt(8), abs=1e-9)
    assert high.p == pytest.approx(low.p)


def test_rank_sum_untestable_cases_give_nan():
    assert math.isnan(rank_sum([1.0], [2.0, 3.0]).z)
    assert math.isnan(rank_sum([5, 5, 5], [5, 5]).p)


def test_kruskal_known_case():
    # ranks 1-3, 4-6, 7-9: sums 6, 15, 24; H = 12 / (9 * 10) * (36 + 225 + 576) / 3
    # - 3 * 10 = 7.2; chi^2 with 2 df: p = exp(-7.2 / 2).
    k = kruskal({"a": [1, 2, 3], "b": [4, 5, 6], "c": [7, 8, 9]})
    assert k.h == pytest.approx(7.2)
    assert k.df == 2
    assert k.p == pytest.approx(math.exp(-3.6))


def test_kruskal_with_ties_by_hand():
    # 1, 1, 2 | 2, 3, 3: ranks 1.5, 1.5, 3.5 | 3.5, 5.5, 5.5; sums 6.5, 14.5.
    # H = 12 / 42 * (6.5^2 + 14.5^2) / 3 - 21 = 3.047619; tie correction
    # 1 - 3 * (2^3 - 2) / (6^3 - 6) = 0.9142857; H = 3.333333, 1 df.
    k = kruskal({"a": [1, 1, 2], "b": [2, 3, 3]})
    assert k.h == pytest.approx(10 / 3)
    assert k.p == pytest.approx(math.erfc(math.sqrt(10 / 3 / 2)))


def test_pairwise_table_and_warnings():
    rng = np.random.default_rng(0)
    values = pd.DataFrame({"treatment": ["A"] * 6 + ["B"] * 6 + ["C"] * 3 + ["D"],
                           "performance": rng.normal(100, 10, 16)})
    warns: list[str] = []
    t = pairwise_rank_sums(values, ["A", "B", "C", "D"], warns, "x")
    assert list(zip(t["a"], t["b"], strict=True)) == [
        ("A", "B"), ("A", "C"), ("A", "D"), ("B", "C"), ("B", "D"), ("C", "D")]
    assert t.loc[t["b"] == "D", "z"].isna().all()
    assert any("tests left out: D (1)" in w for w in warns)
    assert any("rough: C (3)" in w for w in warns)
    s = summarise(values, ["A", "D"])
    assert list(s["n"]) == [6, 1]
