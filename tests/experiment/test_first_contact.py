"""First contact: `swarmevo run paper` runs the paper's three stages in order; the dry
run names a missing preparation."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from swarmevo.cli import app
from swarmevo.experiment import dry_run, load_experiment


def test_the_dry_run_shows_a_missing_preparation_stage(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no runs/prepare here
    text = dry_run(load_experiment("structural"), workers=2, measure_speed=False)
    last = text.splitlines()[-1]
    assert last.startswith("missing stage") and "swarmevo run prepare --out runs/prepare" in last
    assert "missing" not in dry_run(load_experiment("quick"), workers=2, measure_speed=False)


def test_run_paper_runs_prepare_structural_incremental_into_one_folder(tmp_path, monkeypatch):
    import swarmevo.experiment.runner as runner

    calls = []

    def record(config, out_dir, **kw):
        calls.append((config.name, Path(out_dir), config.prepared_dir, config.scale))

    monkeypatch.setattr(runner, "run_experiment", record)
    result = CliRunner().invoke(app, ["run", "paper", "--out", str(tmp_path / "p"),
                                      "--scale", "0.01", "--quiet"])
    assert result.exit_code == 0, result.output
    prepared = str((tmp_path / "p" / "prepare").resolve())
    assert [c[:2] for c in calls] == [("prepare", tmp_path / "p" / "prepare"),
                                      ("structural", tmp_path / "p" / "structural"),
                                      ("incremental", tmp_path / "p" / "incremental")]
    assert calls[1][2] == prepared and {c[3] for c in calls} == {0.01}  # incremental: random
