"""Damaged results folders: repaired from what is intact, or refused with one line
naming the file and what to do."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from swarmevo.experiment import OutputDirError, load_experiment, run_experiment

from .helpers import assert_same_results, write_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("damaged")
    exp = load_experiment(write_tiny(folder, ticks=5000))
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True, batch_size=3)
    return exp, ref


@pytest.fixture
def copy(tiny, tmp_path):
    exp, ref = tiny
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    (out / ".lock").unlink(missing_ok=True)
    return exp, ref, out


def _cut(path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def test_missing_part_file_redoes_only_its_batch(copy):
    exp, ref, out = copy
    part = out / "parts" / "P" / "1.windows.parquet"
    part.unlink()
    summary = run_experiment(exp, out, workers=1, quiet=True)  # was: a bare path, every time
    assert summary.ran_now == 3 and part.exists()
    assert_same_results(out, ref)
    assert run_experiment(exp, out, workers=1, quiet=True).ran_now == 0


def test_truncated_part_and_population_files_are_redone(copy):
    exp, ref, out = copy
    _cut(out / "parts" / "H-Rec-Struct" / "0.evaluations.parquet")
    _cut(out / "populations" / "P" / "2.json")
    summary = run_experiment(exp, out, workers=1, quiet=True)
    assert summary.ran_now == 6
    assert_same_results(out, ref)


@pytest.mark.parametrize("keep", [0.5, 0.0])
def test_truncated_manifest_is_rebuilt_from_the_parts(copy, keep):
    exp, ref, out = copy
    _cut(out / "manifest.json", keep)
    summary = run_experiment(exp, out, workers=1, quiet=True)  # was: a JSON error, no file
    assert summary.ran_now == 0 and summary.finished == 6
    assert json.loads((out / "manifest.json").read_text())["complete"]
    assert_same_results(out, ref)


def test_truncated_plan_without_checkpoints_is_planned_again(copy):
    exp, ref, out = copy
    _cut(out / "plan.json")
    assert run_experiment(exp, out, workers=1, quiet=True).ran_now == 0
    json.loads((out / "plan.json").read_text())
    assert_same_results(out, ref)


def test_truncated_plan_with_checkpoints_is_refused_in_one_line(copy):
    exp, _, out = copy
    (out / "manifest.json").unlink()
    ckpt = out / "checkpoints"
    ckpt.mkdir(exist_ok=True)
    (ckpt / "main-0000.npz").write_bytes(b"PK\x03\x04")
    _cut(out / "plan.json")
    with pytest.raises(OutputDirError) as err:
        run_experiment(exp, out, workers=1, quiet=True)
    message = str(err.value)
    assert "\n" not in message and "plan.json is damaged" in message
    assert "delete it and" in message and "checkpoints" in message


@pytest.mark.parametrize("name", ["windows.parquet", "evaluations.parquet"])
def test_truncated_combined_file_is_rebuilt(copy, name):
    exp, ref, out = copy
    _cut(out / name)
    assert run_experiment(exp, out, workers=1, quiet=True).ran_now == 0
    assert_same_results(out, ref)


def test_combined_file_missing_rows_is_rebuilt(copy):
    exp, ref, out = copy
    w = pd.read_parquet(out / "windows.parquet")
    w.iloc[: len(w) // 2].to_parquet(out / "windows.parquet", index=False)
    run_experiment(exp, out, workers=1, quiet=True)
    assert_same_results(out, ref)


def test_report_reads_the_parts_of_a_damaged_combined_file(copy):
    from swarmevo.analysis.load import ResultsError, load_results

    _, ref, out = copy
    _cut(out / "windows.parquet")
    _cut(out / "evaluations.parquet")
    res = load_results(out)
    good = load_results(ref)
    pd.testing.assert_frame_equal(res.windows, good.windows)
    assert any("windows.parquet is damaged" in w for w in res.warnings)
    assert res.evaluations is not None and len(res.evaluations) == len(good.evaluations)
    shutil.rmtree(out / "parts")
    with pytest.raises(ResultsError, match=r"windows\.parquet is damaged") as err:
        load_results(out)
    assert "\n" not in str(err.value)
    # cut in the middle of a line: half a file can be valid TOML when the cut falls
    # between lines (the file's length varies with the tmp path it names)
    toml = out / "experiment.toml"
    toml.write_bytes(toml.read_bytes()[: len(toml.read_bytes()) // 2] + b"\nname = ")
    with pytest.raises(ResultsError, match=r"experiment\.toml is damaged"):
        load_results(out)


def test_cli_report_of_a_damaged_folder_is_one_line(copy):
    import subprocess
    import sys

    _, _, out = copy
    _cut(out / "windows.parquet")
    shutil.rmtree(out / "parts")
    res = subprocess.run([sys.executable, "-m", "swarmevo.cli", "report", str(out)],
                         capture_output=True, text=True, timeout=120)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "windows.parquet is damaged" in lines[0]
