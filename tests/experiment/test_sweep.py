"""Sweeps (docs/spec.md §6): variants, validation, running, resuming, the robustness report."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
from typer.testing import CliRunner

from swarmevo.cli import app
from swarmevo.errors import ConfigError
from swarmevo.experiment.sweep import (
    Sweep,
    estimate_sweeps,
    load_sweeps,
    parse_vary,
    run_sweeps,
    variants,
)
from tests.experiment.helpers import write_tiny


def test_parse_vary_reads_toml_values():
    v = parse_vary(["arena.actuator_noise=0,0.1", "ea.similarity_window=[0.3,0.98],[0.5,1.0]",
                    "ea.survivor_ties=replace", "arena.single_station=false"])
    assert v == {"arena.actuator_noise": [0, 0.1],
                 "ea.similarity_window": [[0.3, 0.98], [0.5, 1.0]],
                 "ea.survivor_ties": ["replace"], "arena.single_station": [False]}
    with pytest.raises(ConfigError, match="KEY=V1"):
        parse_vary(["ea.mu"])


def test_oat_and_grid_variants(tmp_path):
    path = str(write_tiny(tmp_path))
    vary = {"ea.mu": [10, 5], "arena.actuator_noise": [0.0, 0.1]}
    oat = variants(Sweep("s", path, vary, "oat"))
    # the base value of each key (mu 10) is no variant of its own
    assert [v.name for v in oat] == ["base", "ea.mu=5", "arena.actuator_noise=0.0",
                                     "arena.actuator_noise=0.1"]
    assert oat[1].experiment.ea.mu == 5 and oat[3].experiment.arena_config.actuator_noise == 0.1
    grid = variants(Sweep("s", path, vary, "grid"))
    assert len(grid) == 1 + 4  # base + the 2 x 2 combinations (none of them is the base)
    assert "ea.mu=5+arena.actuator_noise=0.1" in [v.name for v in grid]


def test_a_sweep_varies_a_setting_of_a_nested_ea_table(tmp_path):
    path = str(write_tiny(tmp_path))
    grid = variants(Sweep("s", path, {"ea.odneat.population_size": [20, 40],
                                      "ea.odneat.compatibility": [0.3]}, "grid"))
    names = [v.name for v in grid]
    assert names == ["base", "ea.odneat.compatibility=0.3",
                     "ea.odneat.population_size=40+ea.odneat.compatibility=0.3"]
    exp = grid[2].experiment
    assert (exp.ea.odneat.population_size, exp.ea.odneat.compatibility) == (40, 0.3)
    # the rest of the table keeps its values
    assert exp.ea.odneat.maturation == grid[0].experiment.ea.odneat.maturation
    assert load_sweeps(path, vary=["ea.odneat.tabu_size=5"])[0].vary == {
        "ea.odneat.tabu_size": [5]}
    with pytest.raises(ConfigError, match="no setting"):
        variants(Sweep("s", path, {"ea.odneat.no_such_key": [1]}))
    with pytest.raises(ConfigError, match="variant ea.odneat.population_size=0"):
        variants(Sweep("s", path, {"ea.odneat.population_size": [0]}))
    with pytest.raises(ConfigError, match="cannot vary"):
        load_sweeps(path, vary=["ea.a.b.c.d=1"])


def test_bad_sweeps_are_one_line_errors(tmp_path):
    path = str(write_tiny(tmp_path))
    with pytest.raises(ConfigError, match="cannot vary 'seed'"):
        load_sweeps(path, vary=["seed=1,2"])
    with pytest.raises(ConfigError, match="no setting"):
        variants(Sweep("s", path, {"arena.no_such_key": [1]}))
    with pytest.raises(ConfigError, match="variant ea.mu=0"):
        variants(Sweep("s", path, {"ea.mu": [0]}))
    with pytest.raises(ConfigError, match="no preparation"):
        variants(Sweep("s", path, {"preparation.structural": [False]}))
    with pytest.raises(ConfigError, match="design"):
        load_sweeps(path, vary=["ea.mu=5"], design="random")


def test_structural_gets_its_own_preparation_and_assumptions_apply_to_it():
    s = Sweep("s", "structural", {"arena.actuator_noise": [0.0], "preparation.structural": [False]},
              scale=0.01, replicates=2)
    base, noise, prep = variants(s)
    assert base.experiment.preparation is not None
    assert base.experiment.preparation.seed == base.experiment.seed
    assert noise.experiment.arena_config.actuator_noise == 0.0
    assert noise.experiment.preparation.arena_config.actuator_noise == 0.0
    assert all(not t.structural for t in prep.experiment.preparation.treatments)
    assert all(t.structural for t in base.experiment.preparation.treatments)


def test_builtin_assumption_study_covers_every_setting():
    sweeps = load_sweeps("assumptions")
    assert [s.name for s in sweeps] == ["structural", "incremental"]
    assert (sweeps[0].scale, sweeps[0].replicates) == (0.5, 20)
    assert (sweeps[1].scale, sweeps[1].replicates) == (0.2, 20)
    keys = set(sweeps[0].vary)
    for key in ("ea.survivor_ties", "ea.link_pairs", "ea.output_bias", "arena.actuator_noise",
                "arena.sensor_noise", "arena.proximity_range", "arena.charge_range_extra",
                "arena.recharge_rule", "arena.migration_range", "arena.migration_grace",
                "ea.mu", "ea.similarity_window", "preparation.structural",
                "ea.perceptron_links", "ea.migration_timing", "arena.robot_contacts"):
        assert key in keys
    vs = variants(sweeps[0])
    assert len(vs) == 1 + sum(len(v) for v in sweeps[0].vary.values())


def test_sweep_runs_resumes_and_reports(tmp_path):
    path = str(write_tiny(tmp_path, ticks=5000, window=2500))
    out = tmp_path / "sweep"
    runner = CliRunner()
    args = ["sweep", path, "--vary", "ea.survivor_ties=replace", "--replicates", "2",
            "--workers", "1", "--out", str(out), "--quiet"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    record = json.loads((out / "sweep.json").read_text())
    assert [v["name"] for v in record["variants"]] == ["base", "ea.survivor_ties=replace"]
    for v in record["variants"]:
        assert json.loads((out / v["name"] / "manifest.json").read_text())["complete"]
    before = pd.read_parquet(out / "base" / "windows.parquet")
    assert runner.invoke(app, args).exit_code == 0  # resume: nothing to redo
    pd.testing.assert_frame_equal(before, pd.read_parquet(out / "base" / "windows.parquet"))
    other = runner.invoke(app, [*args[:3], "ea.mu=5", *args[4:]])
    assert other.exit_code == 2 and "another sweep" in other.output
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    assert (out / "report" / "report.md").is_file()
    treatments = pd.read_csv(out / "report" / "treatments.csv")
    assert set(treatments["variant"]) == {"base", "ea.survivor_ties=replace"}
    assert treatments["zero_fraction"].between(0, 1).all()


def test_run_sweeps_refuses_an_invalid_variant_before_any_work(tmp_path):
    path = str(write_tiny(tmp_path))
    with pytest.raises(ConfigError):
        run_sweeps([Sweep("s", path, {"ea.mu": [5, 0]})], tmp_path / "out", workers=1,
                   quiet=True, say=lambda _: None)
    assert not (tmp_path / "out").exists()


def test_a_sweep_file_of_two_sweeps_runs_each_in_its_folder_and_reports_both(tmp_path):
    path = write_tiny(tmp_path, ticks=2500, window=2500)
    sweep_file = tmp_path / "study.toml"
    sweep_file.write_text(f"""
