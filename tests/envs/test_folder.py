"""``swarmevo evolve`` as an experiment: folder, replicates, baselines, resume, refusal,
Ctrl-C, Gymnasium adapters, agent groups, logger hooks, the report (swarmevo.envs.folder)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swarmevo.algorithms.island import IslandParams
from swarmevo.envs.folder import evolve_experiment
from swarmevo.envs.online import evolve, frozen_population, random_controllers
from swarmevo.errors import ExperimentInterrupted, OutputDirError, UsageError
from swarmevo.experiment.loggers import CSVLogger, Logger, StdoutLogger
from swarmevo.genome import MutationParams
from tests.envs.tasks import Target, make_gym

TESTS = Path(__file__).resolve().parent
P = IslandParams(mu=3, mutation=MutationParams(network="P"))
ENV = "tests.envs.tasks:Target"


def _same(a, b):
    pd.testing.assert_frame_equal(a.astype({"treatment": object}).reset_index(drop=True),
                                  b.astype({"treatment": object}).reset_index(drop=True))


def _run(out, **kw):
    args = dict(evaluation_steps=5, evaluations=8, seed=7, replicates=2, params=P, quiet=True)
    args.update(kw)
    return evolve_experiment(kw.pop("env", ENV), out, **{k: v for k, v in args.items()
                                                         if k != "env"})


def test_a_folder_holds_settings_seeds_replicates_and_three_arms(tmp_path):
    out = tmp_path / "run"
    summary = _run(out)
    assert summary["finished"] == summary["runs"] == 6 and summary["ran_now"] == 6
    settings = json.loads((out / "evolve.json").read_text())
    assert settings["seeds"] == [7, 8] and settings["replicates"] == 2
    assert settings["arms"] == ["evolution", "random", "frozen"]
    ev = pd.read_parquet(out / "evaluations.parquet")
    assert len(ev) == 6 * 8 * 2
    assert list(ev.drop_duplicates(["treatment", "replicate"])[["treatment", "replicate"]]
                .itertuples(index=False, name=None)) == \
        [("evolution", 0), ("random", 0), ("frozen", 0), ("evolution", 1), ("random", 1),
         ("frozen", 1)]
    for fn, arm in ((evolve, "evolution"), (random_controllers, "random"),
                    (frozen_population, "frozen")):
        direct = fn(Target, evaluation_steps=5, evaluations=8, params=P, seed=8,
                    treatment=arm, replicate=1).evaluations
        got = ev[(ev.treatment == arm) & (ev.replicate == 1)].reset_index(drop=True)
        _same(got, direct)
    assert (out / "populations" / "0.json").is_file() and (out / "populations" / "1.json").is_file()
    frozen = ev[ev.treatment == "frozen"]
    assert frozen.migrations.sum() == 0 and not frozen.recombinant.any()


def test_the_same_command_resumes_and_never_overwrites(tmp_path):
    out = tmp_path / "run"
    _run(out, replicates=1)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    again = _run(out, replicates=1)
    assert again["ran_now"] == 0 and again["finished"] == 3
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    assert after == before
    with pytest.raises(OutputDirError, match="'evaluations' differs") as info:
        _run(out, replicates=1, evaluations=9)
    assert "\n" not in str(info.value)
    with pytest.raises(OutputDirError, match="'seed' differs"):
        _run(out, replicates=1, seed=8)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(OutputDirError, match="not an evolve folder"):
        _run(other)
    assert (other / "notes.txt").read_text() == "mine"


def _stopper(after_calls: int):
    calls = [0]

    def stop() -> bool:
        calls[0] += 1
        return calls[0] > after_calls

    return stop


@pytest.mark.parametrize(("max_steps", "exact"), [(5, True), (7, False)])
def test_a_stop_keeps_a_checkpoint_and_the_rerun_resumes_it(tmp_path, max_steps, exact):
    kw = dict(replicates=1, kwargs={"max_steps": max_steps}, arms=("evolution", "random"),
              checkpoint_seconds=1e-9)
    whole = tmp_path / "whole"
    _run(whole, **kw)
    cut = tmp_path / "cut"
    with pytest.raises(ExperimentInterrupted, match=r"0/2 runs finished.*evolution #0 at "
                       r"evaluation 5 of 8.*run the same command"):
        _run(cut, should_stop=_stopper(4), **kw)
    ckpt = cut / "checkpoints" / "evolution-0.json"
    assert ckpt.is_file() and json.loads(ckpt.read_text())["evaluations_done"] == 5
    _run(cut, **kw)
    assert not ckpt.exists()
    a = pd.read_parquet(whole / "evaluations.parquet")
    b = pd.read_parquet(cut / "evaluations.parquet")
    manifest = json.loads((cut / "manifest.json").read_text())
    assert manifest["resumed"] == {"evolution-0": [{"evaluation": 5, "exact": exact}]}
    if exact:  # the period ended with a reset: the resumed run is the same run
        _same(a, b)
    else:  # the env starts a new episode there: the same up to the checkpoint
        _same(a[a.tick < 25], b[b.tick < 25])
        assert len(a) == len(b)


class _Killed(BaseException):
    pass


def test_the_table_is_written_amortised_each_part_read_once(tmp_path, monkeypatch):
    """With writes due only at the first run and at the end (a share near 0), the
    table and the manifest are written twice, each part is read from its file
    once, and the folder holds the bytes of a write after every run."""
    from swarmevo.envs import folder
    from swarmevo.experiment import storage

    every = tmp_path / "every"
    _run(every)
    monkeypatch.setattr(storage, "COMBINE_SHARE", 1e-12)
    writes, reads = [], []
    real_manifest, real_read = folder._write_manifest, pd.read_parquet

    def write_manifest(out, order, finished, resumed):
        writes.append(len(finished))
        return real_manifest(out, order, finished, resumed)

    def read_parquet(path, *args, **kw):
        if "parts" in Path(path).parts:
            reads.append(Path(path))
        return real_read(path, *args, **kw)

    monkeypatch.setattr(folder, "_write_manifest", write_manifest)
    monkeypatch.setattr(pd, "read_parquet", read_parquet)
    out = tmp_path / "amortised"
    _run(out)
    assert writes == [1, 6]
    assert len(reads) == 6 and len(set(reads)) == 6
    for name in ("evaluations.parquet", "manifest.json"):
        assert (out / name).read_bytes() == (every / name).read_bytes()


def test_a_kill_before_the_last_write_leaves_runs_unlisted_and_the_rerun_redoes_them(
        tmp_path, monkeypatch):
    """Finished but unlisted runs keep their checkpoints; a kill as the last write
    starts leaves the manifest listing the first run only, and the same command
    then ends with the bytes of an uninterrupted folder."""
    from swarmevo.envs import folder
    from swarmevo.experiment import storage

    kw = dict(checkpoint_seconds=1e-9)
    whole = tmp_path / "whole"
    _run(whole, **kw)
    monkeypatch.setattr(storage, "COMBINE_SHARE", 1e-12)
    real_manifest = folder._write_manifest

    def write_manifest(out, order, finished, resumed):
        if len(finished) == len(order):
            raise _Killed
        return real_manifest(out, order, finished, resumed)

    monkeypatch.setattr(folder, "_write_manifest", write_manifest)
    out = tmp_path / "cut"
    with pytest.raises(_Killed):
        _run(out, **kw)
    assert json.loads((out / "manifest.json").read_text())["finished"] == [["evolution", 0]]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == sorted(
        f"{a}-{r}.json" for r in range(2) for a in ("evolution", "random", "frozen")
        if (a, r) != ("evolution", 0))
    monkeypatch.setattr(folder, "_write_manifest", real_manifest)
    again = _run(out, **kw)
    assert again["ran_now"] == 5
    assert not any((out / "checkpoints").iterdir())
    _same(pd.read_parquet(out / "evaluations.parquet"),
          pd.read_parquet(whole / "evaluations.parquet"))


def test_a_damaged_checkpoint_is_one_line(tmp_path):
    out = tmp_path / "run"
    kw = dict(replicates=1, arms=("evolution",), checkpoint_seconds=1e-9)
    with pytest.raises(ExperimentInterrupted):
        _run(out, should_stop=_stopper(4), **kw)
    ckpt = out / "checkpoints" / "evolution-0.json"
    doc = json.loads(ckpt.read_text())
    step = doc["step"]
    doc["step"] = 3
    ckpt.write_text(json.dumps(doc))
    with pytest.raises(OutputDirError, match="unusable checkpoint .*step") as info:
        _run(out, **kw)
    assert "\n" not in str(info.value)
    doc["step"] = step
    doc["islands"][0]["members"][0]["genome"]["weights"] = ["x"]
    ckpt.write_text(json.dumps(doc))
    with pytest.raises(OutputDirError, match="unusable checkpoint"):
        _run(out, **kw)


def _script():
    return [sys.executable, str(Path(sys.executable).parent / "swarmevo")]


def test_ctrl_c_says_what_it_kept_and_the_same_command_resumes(tmp_path):
    out, marker = tmp_path / "run", tmp_path / "stepping"
    args = [*_script(), "evolve", "--env", "tasks:Target", "--kwargs",
            json.dumps({"sleep": 0.02, "marker": str(marker)}), "--evaluation-steps", "5",
            "--evaluations", "30", "--seed", "0", "--mu", "2", "--network", "P",
            "--arms", "evolution", "--out", str(out)]
    proc = subprocess.Popen(args, cwd=TESTS, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 240
    while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert marker.exists(), proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "stopped: 0/1 runs finished, evolution #0 at evaluation" in last, err
    assert "checkpoints" in last and (out / "checkpoints" / "evolution-0.json").is_file()
    args[args.index("--kwargs") + 1] = json.dumps({"sleep": 0.0, "marker": str(marker)})
    # a different env argument is a different run: refused, nothing touched
    again = subprocess.run(args, cwd=TESTS, capture_output=True, text=True, timeout=240)
    assert again.returncode == 2 and "'kwargs.sleep' differs" in again.stderr
    args[args.index("--kwargs") + 1] = json.dumps({"sleep": 0.02, "marker": str(marker)})
    again = subprocess.run(args + ["--quiet"], cwd=TESTS, capture_output=True, text=True,
                           timeout=240)
    assert again.returncode == 0, again.stderr
    assert len(pd.read_parquet(out / "evaluations.parquet")) == 60
    assert not (out / "checkpoints" / "evolution-0.json").exists()


# --------------------------------------------------------------- adapters, groups

def test_a_gymnasium_env_is_one_island_and_copies_migrate_between_them(tmp_path):
    one = evolve(make_gym, evaluation_steps=5, evaluations=6, params=P, seed=1)
    assert one.agents == ["agent_0"] and len(one.evaluations) == 6
    out = tmp_path / "copies"
    _run(out, env="tests.envs.tasks:make_gym", replicates=1, copies=3, arms=("evolution",),
         evaluations=10)
    ev = pd.read_parquet(out / "evaluations.parquet")
    assert sorted(ev.robot.unique()) == [0, 1, 2]
    assert ev.groupby("robot").migrations.max().sum() > 0  # the copies met and migrated
    settings = json.loads((out / "evolve.json").read_text())
    assert settings["copies"] == 3 and settings["meet_every"] == 5
    with pytest.raises(UsageError, match="--copies 2 needs a Gymnasium env"):
        _run(tmp_path / "no", replicates=1, copies=2)


def test_agents_with_other_spaces_are_groups_that_migrate_only_among_themselves(tmp_path):
    from tests.envs.tasks import meet_all

    make = lambda: Target(n=4, sizes=[2, 3, 2, 3])  # noqa: E731
    result = evolve(make, evaluation_steps=5, evaluations=8, params=P, seed=3,
                    encounter=meet_all, grace=0)
    assert [g.members for g in result.groups] == [[0, 2], [1, 3]]
    assert [g.layout.n_inputs for g in result.groups] == [2, 3]
    assert [isl.params.layout.n_inputs for isl in result.islands] == [2, 3, 2, 3]
    from swarmevo.io import genome_from_dict, genome_to_dict

    for isl in result.islands:  # every member still fits its own layout (checked on load)
        for g in isl.population:
            genome_from_dict(genome_to_dict(g), isl.params.layout)
    with pytest.raises(ValueError):  # and would not fit the other group's
        genome_from_dict(genome_to_dict(result.islands[1].population[0]),
                         result.islands[0].params.layout)
    assert min(isl.migrations for isl in result.islands) > 0
    out = tmp_path / "groups"
    _run(out, kwargs={"n": 4, "sizes": [2, 3, 2, 3]}, replicates=1, arms=("evolution",))
    assert sorted(p.name for p in (out / "populations").iterdir()) == ["0.g0.json", "0.g1.json"]


# ----------------------------------------------------------------------- loggers

class Counting(Logger):
    def __init__(self) -> None:
        self.calls: dict[str, list] = {"e": [], "w": [], "m": [], "r": []}

    def evaluation_finished(self, record):
        self.calls["e"].append(record)

    def window_finished(self, record):
        self.calls["w"].append(record)

    def migration(self, record):
        self.calls["m"].append(record)

    def run_finished(self, summary):
        self.calls["r"].append(summary)


def test_logger_hooks_see_every_evaluation_period_migration_and_run(tmp_path, capsys):
    from tests.envs.tasks import meet_all

    log = Counting()
    result = evolve(Target, evaluation_steps=5, evaluations=8, params=P, seed=0,
                    encounter=meet_all, loggers=[log, StdoutLogger()])
    ev = result.evaluations
    assert len(log.calls["e"]) == len(ev) and log.calls["e"][3]["score"] == ev.score[3]
    assert [w["window"] for w in log.calls["w"]] == list(range(8))
    assert log.calls["w"][5]["performance"] == pytest.approx(ev[ev.tick == 25].score.mean())
    assert len(log.calls["m"]) == result.islands[0].migrations > 0
    assert len(log.calls["r"]) == 1 and log.calls["r"][0]["evaluations"] == 8
    assert "window 7" in capsys.readouterr().out
    out = tmp_path / "run"
    csv = CSVLogger(tmp_path / "csv")
    _run(out, replicates=1, loggers=[csv], log=("csv",))
    csv.close()
    for folder in (tmp_path / "csv", out / "logs"):
        windows = pd.read_csv(folder / "windows.csv")
        assert len(windows) == 3 * 8 and set(windows.treatment) == {"evolution", "random",
                                                                     "frozen"}
        assert len(pd.read_csv(folder / "evaluations.csv")) == 3 * 8 * 2
        assert len(pd.read_csv(folder / "runs.csv")) == 3
    with pytest.raises(UsageError, match="not a logger"):
        evolve(Target, evaluation_steps=5, evaluations=1, seed=0, loggers=[object()])


# ------------------------------------------------------------------------ report

def test_report_reads_an_evolve_folder_curves_bands_and_verdicts(tmp_path):
    from typer.testing import CliRunner

    from swarmevo.cli import app

    out = tmp_path / "run"
    _run(out, replicates=3, evaluations=10)
    result = CliRunner().invoke(app, ["report", str(out), "--format", "png"])
    assert result.exit_code == 0, result.output
    report = out / "report"
    assert (report / "curves.png").stat().st_size > 10_000
    text = (report / "report.md").read_text()
    assert "3 replicates (seeds [7, 8, 9])" in text
    assert "against random" in text and "against frozen" in text
    summary = pd.read_csv(report / "summary.csv")
    assert set(summary.arm) == {"evolution", "random", "frozen"}
    assert (summary.ci_low <= summary["mean"]).all() and (summary["mean"] <= summary.ci_high).all()
    assert np.isfinite(summary.ci_low).all()
