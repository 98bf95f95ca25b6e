"""Checkpoints are data only: a results folder never runs code, and a checkpoint
of another experiment, seed or batch is refused with one line."""

from __future__ import annotations

import io
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from swarmevo.experiment import OutputDirError, load_experiment, run_experiment
from swarmevo.experiment.config import without_added_defaults
from swarmevo.experiment.plan import make_batches, plan_runs
from swarmevo.experiment.storage import ResultsDir, read_checkpoint, write_checkpoint
from swarmevo.experiment.worker import BatchRunner

from .helpers import assert_same_results, write_tiny

SRC = Path(__file__).resolve().parents[2] / "src" / "swarmevo"


class _Evil:
    """A pickle that, when loaded, creates the file ``self.marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ckpt")
    exp = load_experiment(write_tiny(folder, ticks=5000))
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True, batch_size=3)
    return exp, ref, folder


def _stopped(exp, out: Path) -> tuple[ResultsDir, list]:
    """A folder whose first batch stopped after one evaluation (a checkpoint)."""
    results = ResultsDir(out)
    batches = make_batches(plan_runs(exp), 3, "main")
    run_experiment(exp, out, workers=1, quiet=True, batch_size=3)  # plan + config
    (out / "manifest.json").unlink()
    for name in ("windows.parquet", "evaluations.parquet"):
        (out / name).unlink()
    shutil.rmtree(out / "parts")
    shutil.rmtree(out / "populations")
    assert not BatchRunner(exp, batches[0], results).run(should_stop=lambda: True)
    assert results.checkpoint(batches[0].batch_id).exists()
    return results, batches


def test_no_pickle_in_the_package():
    for path in SRC.rglob("*.py"):
        code = [line for line in path.read_text().splitlines()
                if not line.lstrip().startswith("#")]
        assert not any("import pickle" in line or "pickle." in line for line in code), path


def test_a_pickle_in_the_results_folder_never_runs(tiny, tmp_path):
    exp, ref, _ = tiny
    out = tmp_path / "evil"
    results, batches = _stopped(exp, out)
    marker = tmp_path / "pwned"
    evil = pickle.dumps({"format": "swarmevo-batch-checkpoint", "x": _Evil(marker)})
    ck = results.checkpoint(batches[0].batch_id)
    # the old name: never read at all, the batch simply continues from its checkpoint
    (ck.parent / f"{batches[1].batch_id}.pkl").write_bytes(evil)
    (ck.parent / f"{batches[0].batch_id}.pkl").write_bytes(evil)
    # the new name holding a pickle: refused without loading it
    good = ck.read_bytes()
    ck.write_bytes(evil)
    with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used.*delete it"):
        run_experiment(exp, out, workers=1, quiet=True)
    assert not marker.exists()
    # an .npz whose entry is a pickled object array: refused too
    buf = io.BytesIO()
    np.savez(buf, header=np.frombuffer(b"{}", np.uint8),
             a0=np.array([_Evil(marker)], dtype=object))
    ck.write_bytes(buf.getvalue())
    with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used"):
        run_experiment(exp, out, workers=1, quiet=True)
    assert not marker.exists()
    ck.write_bytes(good)
    run_experiment(exp, out, workers=1, quiet=True)
    assert not marker.exists()
    assert_same_results(out, ref)


def test_checkpoint_of_another_seed_or_batch_is_refused(tiny, tmp_path):
    exp, ref, folder = tiny
    out = tmp_path / "a"
    results, batches = _stopped(exp, out)
    ck = results.checkpoint(batches[0].batch_id)
    # a checkpoint copied in from a run with another seed
    other = exp.model_copy(update={"seed": exp.seed + 1})
    other_results, _ = _stopped(other, tmp_path / "b")
    good = ck.read_bytes()
    shutil.copy(other_results.checkpoint(batches[0].batch_id), ck)
    with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used \(written for "
                                             r"another experiment\); delete it"):
        run_experiment(exp, out, workers=1, quiet=True)
    # the checkpoint of batch 0 copied over batch 1's
    ck.write_bytes(good)
    shutil.copy(ck, results.checkpoint(batches[1].batch_id))
    with pytest.raises(OutputDirError, match=r"main-0001\.npz cannot be used \(written for "
                                             r"another batch\)"):
        run_experiment(exp, out, workers=1, quiet=True)
    results.checkpoint(batches[1].batch_id).unlink()
    run_experiment(exp, out, workers=1, quiet=True)
    assert_same_results(out, ref)


def test_damaged_checkpoints_are_one_line(tiny, tmp_path):
    exp, _, _ = tiny
    results, batches = _stopped(exp, tmp_path / "d")
    ck = results.checkpoint(batches[0].batch_id)
    good = ck.read_bytes()
    for damaged in (good[: len(good) // 2], b"", b"PK\x03\x04garbage", good[:100]):
        ck.write_bytes(damaged)
        with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used") as err:
            BatchRunner(exp, batches[0], results)
        assert "\n" not in str(err.value)
    if hasattr(os, "mkfifo"):  # a FIFO would block a reader forever
        ck.unlink()
        os.mkfifo(ck)
        with pytest.raises(OutputDirError, match=r"not a regular file"):
            BatchRunner(exp, batches[0], results)


def test_codec_round_trips_nested_arrays_and_refuses_other_fingerprints(tmp_path):
    path = tmp_path / "c.npz"
    doc = {"a": np.arange(5, dtype=np.int32), "b": [{"c": np.float64(2.5)}, 3, "x", None],
           "d": {"e": np.zeros((2, 3), np.uint64), "f": np.array(["p", "q"])}}
    write_checkpoint(path, doc, {"experiment": "1", "batch": "2"})
    back = read_checkpoint(path, {"experiment": "1", "batch": "2"})
    assert back["a"].dtype == np.int32 and back["a"].tolist() == [0, 1, 2, 3, 4]
    assert isinstance(back["b"][0]["c"], np.float64) and back["b"][1:] == [3, "x", None]
    assert back["d"]["e"].shape == (2, 3) and back["d"]["e"].dtype == np.uint64
    assert back["d"]["f"].tolist() == ["p", "q"]
    from swarmevo.experiment.storage import CheckpointError

    with pytest.raises(CheckpointError, match="another batch"):
        read_checkpoint(path, {"experiment": "1", "batch": "3"})
    with pytest.raises(TypeError):
        write_checkpoint(path, {"x": object()}, {})



def test_tampered_arena_arrays_are_refused(tiny, tmp_path):
    """A checkpoint with the right fingerprints but arrays the compiled kernel cannot
    trust (other shapes, inconsistent packed networks) is refused, not run."""
    exp, _, _ = tiny
    results, batches = _stopped(exp, tmp_path / "t")
    ck = results.checkpoint(batches[0].batch_id)
    runner = BatchRunner(exp, batches[0], results)  # the intact one restores
    fps = runner._fingerprints()
    doc = read_checkpoint(ck, fps)
    good = ck.read_bytes()
    for part, name, value in (
            ("state", "pose", np.zeros((1, 1, 3))),
            ("networks", "node_start", doc["arena"]["networks"]["node_start"] * 2),
            ("networks", "link_src", doc["arena"]["networks"]["link_src"] + 10_000)):
        ck.write_bytes(good)
        bad = read_checkpoint(ck, fps)
        bad["arena"][part][name] = value
        write_checkpoint(ck, bad, fps)
        with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used") as err:
            BatchRunner(exp, batches[0], results)
        assert part != "networks" or "(arena networks are not consistent" in str(err.value)


def test_a_folder_saved_before_robot_contacts_existed_resumes(tiny, tmp_path):
    """arena.robot_contacts came later (config.ADDED_SETTINGS): a folder whose
    experiment.toml lacks it meant "block", and its checkpoints carry the
    fingerprint of a config without it."""
    exp, ref, folder = tiny
    out = tmp_path / "old"
    results, _ = _stopped(exp, out)
    text = results.config.read_text()
    assert text.count('robot_contacts = "block"\n') == 1
    results.config.write_text(text.replace('robot_contacts = "block"\n', ""))
    path = write_tiny(folder, ticks=5000, name="push.toml")
    path.write_text(path.read_text().replace("[arena]\n", '[arena]\nrobot_contacts = "push"\n', 1))
    with pytest.raises(OutputDirError, match=r"'arena.robot_contacts' differs"):
        run_experiment(load_experiment(path), out, workers=1, quiet=True)
    run_experiment(exp, out, workers=1, quiet=True)
    assert_same_results(out, ref)
    assert "robot_contacts" not in without_added_defaults(exp.resolved())["arena"]
    assert without_added_defaults(load_experiment(path).resolved())["arena"][
        "robot_contacts"] == "push"


def test_a_finished_folder_saved_before_the_baseline_algorithms_is_the_same_experiment(
        tiny, tmp_path):
    """The baselines' settings (config.BASELINE_SETTINGS) came later: a saved config
    without them ran the paper's algorithm, so the folder is still this experiment."""
    exp, ref, folder = tiny
    out = tmp_path / "old"
    shutil.copytree(ref, out)
    text = (out / "experiment.toml").read_text()
    lines = [ln for ln in text.splitlines(keepends=True)
             if not ln.startswith(("algorithm = ", "mu1_reevaluation = ", "mu1_sigma_init = ",
                                   "monee_tournament = "))]
    assert len(text.splitlines()) - len(lines) >= 4  # ea's three and each treatment's
    (out / "experiment.toml").write_text("".join(lines))
    summary = run_experiment(exp, out, workers=1, quiet=True)
    assert summary.ran_now == 0 and summary.finished == summary.runs
    assert_same_results(out, ref)
    path = write_tiny(folder, ticks=5000, name="mu1.toml")
    path.write_text(path.read_text().replace('network = "P"', 'network = "P"\nalgorithm = "mu1-online"', 1))
    with pytest.raises(OutputDirError, match=r"algorithm' differs"):
        run_experiment(load_experiment(path), out, workers=1, quiet=True)
