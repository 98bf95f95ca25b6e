"""docs/spec.md §5.5: drop, recovery time and final genome size after each change."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from swarmevo.analysis.load import ChangePoint, load_results
from swarmevo.analysis.recovery import recovery_summary, recovery_table, run_recovery
from tests.analysis.synthetic import incremental_results


def _windows(perf, size=100):
    k = np.arange(len(perf))
    return pd.DataFrame({"tick_first": k * size, "tick_last": (k + 1) * size - 1,
                         "performance": np.asarray(perf, float)})


def test_by_hand_drop_recovery_and_censoring():
    #          0    1    2    3 | 4    5    6    7 | 8    9
    perf = [90, 100, 110, 100, 40, 70, 95, 100, 30, 20]
    changes = [ChangePoint(400, 400, "red_blinking"), ChangePoint(800, 800, "blue_blinking")]
    first, second = run_recovery(_windows(perf), changes, end_tick=1000)
    # level: mean of windows 1-3 = 103.33; lowest until the next change: 40
    assert first["level"] == pytest.approx(310 / 3)
    assert first["drop"] == pytest.approx(310 / 3 - 40)
    assert first["drop_share"] == pytest.approx((310 / 3 - 40) / (310 / 3))
    # 90% of the level = 93: window 6 (ticks 600-699) is the first back -> 700 - 400
    assert first["recovered"] and first["recovery_ticks"] == 300
    # second change: level = mean(70, 95, 100); never back before the end: censored
    assert second["level"] == pytest.approx(265 / 3) and not second["recovered"]
    assert math.isnan(second["recovery_ticks"]) and second["drop"] == pytest.approx(265 / 3 - 20)


def test_no_drop_is_zero_time_and_a_first_window_change_has_no_row():
    rows = run_recovery(_windows([50, 50, 50, 60, 60]), [ChangePoint(300, 300, "red_blinking")],
                        end_tick=500)
    assert rows[0]["recovery_ticks"] == 0 and rows[0]["recovered"]
    assert rows[0]["drop"] == pytest.approx(-10)  # performance only rose
    assert run_recovery(_windows([50, 50]), [ChangePoint(0, 0, "red_blinking")], 200) == []


def test_a_gradual_change_counts_from_its_start():
    perf = [100, 100, 100, 10, 10, 10, 100]
    (row,) = run_recovery(_windows(perf), [ChangePoint(300, 500, "blue_blinking")], 700)
    assert row["change_tick"] == 300 and row["recovery_ticks"] == 400


def test_table_and_summary_on_a_results_folder(tmp_path):
    res = load_results(incremental_results(tmp_path))
    table = recovery_table(res)
    assert set(table["treatment"]) <= {"A", "B", "C"}  # D has no change
    assert len(table) > 0 and table["level"].notna().all()
    summary, tests = recovery_summary(table)
    assert {"median_drop", "recovered", "median_recovery_ticks"} <= set(summary.columns)
    assert (summary["recovered"].between(0, 1)).all()
    assert {"H", "p"} <= set(tests.columns)


def test_summary_ranks_censored_runs_last():
    rows = []
    for rep, t in enumerate([100.0, 200.0, 300.0]):
        rows.append({"treatment": "fast", "replicate": rep, "change": 0, "change_tick": 10,
                     "mode": "m", "level": 1.0, "drop": 0.5, "drop_share": 0.5,
                     "recovery_ticks": t, "recovered": True})
        rows.append({"treatment": "never", "replicate": rep, "change": 0, "change_tick": 10,
                     "mode": "m", "level": 1.0, "drop": 0.9, "drop_share": 0.9,
                     "recovery_ticks": math.nan, "recovered": False})
    summary, tests = recovery_summary(pd.DataFrame(rows))
    assert summary.set_index("treatment").loc["never", "recovered"] == 0.0
    assert tests.loc[0, "p"] < 0.1 and tests.loc[0, "H"] > 0


def test_the_report_has_the_section_and_its_files(tmp_path):
    from swarmevo.analysis.report import make_report

    out = make_report(incremental_results(tmp_path), formats=("png",))
    text = (out / "report.md").read_text()
    assert "## Coping with the changes" in text and "### At tick 11,000: red_blinking" in text
    for name in ("recovery.csv", "recovery_summary.csv", "recovery_tests.csv"):
        assert (out / name).is_file()
    assert len(pd.read_csv(out / "recovery.csv")) == len(recovery_table(load_results(out.parent)))


def test_no_section_without_changes(tmp_path):
    from swarmevo.analysis.recovery import recovery_section

    res = load_results(incremental_results(tmp_path))
    calm = dataclasses.replace(res, treatments=[dataclasses.replace(t, change_points=())
                                                for t in res.treatments])
    assert recovery_section(calm, tmp_path) == ""
    assert not (tmp_path / "recovery.csv").exists()
