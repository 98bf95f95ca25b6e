"""Reading results: endpoints, change points, missing data warnings."""

import pandas as pd
import pytest

from swarmevo.analysis.load import ChangePoint, ResultsError, endpoint_values, load_results
from tests.analysis.synthetic import incremental_results, structural_results, write_windows


def test_incremental_config(tmp_path):
    res = load_results(incremental_results(tmp_path))
    assert res.scale == 0.01 and res.window_ticks == 1000
    assert [(e.tick, e.window, e.treatments) for e in res.endpoints] == [
        (30_000, 29, ("A", "B", "C")), (50_000, 49, ("A", "B", "C", "D"))]
    a, b, _, d = res.treatments
    assert a.change_points == (ChangePoint(11_000, 20_000, "red_blinking"),
                               ChangePoint(31_000, 40_000, "blue_blinking"))
    assert b.change_points[0] == ChangePoint(15_000, 15_000, "red_blinking")
    assert d.change_points == ()
    v = endpoint_values(res, res.endpoints[0])
    assert sorted(v["treatment"].unique()) == ["A", "B", "C"] and len(v) == 18
    assert "no evaluations.parquet" in " ".join(res.warnings)


def test_missing_and_partial_windows_warned(tmp_path):
    d = structural_results(tmp_path, replicates=3, drop=0.2, evaluations=False)
    w = pd.read_parquet(d / "windows.parquet")
    extra = w.iloc[[0]].copy()
    extra["window"], extra["tick_first"], extra["tick_last"] = 20, 200_000, 204_999
    write_windows(d, pd.concat([w, extra]).to_dict("records"))
    res = load_results(d)
    text = " ".join(res.warnings)
    assert "window(s) missing" in text and "partial window" in text
    assert (res.windows["window"] < 20).all()


def test_endpoint_falls_back_when_runs_stopped_early(tmp_path):
    d = structural_results(tmp_path, replicates=2, evaluations=False)
    w = pd.read_parquet(d / "windows.parquet")
    write_windows(d, w[w["window"] < 15].to_dict("records"))
    res = load_results(d)
    v = endpoint_values(res, res.endpoints[0])
    assert len(v) == 16
    assert any("used window 14" in x for x in res.warnings)


def test_unusable_directories_raise(tmp_path):
    with pytest.raises(ResultsError, match="experiment.toml"):
        load_results(tmp_path)
    d = structural_results(tmp_path / "r", replicates=1, evaluations=False)
    (d / "windows.parquet").unlink()
    with pytest.raises(ResultsError, match="windows.parquet"):
        load_results(d)


def test_evaluations_without_a_column_warn(tmp_path):
    d = structural_results(tmp_path, replicates=2)
    ev = pd.read_parquet(d / "evaluations.parquet").drop(columns=["migrations"])
    ev.to_parquet(d / "evaluations.parquet")
    res = load_results(d)
    assert res.evaluations is not None and res.evaluations["migrations"].isna().all()
    assert any("no column 'migrations'" in w for w in res.warnings)


def test_change_points_of_a_cycle():
    from swarmevo.analysis.load import _change_points

    points = _change_points([{"kind": "change", "tick": 0, "mode": "red_shining"},
                             {"kind": "cycle", "start": 0, "end": 25_000, "period": 10_000,
                              "modes": ["blue_blinking", "red_shining"]}])
    # the tick-0 switch only sets the start mode; 10k and 20k are changes
    assert points == (ChangePoint(10_000, 10_000, "red_shining"),
                      ChangePoint(20_000, 20_000, "blue_blinking"))
