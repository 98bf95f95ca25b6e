"""Experiment files: built-ins, scaling, the resolved form and every bad-config message."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import tomli_w

from swarmevo.experiment import ConfigError, MissingPreparedError, list_experiments, load_experiment
from swarmevo.experiment.config import parse_experiment
from swarmevo.experiment.runner import run_experiment

from .helpers import write_tiny


def test_builtins_listed_and_load():
    rows = {r["name"]: r for r in list_experiments()}
    assert set(rows) >= {"prepare", "structural", "incremental", "quick"}
    assert rows["prepare"]["runs"] == 20 and rows["prepare"]["ticks"] == 3_000_000
    assert rows["structural"]["runs"] == 400 and rows["structural"]["ticks"] == 2_000_000
    assert rows["incremental"]["runs"] == 200 and rows["incremental"]["ticks"] == 5_000_000
    for name in rows:
        exp = load_experiment(name)
        assert exp.name == name and exp.scale == (0.5 if name == "quick" else 1.0)


def test_structural_and_incremental_match_spec5():
    s = load_experiment("structural")
    assert [t.name for t in s.treatments] == ["P", "P-Rec", "P-Struct", "P-Rec-Struct", "H",
                                              "H-Rec", "H-Struct", "H-Rec-Struct"]
    assert s.replicates == 50 and s.window_ticks == 100_000
    for t in s.treatments:
        assert t.population == f"prepared:{t.network}"
        assert t.structural == ("Struct" in t.name) and t.recombination == ("Rec" in t.name)
        change, gradual = t.schedule
        assert (change.tick, change.mode) == (0, "red_blinking")
        assert (gradual.start, gradual.end, gradual.mode) == (100_000, 1_000_000, "blue_blinking")
    i = load_experiment("incremental")
    assert [t.name for t in i.treatments] == ["A", "B", "C", "D"]
    assert all(t.network == "H" and t.structural and t.recombination and t.population == "random"
               for t in i.treatments)
    a = i.treatments[0].schedule
    assert (a[1].start, a[1].end, a[2].start, a[2].end) == (1_100_000, 2_000_000, 3_100_000,
                                                             4_000_000)
    assert [(e.tick, e.treatments) for e in i.analysis.endpoints] == [
        (3_000_000, ("A", "B", "C")), (5_000_000, ("A", "B", "C", "D"))]
    p = load_experiment("prepare")
    assert p.select_prepared and p.replicates == 10 and p.ticks == 3_000_000


def test_scale_keeps_evaluation_and_station_timings():
    s = load_experiment("structural", scale=0.01)
    assert (s.ticks, s.window_ticks, s.scale) == (20_000, 1_000, 0.01)
    assert s.ea.evaluation_ticks == 2500
    assert s.arena_config.charge_ticks == 25 and s.arena_config.blink_period == 10
    g = s.treatments[0].schedule[1]
    assert (g.start, g.end) == (1_000, 10_000)
    assert s.analysis.endpoints[0].tick == 20_000
    q = load_experiment("quick", scale=0.5)
    assert q.preparation.ticks == 500_000 and q.preparation.scale == 0.5 and q.scale == 0.25
    twice = load_experiment("structural", scale=0.1)
    from swarmevo.experiment.scaling import scale_experiment

    assert scale_experiment(twice, 0.1).ticks == s.ticks


def test_overrides():
    e = load_experiment("incremental", replicates=3, seed=11)
    assert e.replicates == 3 and e.seed == 11
    q = load_experiment("quick", seed=5)
    assert q.preparation.seed == 5


def test_resolved_round_trip(tmp_path):
    exp = load_experiment(write_tiny(tmp_path))
    text = tomli_w.dumps(exp.resolved())
    data = tomllib.loads(text)
    for key in ("name", "seed", "replicates", "ticks", "window_ticks", "scale", "arena", "ea",
                "treatments", "analysis"):
        assert key in data
    assert data["treatments"][0]["schedule"][1] == {"kind": "change", "tick": 3000,
                                                    "mode": "red_blinking", "station": 2}
    assert "station" not in data["treatments"][0]["schedule"][0]
    again = parse_experiment(data, "resolved")
    assert again.resolved() == exp.resolved()


def _bad(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_experiment(str(path))
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg
    return msg


BASE = """name = "x"
ticks = 5000
{extra}
[[treatments]]
name = "H"
network = "H"
{treatment}
"""


def test_unknown_key(tmp_path):
    msg = _bad(tmp_path, BASE.format(extra="tiks = 3", treatment=""))
    assert "tiks: unknown key" in msg
    msg = _bad(tmp_path, BASE.format(extra="", treatment="colour = 1"))
    assert "treatments[0].colour: unknown key" in msg
    msg = _bad(tmp_path, BASE.format(extra="[arena]\nn_robot = 3", treatment=""))
    assert "arena" in msg and "n_robot" in msg and "unknown key" in msg
    msg = _bad(tmp_path, BASE.format(
        extra="", treatment='schedule = [{kind="change", tick=0, mode="red_shining", x=1}]'))
    assert "treatments[0].schedule[0].x: unknown key" in msg


def test_wrong_type(tmp_path):
    msg = _bad(tmp_path, BASE.format(extra='replicates = "ten"', treatment=""))
    assert "replicates" in msg and "integer" in msg
    msg = _bad(tmp_path, BASE.format(extra="", treatment="structural = 1"))
    assert "treatments[0].structural" in msg
    msg = _bad(tmp_path, BASE.format(extra="", treatment='network = "Q"').replace(
        'network = "H"\n', ""))
    assert "treatments[0].network" in msg


def test_negative_and_impossible_values(tmp_path):
    msg = _bad(tmp_path, BASE.format(extra="", treatment="").replace("ticks = 5000",
                                                                      "ticks = -5"))
    assert "ticks" in msg and "greater than or equal to 1" in msg
    msg = _bad(tmp_path, BASE.format(extra="[ea]\nmu = 0", treatment=""))
    assert "ea.mu" in msg
    msg = _bad(tmp_path, BASE.format(extra="[arena]\nwidth = -2.0", treatment=""))
    assert "width" in msg
    msg = _bad(tmp_path, BASE.format(
        extra="", treatment='schedule = [{kind="gradual", start=10, end=5, mode="red_shining"}]'))
    assert "end (5) is before start (10)" in msg
    msg = _bad(tmp_path, BASE.format(extra="[[analysis.endpoints]]\ntick = 9000", treatment=""))
    assert "after the end" in msg
    msg = _bad(tmp_path, BASE.format(extra="", treatment='population = "prepared:P"'))
    assert "prepared:P" in msg


def test_missing_population_file(tmp_path):
    msg = _bad(tmp_path, BASE.format(extra="", treatment='population = "nowhere.json"'))
    assert "population file" in msg and "nowhere.json" in msg and "not found" in msg


def test_bad_toml_and_missing_file(tmp_path):
    msg = _bad(tmp_path, "name = \n")
    assert "not valid TOML" in msg
    with pytest.raises(ConfigError, match="no such experiment file"):
        load_experiment(str(tmp_path / "absent.toml"))


def test_unknown_experiment_name():
    with pytest.raises(ConfigError) as info:
        load_experiment("structurl")
    assert "unknown experiment 'structurl'" in str(info.value)
    assert "structural" in str(info.value)


def test_bad_overrides():
    with pytest.raises(ConfigError, match="--scale"):
        load_experiment("quick", scale=0.0)
    with pytest.raises(ConfigError, match="--replicates"):
        load_experiment("quick", replicates=0)


def test_missing_prepared_names_the_command(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exp = load_experiment("structural", scale=0.01)
    with pytest.raises(MissingPreparedError) as info:
        run_experiment(exp, tmp_path / "out", quiet=True)
    msg = str(info.value)
    assert "swarmevo run prepare --out" in msg and "--scale 0.01" in msg
    assert not (tmp_path / "out" / "windows.parquet").exists()


def test_station_out_of_range(tmp_path):
    msg = _bad(tmp_path, BASE.format(
        extra="", treatment='schedule = [{kind="change", tick=0, mode="red_shining", station=10}]'))
    assert "treatments[0].schedule[0].station" in msg and "10 stations" in msg


def test_builtin_schedules_are_the_paper_schedules():
    """docs/spec.md §5: the built-in files hold exactly the paper's schedules."""
    from swarmevo.arena.schedule import Change as M
    from swarmevo.arena.schedule import Gradual as G
    from swarmevo.experiment.registry import paper_schedule
    from swarmevo.experiment.worker import arena_schedule

    expected = {
        "preparation": [M(tick=0, mode="red_blinking")],
        "structural": [M(tick=0, mode="red_blinking"),
                       G(start=100_000, end=1_000_000, mode="blue_blinking")],
        "A": [M(tick=0, mode="red_shining"),
              G(start=1_100_000, end=2_000_000, mode="red_blinking"),
              G(start=3_100_000, end=4_000_000, mode="blue_blinking")],
        "B": [M(tick=0, mode="red_shining"), M(tick=1_500_000, mode="red_blinking"),
              M(tick=3_500_000, mode="blue_blinking")],
        "C": [M(tick=0, mode="red_blinking"), M(tick=3_500_000, mode="blue_blinking")],
        "D": [M(tick=0, mode="blue_blinking")],
    }
    for name, entries in expected.items():
        assert paper_schedule(name) == entries
    for t in load_experiment("structural").treatments:
        assert arena_schedule(t) == expected["structural"]
    for t in load_experiment("incremental").treatments:
        assert arena_schedule(t) == expected[t.name]
    for t in load_experiment("prepare").treatments:
        assert arena_schedule(t) == expected["preparation"]


