"""The runner: identical results for any workers and batching, exact windows, resume."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from swarmevo.experiment import OutputDirError, load_experiment, run_experiment
from swarmevo.experiment.storage import EVALUATION_DTYPES, WINDOW_DTYPES

from .helpers import assert_same_results, write_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny experiment and its reference results (one process, one batch)."""
    folder = tmp_path_factory.mktemp("tiny")
    exp = load_experiment(write_tiny(folder))
    ref = folder / "ref"
    summary = run_experiment(exp, ref, workers=1, quiet=True, batch_size=6)
    assert summary.finished == summary.runs == 6
    return exp, ref


def test_result_files(tiny):
    exp, ref = tiny
    w = pd.read_parquet(ref / "windows.parquet")
    e = pd.read_parquet(ref / "evaluations.parquet")
    assert list(w.columns) == list(WINDOW_DTYPES) and list(e.columns) == list(EVALUATION_DTYPES)
    assert len(w) == 6 * 8  # 7500 ticks in windows of 1000: 7 full and one of 500
    assert len(e) == 6 * 4 * 3  # 3 evaluations of 2500 ticks per robot
    r0 = w[(w.treatment == "P") & (w.replicate == 0)]
    assert r0.tick_first.tolist() == list(range(0, 7500, 1000))
    assert r0.tick_last.tolist() == [*range(999, 7000, 1000), 7499]
    assert sorted(e.tick.unique()) == [0, 2500, 5000]
    assert e[e.treatment == "P"].hidden.eq(0).all() and not e[e.treatment == "P"].recombinant.any()
    assert e[e.recombinant].mate_similarity.notna().all()
    assert e[~e.recombinant].mate_similarity.isna().all()
    # every point dispensed went to a robot's score
    per_run_w = w.groupby(["treatment", "replicate"]).performance.sum()
    per_run_e = e.groupby(["treatment", "replicate"]).score.sum()
    assert np.array_equal(per_run_w.to_numpy(), per_run_e.to_numpy().astype(np.int64))
    manifest = json.loads((ref / "manifest.json").read_text())
    assert manifest["complete"] and len(manifest["finished"]) == 6
    pop = json.loads((ref / "populations" / "H-Rec-Struct" / "0.json").read_text())
    assert pop["format"] == "swarmevo-population" and len(pop["islands"]) == 4
    assert (ref / "experiment.toml").exists()
    # a finished run leaves no checkpoint behind (test_checkpoints_are_removed... below
    # shows they were written)
    assert not (ref / "checkpoints").exists() or not any((ref / "checkpoints").iterdir())


def test_checkpoints_are_written_during_a_run_and_removed_at_its_end(tmp_path):
    from swarmevo.experiment import storage
    from swarmevo.experiment.plan import make_batches, plan_runs
    from swarmevo.experiment.worker import BatchRunner

    exp = load_experiment(write_tiny(tmp_path), replicates=1)
    results = storage.ResultsDir(tmp_path / "out")
    batch = make_batches(plan_runs(exp, "main"), 2, "main")[0]
    runner = BatchRunner(exp, batch, results)
    stops = iter([False, True])
    assert runner.run(should_stop=lambda: next(stops), checkpoint_seconds=1e9) is False
    ckpt = runner.ckpt_path
    assert ckpt.is_file() and ckpt.parent == tmp_path / "out" / "checkpoints"
    assert BatchRunner(exp, batch, results).run(checkpoint_seconds=1e9) is True


def test_batchings_and_workers_give_identical_results(tiny, tmp_path):
    exp, ref = tiny
    run_experiment(exp, tmp_path / "b1", workers=1, quiet=True, batch_size=1)
    assert_same_results(ref, tmp_path / "b1")
    run_experiment(exp, tmp_path / "w2", workers=2, quiet=True)  # 2 processes, many batches
    assert_same_results(ref, tmp_path / "w2")
    assert len(json.loads((tmp_path / "w2" / "plan.json").read_text())["batches"]) > 2


def test_window_size_does_not_change_the_runs(tiny, tmp_path):
    exp, ref = tiny
    exp500 = load_experiment(write_tiny(tmp_path, window=500))
    run_experiment(exp500, tmp_path / "w500", workers=1, quiet=True)
    e_ref = pd.read_parquet(ref / "evaluations.parquet")
    pd.testing.assert_frame_equal(e_ref, pd.read_parquet(tmp_path / "w500" / "evaluations.parquet"))
    w1000 = pd.read_parquet(ref / "windows.parquet")
    w500 = pd.read_parquet(tmp_path / "w500" / "windows.parquet")
    pairs = w500.assign(window=w500.window // 2).groupby(
        ["treatment", "replicate", "window"], sort=False).performance.sum().reset_index()
    assert pairs.performance.tolist() == w1000.performance.tolist()


def test_rerun_resumes_and_skips_finished(tiny, tmp_path):
    exp, ref = tiny
    out = tmp_path / "again"
    run_experiment(exp, out, workers=1, quiet=True, batch_size=2)
    before = (out / "windows.parquet").stat().st_mtime_ns
    summary = run_experiment(exp, out, workers=2, quiet=True)
    assert summary.ran_now == 0 and summary.finished == 6
    assert (out / "windows.parquet").stat().st_mtime_ns == before
    assert_same_results(ref, out)


def test_output_folder_of_another_experiment(tiny, tmp_path):
    exp, ref = tiny
    other = load_experiment(write_tiny(tmp_path), seed=99)
    with pytest.raises(OutputDirError, match="'seed' differs"):
        run_experiment(other, ref, quiet=True)


def test_one_run_per_folder(tiny, tmp_path):
    import fcntl

    exp, _ = tiny
    out = tmp_path / "busy"
    out.mkdir()
    with open(out / ".lock", "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(OutputDirError, match="another swarmevo run is using"):
            run_experiment(exp, out, quiet=True)


def test_unusable_checkpoint_is_a_clear_error(tiny, tmp_path):
    exp, _ = tiny
    out = tmp_path / "bad-ckpt"
    run_experiment(exp, out, workers=1, quiet=True, batch_size=3, checkpoint_seconds=0)
    (out / "manifest.json").unlink()  # pretend batch 0 never finished
    (out / "checkpoints").mkdir(exist_ok=True)
    (out / "checkpoints" / "main-0000.npz").write_bytes(b"not a pickle")
    with pytest.raises(OutputDirError, match="main-0000.npz cannot be used"):
        run_experiment(exp, out, workers=1, quiet=True)


def test_crash_between_manifest_and_combine_of_the_last_batch(tiny, tmp_path, monkeypatch):
    """A kill after the last batch finished but before the combined files are
    rewritten must not leave windows/evaluations.parquet without that batch's
    runs while the manifest says the experiment is complete."""
    from swarmevo.experiment.storage import ResultsDir

    exp, ref = tiny
    out = tmp_path / "crash-combine"
    real = ResultsDir.combine
    calls = []

    class Killed(BaseException):
        pass

    def combine(self, order):
        calls.append(len(order))
        if len(calls) == 2:  # the last batch's merge: die before writing anything
            raise Killed
        return real(self, order)

    monkeypatch.setattr(ResultsDir, "combine", combine)
    with pytest.raises(Killed):
        run_experiment(exp, out, workers=1, quiet=True, batch_size=3)
    monkeypatch.setattr(ResultsDir, "combine", real)
    run_experiment(exp, out, workers=1, quiet=True)
    assert_same_results(ref, out)
