"""Every built-in experiment runs end to end at a tiny scale; prepared populations flow
from `prepare` (or quick's own preparation) into the structural experiment."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from swarmevo.experiment import dry_run, load_experiment, run_experiment
from swarmevo.experiment.plan import RunSpec
from swarmevo.experiment.populations import read_populations
from swarmevo.experiment.worker import build_islands, starting_populations


def _check(out, runs: int, treatments: list[str]) -> None:
    w = pd.read_parquet(out / "windows.parquet")
    e = pd.read_parquet(out / "evaluations.parquet")
    assert sorted(w.treatment.unique()) == sorted(treatments)
    assert w.groupby(["treatment", "replicate"]).ngroups == runs
    assert len(e) > 0
    assert json.loads((out / "manifest.json").read_text())["complete"]


def test_prepare_then_structural(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # structural looks for runs/prepare here
    prep = load_experiment("prepare", scale=0.002, replicates=1)
    summary = run_experiment(prep, tmp_path / "runs" / "prepare", workers=1, quiet=True)
    assert set(summary.prepared) == {"P", "H"}
    out = tmp_path / "runs" / "prepare"
    _check(out, 2, ["P", "H"])
    for net in ("P", "H"):
        pops = read_populations(out / "prepared" / f"{net}.json", net)
        assert len(pops) == 4 and all(len(g) == 10 for g, _ in pops)
    selection = json.loads((out / "prepared" / "selection.json").read_text())
    assert selection["H"]["treatment"] == "H"

    s = load_experiment("structural", scale=0.0025, replicates=1)
    assert s.ticks == 5000
    # robot i starts from island i of the prepared file, fitness records included
    h = next(t for t in s.treatments if t.name == "H-Rec-Struct")
    start = starting_populations(s, h, None, {})
    islands = build_islands(s, h, RunSpec("main", h.name, 0), 4, start)
    for i, isl in enumerate(islands):
        assert list(isl.population) == start[i][0] and list(isl.records) == start[i][1]
    run_experiment(s, tmp_path / "structural", workers=1, quiet=True)
    _check(tmp_path / "structural", 8, [t.name for t in s.treatments])


def test_incremental_tiny(tmp_path):
    exp = load_experiment("incremental", scale=0.001, replicates=1)
    assert (exp.ticks, exp.window_ticks) == (5000, 100)
    run_experiment(exp, tmp_path / "inc", workers=1, quiet=True)
    _check(tmp_path / "inc", 4, ["A", "B", "C", "D"])


def test_quick_tiny_includes_its_preparation(tmp_path):
    exp = load_experiment("quick", scale=0.01, replicates=1)
    summary = run_experiment(exp, tmp_path / "quick", workers=1, quiet=True)
    assert summary.finished == summary.runs == 2 * 2 + 8
    assert (tmp_path / "quick" / "preparation" / "prepared" / "H.json").exists()
    _check(tmp_path / "quick" / "preparation", 4, ["P", "H"])
    _check(tmp_path / "quick", 8, [t.name for t in exp.treatments])
    assert "preparation" in (tmp_path / "quick" / "experiment.toml").read_text()


def test_dry_run_estimate():
    exp = load_experiment("quick", scale=0.01)
    est = dry_run(exp, workers=1, as_dict=True)
    assert [s["stage"] for s in est["stages"]] == ["preparation", "main"]
    assert est["runs"] == exp.n_runs and est["arena_ticks"] == exp.arena_ticks
    assert est["robot_ticks"] == 4 * exp.arena_ticks
    assert est["measurement"]["robot_ticks_per_s"] > 0 and est["expected_seconds"] > 0
    text = dry_run(load_experiment("structural"), workers=2, measure_speed=False)
    assert "800,000,000" in text and "3,200,000,000" in text


def test_dry_run_times_a_stage_by_its_busiest_worker():
    """The stage lasts as long as its busiest worker: the default batches even
    out (400 runs on 2 workers: 14 batches of 29 and 28, 200 runs each; 13
    batches of 32 and 16 would give one worker 208), an odd count cannot."""
    from swarmevo.experiment.estimate import _busiest_worker_runs, estimate

    assert _busiest_worker_runs(400, 2) == 200
    assert _busiest_worker_runs(400, 1) == 400
    assert _busiest_worker_runs(160, 2) == 80  # 8 batches of 20
    assert _busiest_worker_runs(20, 2) == 10  # 3, 3, 3, 3, 2, 2, 2, 2
    assert _busiest_worker_runs(3, 2) == 2
    assert _busiest_worker_runs(1, 2) == 1
    exp = load_experiment("structural")
    m = {"robot_ticks_per_s_per_process": 1e6, "robot_ticks_per_s": 2e6, "processes": 2,
         "threads": 1, "batch_arenas": 32, "ticks": 7500, "seconds": 1.0}
    est = estimate(exp, workers=2, measurement=m)
    main = est["stages"][-1]
    assert main["expected_seconds"] == 200 * exp.ticks * 4 / 1e6
    assert est["expected_seconds"] == sum(s["expected_seconds"] for s in est["stages"])


def test_dry_run_measures_worker_processes_together():
    """With two workers the probe runs in two spawned processes at once (they share
    the cores as the run's workers do) and the rate is the sum of theirs."""
    exp = load_experiment("quick", scale=0.01)
    est = dry_run(exp, workers=2, as_dict=True)
    m = est["measurement"]
    assert m["processes"] == 2 and m["threads"] >= 1
    assert m["robot_ticks_per_s"] == pytest.approx(2 * m["robot_ticks_per_s_per_process"])


def test_dry_run_measures_prepared_h_with_an_evolved_population():
    """A prepared H population (which a dry run may not have yet) is stood in for by
    the evolved one of the benchmark in the paper's setting: evolved networks are
    slower than random ones, so random ones would promise too short a run."""
    from swarmevo.experiment.estimate import _measurable

    exp = load_experiment("structural")
    probe = _measurable(exp, 2500)
    pops = {t.network: t.population for t in probe.treatments}
    assert pops["P"] == "random" and pops["H"].endswith("evolved-H.json")
    islands = read_populations(pops["H"], "stand-in")
    assert len(islands) == 4 and all(len(g) == 10 for g, _ in islands)
    small_mu = exp.model_copy(update={"ea": exp.ea.model_copy(update={"mu": 5})})
    assert {t.population for t in _measurable(small_mu, 2500).treatments} == {"random"}
