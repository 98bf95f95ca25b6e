"""The report on the output of a tiny real run (Tests), when the runner exists."""

import warnings

import matplotlib

matplotlib.use("Agg")

import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from swarmevo.analysis import AnalysisWarning, make_report  # noqa: E402


@pytest.mark.slow
def test_report_on_tiny_real_incremental_run(tmp_path):
    config = pytest.importorskip("swarmevo.experiment.registry")
    runner = pytest.importorskip("swarmevo.experiment.runner")
    exp = config.load_experiment("incremental", scale=0.002, replicates=2)
    runner.run_experiment(exp, tmp_path / "run", workers=1, quiet=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnalysisWarning)
        out = make_report(tmp_path / "run", formats=("png",))
    for name in ("performance.png", "endpoints.png", "evolution.png", "report.md"):
        assert (out / name).stat().st_size > 0, name
    kw = pd.read_csv(out / "kruskal.csv")
    assert list(kw["endpoint"]) == ["6k", "10k"]
    cmp = pd.read_csv(out / "comparison.csv")
    assert "Kruskal-Wallis A-D (Fig. 11(b))" in set(cmp["claim"])