def _population_file(path: Path, network: str, size: int) -> Path:
    import numpy as np

    from swarmevo.algorithms.island import FitnessRecord
    from swarmevo.genome import Genome
    from swarmevo.io import save_population

    rng = np.random.default_rng(0)
    islands = [[(Genome.random(rng, network), FitnessRecord(float(k))) for k in range(size)]
               for _ in range(2)]
    save_population(path, islands)
    return path


def test_population_files(tmp_path):
    good = _population_file(tmp_path / "good.json", "H", 10)
    text = BASE.format(extra="replicates = 1", treatment='population = "good.json"')
    (tmp_path / "ok.toml").write_text(text)
    exp = load_experiment(str(tmp_path / "ok.toml"))
    assert exp.treatments[0].population == str(good.resolve())
    summary = run_experiment(exp, tmp_path / "out", workers=1, quiet=True)
    assert summary.finished == 1
    _population_file(tmp_path / "small.json", "H", 5)
    (tmp_path / "small.toml").write_text(BASE.format(extra="", treatment='population = "small.json"'))
    with pytest.raises(ConfigError, match="has 5 genomes but ea.mu is 10"):
        run_experiment(load_experiment(str(tmp_path / "small.toml")), tmp_path / "o2", quiet=True)
    (tmp_path / "p.toml").write_text(BASE.format(extra="", treatment='population = "good.json"')
                                     .replace('network = "H"', 'network = "P"'))
    with pytest.raises(ConfigError, match="network P but the starting population has hidden"):
        run_experiment(load_experiment(str(tmp_path / "p.toml")), tmp_path / "o3", quiet=True)
    (tmp_path / "junk.json").write_text('{"format": "swarmevo-population", "version": 7}')
    (tmp_path / "j.toml").write_text(BASE.format(extra="", treatment='population = "junk.json"'))
    with pytest.raises(ConfigError, match="junk.json"):
        run_experiment(load_experiment(str(tmp_path / "j.toml")), tmp_path / "o4", quiet=True)


