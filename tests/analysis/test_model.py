"""Table II model: factorial detection from the config, planted effects recovered."""

import math

import numpy as np
import pytest

from swarmevo.analysis.load import Treatment, endpoint_values, load_results
from swarmevo.analysis.model import TERMS, factorial_cells, fit_table_ii
from tests.analysis.synthetic import PLANTED, structural_results


def _factorial(names=None):
    out = []
    for i, (n, s, r) in enumerate(np.ndindex(2, 2, 2)):
        name = names[i] if names else f"T{i}"
        out.append(Treatment(name, "H" if n else "P", bool(s), bool(r)))
    return out


def test_factorial_detected_from_factors_not_names():
    cells = factorial_cells(_factorial(["x", "y", "z", "w", "a", "b", "c", "d"]))
    assert cells is not None and cells["d"] == (1, 1, 1) and cells["x"] == (0, 0, 0)
    ts = _factorial()
    assert factorial_cells(ts[:7]) is None
    dup = ts[:7] + [Treatment("dup", ts[0].network, ts[0].structural, ts[0].recombination)]
    assert factorial_cells(dup) is None
    assert factorial_cells(ts, names=[t.name for t in ts[:4]]) is None


@pytest.fixture(scope="module")
def planted(tmp_path_factory):
    d = structural_results(tmp_path_factory.mktemp("planted"), replicates=50, sd=0.1,
                           zeros=2, evaluations=False)
    res = load_results(d)
    values = endpoint_values(res, res.endpoints[0])
    return res, values


def test_planted_effects_recovered_and_zeros_excluded(planted):
    res, values = planted
    warns: list[str] = []
    fit = fit_table_ii(values, factorial_cells(res.treatments), warns, "end")
    assert fit is not None
    coef = fit.coefficients.set_index("term")
    assert list(coef.index) == list(TERMS)
    for term, planted_value in PLANTED.items():
        # noise sd 0.1 on the log scale, 50 per cell: SE about 0.02
        assert coef.loc[term, "estimate"] == pytest.approx(planted_value, abs=0.08), term
        assert coef.loc[term, "se"] < 0.05
    assert fit.n_zero_excluded == 2
    assert fit.n == 398 and (fit.df_model, fit.df_resid) == (6, 391)  # as the paper's Table II
    assert any("2 value(s) of 0 excluded" in w for w in warns)
    assert fit.adj_r2 > 0.9


def test_aic_is_r_convention(planted):
    res, values = planted
    fit = fit_table_ii(values, factorial_cells(res.treatments), [], "end")
    # R: AIC(lm) = -2 logLik + 2 (p + 1), logLik = -n/2 (log(2 pi) + log(RSS/n) + 1)
    n, rss = fit.n, float(np.sum(fit.residuals ** 2))
    loglik = -n / 2 * (math.log(2 * math.pi) + math.log(rss / n) + 1)
    assert fit.aic == pytest.approx(-2 * loglik + 2 * (len(TERMS) + 1), rel=1e-9)
    assert math.isfinite(fit.aic_full)


def test_not_fitted_when_a_cell_is_empty(planted):
    res, values = planted
    warns: list[str] = []
    fit = fit_table_ii(values[values["treatment"] != "H-Rec"], factorial_cells(res.treatments),
                       warns, "end")
    assert fit is None and any("not fitted" in w for w in warns)