[[sweep]]
name = "noise"
experiment = "{path.name}"
replicates = 1
[sweep.vary]
"arena.actuator_noise" = [0.0]

[[sweep]]
name = "ties"
experiment = "{path.name}"
replicates = 1
[sweep.vary]
"ea.survivor_ties" = ["replace"]
""")
    out = tmp_path / "study"
    runner = CliRunner()
    r = runner.invoke(app, ["sweep", str(sweep_file), "--workers", "1", "--out", str(out),
                            "--quiet"])
    assert r.exit_code == 0, r.output
    assert (out / "noise" / "sweep.json").is_file() and (out / "ties" / "sweep.json").is_file()
    assert (out / "noise" / "arena.actuator_noise=0.0" / "manifest.json").is_file()
    bad = runner.invoke(app, ["sweep", str(sweep_file), "--vary", "ea.mu=5"])
    assert bad.exit_code == 2 and "sweep file" in bad.output
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    md = (out / "report" / "report.md").read_text()
    assert "## noise:" in md and "## ties:" in md
    assert (out / "report" / "noise-treatments.csv").is_file()


def test_compacted_variants_keep_what_the_report_reads_and_resume_as_finished(tmp_path):
    path = str(write_tiny(tmp_path, ticks=2500, window=2500))
    out = tmp_path / "sweep"
    runner = CliRunner()
    args = ["sweep", path, "--vary", "ea.survivor_ties=replace", "--replicates", "2",
            "--workers", "1", "--out", str(out), "--quiet"]
    assert runner.invoke(app, args).exit_code == 0  # a full sweep first ...
    full = pd.read_parquet(out / "base" / "windows.parquet")
    assert (out / "base" / "parts").is_dir()
    r = runner.invoke(app, [*args, "--compact"])  # ... compacted when resumed with --compact
    assert r.exit_code == 0, r.output
    for name in ("base", "ea.survivor_ties=replace"):
        left = sorted(p.relative_to(out / name).as_posix()
                      for p in (out / name).rglob("*") if p.is_file())
        # the lock file is no record's to delete
        assert left == [".lock", "compacted.json", "experiment.toml", "manifest.json",
                        "windows.parquet"]
        record = json.loads((out / name / "compacted.json").read_text())
        assert sorted(record["kept"]) == ["experiment.toml", "manifest.json", "windows.parquet"]
    pd.testing.assert_frame_equal(full, pd.read_parquet(out / "base" / "windows.parquet"))
    marker = (out / "base" / "compacted.json").read_bytes()
    sweep = load_sweeps(path, vary=["ea.survivor_ties=replace"], replicates=2)
    est = estimate_sweeps(sweep, measure_speed=False, out=out)
    assert est["sweeps"][0]["finished"] == ["base", "ea.survivor_ties=replace"]
    assert est["robot_ticks_left"] == 0 < est["robot_ticks"]
    assert estimate_sweeps(sweep, measure_speed=False).keys() == {"sweeps", "robot_ticks"}
    r = runner.invoke(app, args)  # resume without --compact: nothing runs again
    assert r.exit_code == 0, r.output
    assert not (out / "base" / "parts").exists()
    assert (out / "base" / "compacted.json").read_bytes() == marker
    assert runner.invoke(app, ["report", str(out)]).exit_code == 0
    claims = pd.read_csv(out / "report" / "claims.csv")
    assert set(claims["variant"]) == {"base", "ea.survivor_ties=replace"}
    # a compacted folder cannot be resumed by `swarmevo run` ...
    r = runner.invoke(app, ["run", path, "--replicates", "2", "--workers", "1",
                            "--out", str(out / "base"), "--quiet"])
    assert r.exit_code == 2 and "compacted" in r.output
    # ... and a kept file that changed is reported, not silently rerun
    kept = (out / "base" / "windows.parquet").read_bytes()
    (out / "base" / "windows.parquet").write_bytes(b"not parquet")
    r = runner.invoke(app, args)
    assert r.exit_code == 2 and "windows.parquet" in r.output and "delete" in r.output
    # ... nor counted as finished by the dry run
    est = estimate_sweeps(sweep, measure_speed=False, out=out)
    assert est["sweeps"][0]["finished"] == ["ea.survivor_ties=replace"]
    (out / "base" / "windows.parquet").write_bytes(kept)
    shutil.rmtree(out / "ea.survivor_ties=replace")  # the dry run counts what is left
    r = runner.invoke(app, [*args[:-1], "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "measuring this machine's speed" in r.stderr  # not silent while it measures
    est = json.loads(r.stdout)
    assert est["sweeps"][0]["finished"] == ["base"]
    assert est["robot_ticks_left"] * 2 == est["robot_ticks"]
    assert est["expected_seconds"] > 0


def test_compaction_keeps_the_prepared_pair_and_refuses_unfinished_folders(tmp_path):
    from swarmevo.errors import OutputDirError
    from swarmevo.experiment.compact import compact
    from swarmevo.experiment.storage import ChangedFileError, ResultsDir

    folder = tmp_path / "v"
    main, prep = ResultsDir(folder), ResultsDir(folder / "preparation")
    sizes = {}
    for results, t in ((main, "P"), (prep, "H")):
        for k, rel in enumerate(results.run_files(t, 0)):
            (results.root / rel).parent.mkdir(parents=True, exist_ok=True)
            (results.root / rel).write_bytes(b"x" * (10 + k))
            sizes[results.rel(results.root / rel)] = 10 + k
        for name in ("experiment.toml", "windows.parquet", "plan.json"):
            (results.root / name).write_text(name)
    for name in ("selection.json", "P.json", "H.json"):
        (prep.prepared / name).parent.mkdir(parents=True, exist_ok=True)
        (prep.prepared / name).write_text(name)
    prep.write_manifest("prep", [("H", 0)], 1)
    main.write_manifest("main", [("P", 0)], 2)  # not finished
    with pytest.raises(OutputDirError, match="not finished"):
        compact(folder)
    assert (folder / "parts").is_dir() and not (folder / "compacted.json").exists()
    main.write_manifest("main", [("P", 0)], 1)
    deleted = sum(sizes.values()) + 2 * len("plan.json")
    assert compact(folder) == deleted
    left = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    assert left == ["compacted.json", "experiment.toml", "manifest.json",
                    "preparation/experiment.toml", "preparation/manifest.json",
                    "preparation/prepared/H.json", "preparation/prepared/P.json",
                    "preparation/prepared/selection.json", "preparation/windows.parquet",
                    "windows.parquet"]
    assert not (folder / "parts").exists() and not (folder / "populations").exists()
    # a compaction cut off before it deleted plan.json: the next one finishes it ...
    (folder / "plan.json").write_text("plan.json")
    assert compact(folder) == len("plan.json") and not (folder / "plan.json").exists()
    # ... but a file there that is not the one listed is not deleted
    (folder / "plan.json").write_text("another plan")
    with pytest.raises(ChangedFileError, match="plan.json"):
        compact(folder)
    assert (folder / "plan.json").read_text() == "another plan"
    marker = json.loads((folder / "compacted.json").read_text())
    for name in ("/etc/hostname", "../v/experiment.toml"):  # a record naming files outside
        for part in ("kept", "pruned"):
            bad = {**marker, part: {**marker[part], name: "0" * 64}}
            (folder / "compacted.json").write_text(json.dumps(bad))
            with pytest.raises(OutputDirError, match="not a usable"):
                compact(folder)


def test_the_sweep_says_the_time_left_after_each_variant_it_ran(tmp_path):
    path = str(write_tiny(tmp_path, ticks=2500, window=2500))
    sweep = [Sweep("s", path, {"ea.mu": [5, 20]}, replicates=1)]
    lines: list[str] = []
    run_sweeps(sweep, tmp_path / "out", workers=1, quiet=True, say=lines.append)
    eta = [i for i, line in enumerate(lines) if "left at this sitting's pace" in line]
    assert len(eta) == 2 and lines[eta[0] - 1].endswith("variant 1/3: base")
    lines.clear()  # a resume that runs nothing has no pace
    run_sweeps(sweep, tmp_path / "out", workers=1, quiet=True, say=lines.append)
    assert lines and not any("left" in line for line in lines)
