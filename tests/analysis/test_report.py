"""make_report end to end on synthetic results: files, comparison, gaps."""

import warnings

import matplotlib

matplotlib.use("Agg")

import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from swarmevo.analysis import AnalysisWarning, make_report  # noqa: E402
from tests.analysis.synthetic import (  # noqa: E402
    STRUCTURAL,
    incremental_results,
    structural_results,
    write_windows,
)

CSVS = ["curves", "endpoints", "endpoint_summary", "ranksum", "kruskal", "model", "model_fit",
        "comparison", "evolution"]


def quiet_report(d, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = make_report(d, **kw)
    return out, [str(w.message) for w in caught if issubclass(w.category, AnalysisWarning)]


def test_structural_report_agrees_with_planted_paper_like_effects(tmp_path):
    d = structural_results(tmp_path / "s", replicates=8, zeros=1)
    out, warns = quiet_report(d, formats=("png",))
    assert out == d / "report"
    for name in CSVS:
        assert (out / f"{name}.csv").exists(), name
    md = (out / "report.md").read_text()
    for heading in ("## Warnings", "## Comparison with the paper", "## Performance over time",
                    "## Endpoints", "## Beyond the paper", "## Methods"):
        assert heading in md
    assert "Reduced scale: 0.1" in md and "![" in md
    assert any("1 value(s) of 0 excluded" in w for w in warns)
    cmp = pd.read_csv(out / "comparison.csv")
    assert {"Table II Network", "Table II Struct:Rec", "H above P (Fig. 9)"} <= set(cmp["claim"])
    assert (cmp.loc[cmp["claim"].str.startswith("H"), "verdict"] == "agrees").all()
    fit = pd.read_csv(out / "model_fit.csv")
    assert int(fit["n_zero_excluded"].iloc[0]) == 1 and int(fit["n"].iloc[0]) == 63
    assert len(pd.read_csv(out / "ranksum.csv")) == 28


def test_disagreement_is_said_plainly(tmp_path):
    d = structural_results(tmp_path / "s", replicates=6, evaluations=False)
    w = pd.read_parquet(d / "windows.parquet")
    w.loc[w["treatment"] == "H", "performance"] //= 10  # H now far below P
    write_windows(d, w.to_dict("records"))
    out, _ = quiet_report(d, formats=("png",))
    cmp = pd.read_csv(out / "comparison.csv").set_index("claim")
    assert cmp.loc["H above P (Fig. 9)", "verdict"] == "disagrees"
    md = (out / "report.md").read_text()
    assert "Where we do not agree with the paper" in md
    assert "- H above P (Fig. 9)" in md


def test_incremental_report(tmp_path):
    out, _ = quiet_report(incremental_results(tmp_path / "i", evaluations=True),
                          formats=("png",))
    kw = pd.read_csv(out / "kruskal.csv")
    assert list(kw["endpoint"]) == ["30k", "50k"] and list(kw["df"]) == [2, 3]
    rs = pd.read_csv(out / "ranksum.csv")
    assert len(rs) == 3 + 6
    cmp = pd.read_csv(out / "comparison.csv")
    assert set(cmp["endpoint"]) == {"30k", "50k"}
    assert "Kruskal-Wallis A-D (Fig. 11(b))" in set(cmp["claim"])
    # planted: A = B > C at 30k; equal at 50k, as the paper found
    assert (cmp["verdict"] == "agrees").sum() >= 3
    assert pd.read_csv(out / "model.csv").empty  # not a factorial: no Table II
    assert (out / "evolution.png").exists()


def test_single_replicate_and_missing_windows(tmp_path):
    d = structural_results(tmp_path / "one", replicates=1, drop=0.3, evaluations=False)
    with pytest.warns(AnalysisWarning):
        out = make_report(d, formats=("png", "svg"))
    md = (out / "report.md").read_text()
    assert "a single replicate for P, P-Rec," in md and "window(s) missing" in md
    assert "No evaluations.parquet" in md and not (out / "evolution.png").exists()
    rs = pd.read_csv(out / "ranksum.csv")
    assert rs["z"].isna().all()
    cmp = pd.read_csv(out / "comparison.csv")
    assert (cmp.loc[cmp["claim"].str.contains("rank-sum"), "verdict"] == "not tested").all()
    assert (out / "performance.svg").stat().st_size > 10_000


def test_report_on_resolved_builtin_configs(tmp_path):
    """The experiment package's own resolved configs (scale 0.01) read correctly."""
    config = pytest.importorskip("swarmevo.experiment.registry")
    tomli_w = pytest.importorskip("tomli_w")
    for name in ("structural", "incremental"):
        try:
            exp = config.load_experiment(name, scale=0.01)
        except Exception as err:  # e.g. prepared populations checked at load time
            pytest.skip(f"built-in {name} does not load here: {err}")
        d = tmp_path / name
        d.mkdir()
        (d / "experiment.toml").write_bytes(tomli_w.dumps(exp.resolved()).encode())
        W, T = exp.window_ticks, exp.ticks
        names = [t.name for t in exp.treatments]
        rows = [{"treatment": t, "replicate": r, "window": w, "tick_first": w * W,
                 "tick_last": (w + 1) * W - 1, "performance": 100 + 7 * r + 13 * i + w}
                for i, t in enumerate(names) for r in range(3) for w in range(T // W)]
        write_windows(d, rows)
        out, _ = quiet_report(d, formats=("png",))
        cmp = pd.read_csv(out / "comparison.csv")
        assert len(cmp) > 0, name
        if name == "structural":
            assert set(names) == {n for n, *_ in STRUCTURAL}
            assert len(pd.read_csv(out / "model.csv")) == 7


def test_names_without_the_papers_factors_are_not_compared(tmp_path):
    """As in the `prepare` experiment: P and H with structural and recombination on."""
    d = structural_results(tmp_path / "s", replicates=3, evaluations=False)
    text = (d / "experiment.toml").read_text()
    (d / "experiment.toml").write_text(text.replace("recombination = false",
                                                    "recombination = true"))
    out, warns = quiet_report(d, formats=("png",))
    cmp = pd.read_csv(out / "comparison.csv")
    assert "Table II Network" not in set(cmp["claim"])  # no longer a factorial
    assert pd.read_csv(out / "model.csv").empty
    md = (out / "report.md").read_text()
    assert "has a name from the paper but factors ('P', False, True)" in md


def test_report_shows_the_preparation_selection(tmp_path):
    """docs/spec.md §5.1: the kept pair and every candidate's figure are in the report."""
    import json

    d = structural_results(tmp_path / "s", replicates=3, evaluations=False)
    sel = {"P": {"treatment": "P", "replicate": 2, "figure": 100.0,
                 "last_window_performance": 98},
           "H": {"treatment": "H", "replicate": 0, "figure": 95.0,
                 "last_window_performance": 97},
           "rule": "matched_pair", "judged_windows": 5, "matched": True,
           "note": "matched pair", "candidates": [
               {"network": "P", "treatment": "P", "replicate": 2, "figure": 100.0,
                "last_window_performance": 98},
               {"network": "H", "treatment": "H", "replicate": 0, "figure": 95.0,
                "last_window_performance": 97},
               {"network": "H", "treatment": "H", "replicate": 1, "figure": 0.0,
                "last_window_performance": 0}]}
    (d / "preparation" / "prepared").mkdir(parents=True)
    (d / "preparation" / "prepared" / "selection.json").write_text(json.dumps(sel))
    out, _ = quiet_report(d, formats=("png",))
    md = (out / "report.md").read_text()
    assert "## Prepared populations (embedded preparation)" in md
    assert "differs by 5.0% of the larger figure (a matched pair)" in md
    assert "| H | H | 1 | 0 | 0 |" in md  # every candidate, the unchosen zero run too
