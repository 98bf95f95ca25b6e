"""Several prepared populations in the report, verdict stability across adjacent
windows, and ties (docs/spec.md §7; analysis.pairs, analysis.compare)."""

import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from swarmevo.analysis import AnalysisWarning, make_report  # noqa: E402
from swarmevo.analysis.compare import stability, verdict  # noqa: E402
from swarmevo.analysis.pairs import contrasts  # noqa: E402
from tests.analysis.synthetic import structural_results, write_windows  # noqa: E402


def _report(d):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnalysisWarning)
        return make_report(d, formats=("png",))


def test_a_tie_is_no_difference_not_disagreement():
    assert verdict(2.0, 0.045, 0.0, 1.0) == "no difference"
    assert verdict(-2.0, 0.01, 0.0, 1.0) == "no difference"
    assert verdict(0.0, 0.38, 0.0, 1.0) == "agrees"  # the paper found none either
    assert verdict(2.0, 0.045, -0.1, 0.9) == "disagrees"
    assert verdict(2.0, 0.045, 0.1, 0.9) == "partly"


def test_a_verdict_that_holds_in_one_window_only_is_flagged(tmp_path):
    d = structural_results(tmp_path / "s", replicates=8, evaluations=False)
    w = pd.read_parquet(d / "windows.parquet")
    before = w["window"] == w["window"].max() - 1
    w.loc[before & (w["treatment"] == "H"), "performance"] //= 10  # H below P, there only
    write_windows(d, w.to_dict("records"))
    out = _report(d)
    cmp = pd.read_csv(out / "comparison.csv", keep_default_na=False).set_index("claim")
    row = cmp.loc["H above P (Fig. 9)"]
    assert row["verdict"] == "agrees" and row["before"].startswith("disagrees at ")
    assert row["after"] == "" and row["stable"] == "flips"
    assert cmp.loc["H-Rec above P-Rec (Fig. 9)", "stable"] == "yes"
    md = (out / "report.md").read_text()
    assert "flip between adjacent windows" in md and "Verdict stability" in md


def test_stability_matches_claims_only_at_their_own_moved_endpoint():
    claims = pd.DataFrame([["x", "3M", "c", "p", "o", "agrees"]],
                          columns=["experiment", "endpoint", "claim", "paper", "ours", "verdict"])
    elsewhere = claims.assign(endpoint="4M", verdict="disagrees")
    out = stability(claims, {-1: (elsewhere, {"3M": "2.9M"})})
    assert out.loc[0, "before"] == "" and out.loc[0, "stable"] == "n/a"
    there = claims.assign(endpoint="2.9M", verdict="partly")
    out = stability(claims, {-1: (there, {"3M": "2.9M"}), 1: (claims.assign(
        endpoint="3.1M"), {"3M": "3.1M"})})
    assert out.loc[0, "before"] == "partly at 2.9M" and out.loc[0, "stable"] == "flips"


def test_contrasts_are_the_papers_claims_where_present():
    order = ["H-Rec-Struct", "H-Struct", "H-Rec", "H"]
    assert contrasts(order) == [("H-Rec-Struct", "H-Struct"), ("H-Rec-Struct", "H-Rec"),
                                ("H-Rec-Struct", "H")]
    assert contrasts(["A", "B", "C"]) == [("A", "B"), ("A", "C")]


def test_each_prepared_pair_gets_its_contrast_and_the_mixed_model(tmp_path):
    d = structural_results(tmp_path / "s", replicates=12, evaluations=False)
    with (d / "experiment.toml").open("a") as f:
        f.write("\n[preparation]\npairs = 3\n")
    w = pd.read_parquet(d / "windows.parquet")
    # pair 1 (replicates 1, 4, 7, 10): H-Rec-Struct far below H-Struct; pair 2 a level
    # shift of every treatment (what the random intercept is for)
    pair = w["replicate"] % 3
    w.loc[(pair == 1) & (w["treatment"] == "H-Rec-Struct"), "performance"] //= 4
    w.loc[pair == 2, "performance"] = (w.loc[pair == 2, "performance"] * 3).astype("int64")
    write_windows(d, w.to_dict("records"))
    out = _report(d)
    con = pd.read_csv(out / "pair_contrasts.csv")
    c = con[(con["a"] == "H-Rec-Struct") & (con["b"] == "H-Struct")].set_index("pair")
    assert set(c.index) == {"0", "1", "2", "all"}
    assert c.loc["1", "diff"] < -1.0 < 0 < c.loc["0", "diff"]
    assert c.loc["1", "hi"] < 0 < c.loc["0", "lo"] and (c["n_a"].loc[["0", "1", "2"]] == 4).all()
    assert np.isclose(c.loc["0", "diff"], c.loc["2", "diff"], atol=0.3)
    mix = pd.read_csv(out / "mixed_model.csv").set_index("term")
    assert {"Intercept", "Network", "Network:Rec", "pair variance"} <= set(mix.index)
    assert mix.loc["pair variance", "estimate"] > 0.1  # ln 3 ~ 1.1 between pair 2 and the rest
    assert (out / "forest.png").is_file()
    md = (out / "report.md").read_text()
    assert "## Several prepared populations (3 pairs)" in md and "forest.png" in md


def test_one_prepared_pair_writes_empty_tables_and_no_section(tmp_path):
    d = structural_results(tmp_path / "s", replicates=6, evaluations=False)
    out = _report(d)
    assert pd.read_csv(out / "pair_contrasts.csv").empty
    assert not (out / "forest.png").exists()
    assert "Several prepared populations" not in (out / "report.md").read_text()