def test_a_cycle_schedule_in_an_experiment_file_scales_and_round_trips(tmp_path):
    from swarmevo.arena.schedule import Cycle
    from swarmevo.experiment.scaling import scale_experiment

    text = write_tiny(tmp_path).read_text()
    path = tmp_path / "cycle.toml"
    cycle = ('schedule = [{ kind = "cycle", start = 0, end = 8_000, period = 2_000, '
             'modes = ["red_shining", "blue_blinking"] }]\n')
    start = text.index("schedule = [\n")  # the first treatment's schedule
    end = text.index("]\n", start) + 2
    path.write_text(text[:start] + cycle + text[end:])
    exp = load_experiment(path)
    (c,) = exp.treatments[0].schedule
    assert isinstance(c, Cycle) and c.switches == 5
    half = scale_experiment(exp, 0.5)
    (h,) = half.treatments[0].schedule
    assert (h.start, h.end, h.period, h.modes) == (0, 4_000, 1_000, c.modes)
    again = load_experiment_from_resolved(tmp_path, exp)
    assert again.treatments[0].schedule == exp.treatments[0].schedule


def load_experiment_from_resolved(tmp_path, exp):
    path = tmp_path / "resolved.toml"
    path.write_text(tomli_w.dumps(exp.resolved()))
    return load_experiment(path)


def test_cli_batch_size_fixes_the_plan_and_a_later_value_is_ignored(tmp_path):
    from typer.testing import CliRunner

    from swarmevo.cli import app

    exp = write_tiny(tmp_path, ticks=2500, window=500)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["run", str(exp), "--quiet", "--workers", "1",
                                 "--batch-size", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    plan = json.loads((out / "plan.json").read_text())
    assert [len(b["runs"]) for b in plan["batches"]] == [1] * 6  # 2 treatments x 3
    r = CliRunner().invoke(app, ["run", str(exp), "--quiet", "--workers", "1",
                                 "--batch-size", "4", "--out", str(out)])
    assert r.exit_code == 0 and json.loads((out / "plan.json").read_text()) == plan
    bad = CliRunner().invoke(app, ["run", str(exp), "--batch-size", "0", "--out", str(out)])
    assert bad.exit_code == 2
