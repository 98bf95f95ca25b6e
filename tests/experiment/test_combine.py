"""Combining as batches finish (docs/design.md "Results", runner._Merge): the
combined tables are the bytes of one full combine of the listed runs' parts,
each part is read once per runner process, and a kill at any point resumes to
the same bytes."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from swarmevo.experiment import load_experiment, run_experiment, storage
from swarmevo.experiment import runner as runner_module
from swarmevo.experiment.loggers import Hooks
from swarmevo.experiment.plan import make_batches, plan_runs
from swarmevo.experiment.storage import TABLES, ResultsDir, atomic_write_parquet, frame

from .helpers import assert_same_results, write_tiny

EVERY_BATCH = 1.0  # COMBINE_SHARE at which every finished batch is written at once
FIRST_AND_LAST = 1e-9  # ... at which only the first and the last batch are


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Six runs of two short evaluation periods each (a checkpoint between them)
    and their reference results (one batch, one process)."""
    folder = tmp_path_factory.mktemp("combine")
    path = write_tiny(folder, ticks=1000, window=250)
    path.write_text(path.read_text().replace("[ea]\n", "[ea]\nevaluation_ticks = 500\n", 1))
    exp = load_experiment(path)
    assert exp.ea.evaluation_ticks == 500
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True, batch_size=6)
    return exp, ref


def _order(exp) -> list[tuple[str, int]]:
    return [(r.treatment, r.replicate) for r in plan_runs(exp)]


def full_combine(root: Path, order: list, scratch: Path) -> dict[str, bytes]:
    """The bytes of each combined table as one combine of the parts of ``order``
    writes them: every part read from its file, concatenated, framed."""
    scratch.mkdir(parents=True, exist_ok=True)
    results, found = ResultsDir(root), {}
    for what, dtypes in TABLES.items():
        parts = [pd.read_parquet(results.part(t, r, what)) for t, r in order]
        df = frame(pd.concat(parts, ignore_index=True) if parts else {}, dtypes)
        atomic_write_parquet(scratch / f"{what}.parquet", df, dtypes)
        found[what] = (scratch / f"{what}.parquet").read_bytes()
    return found


def combined(root: Path) -> dict[str, bytes]:
    return {what: (Path(root) / f"{what}.parquet").read_bytes() for what in TABLES}


def listed(root: Path) -> list[tuple[str, int]]:
    data = json.loads((Path(root) / "manifest.json").read_text())
    return [(r["treatment"], r["replicate"]) for r in data["finished"]]


def assert_consistent(root: Path, order: list, scratch: Path) -> None:
    """The combined tables are one full combine of exactly the runs the
    manifest lists, in plan order, and the files its digests name."""
    names = listed(root)
    assert names == [o for o in order if o in set(names)]
    assert combined(root) == full_combine(root, names, scratch)
    results = ResultsDir(root)
    assert results.combined_intact(names, results.digests())


@pytest.mark.parametrize(("workers", "share"), [(1, EVERY_BATCH), (1, FIRST_AND_LAST), (2, 0.1)])
def test_tables_are_one_full_combine(tiny, tmp_path, monkeypatch, workers, share):
    exp, ref = tiny
    monkeypatch.setattr(storage, "COMBINE_SHARE", share)
    out = tmp_path / "out"
    summary = run_experiment(exp, out, workers=workers, quiet=True, batch_size=1)
    assert summary.finished == summary.ran_now == 6
    assert listed(out) == _order(exp)
    assert_consistent(out, _order(exp), tmp_path / "full")
    assert combined(out) == combined(ref)  # batching and writes change no byte
    assert_same_results(ref, out)
    assert not list((out / "checkpoints").glob("*.npz"))


class _Recorder:
    def __init__(self):
        self.calls = []

    def evaluation_finished(self, record):
        self.calls.append(("evaluation_finished", record))

    def window_finished(self, record):
        self.calls.append(("window_finished", record))

    def migration(self, record):
        self.calls.append(("migration", record))

    def run_finished(self, summary):
        self.calls.append(("run_finished", summary))


def test_each_part_is_read_once(tiny, tmp_path, monkeypatch):
    """Every batch written at once (the most writes): each part is read from its
    file once, by the writes and the loggers together, not once per write."""
    exp, _ = tiny
    monkeypatch.setattr(storage, "COMBINE_SHARE", EVERY_BATCH)
    reads, writes = [], []
    real_read, real_combine = pd.read_parquet, ResultsDir.combine

    def read_parquet(path, *args, **kw):
        if "parts" in Path(path).parts:
            reads.append(Path(path))
        return real_read(path, *args, **kw)

    def combine(self, order):
        writes.append(len(order))
        return real_combine(self, order)

    monkeypatch.setattr(pd, "read_parquet", read_parquet)
    monkeypatch.setattr(ResultsDir, "combine", combine)
    out = tmp_path / "out"
    logger = _Recorder()
    run_experiment(exp, out, workers=1, quiet=True, batch_size=1, loggers=[logger])
    assert writes == [1, 2, 3, 4, 5, 6]
    assert sorted(reads) == sorted({*reads}) and len(reads) == 6 * len(TABLES)
    monkeypatch.setattr(pd, "read_parquet", real_read)
    # the loggers saw what the parts' files hold, batch by batch (here: plan order)
    check, results = _Recorder(), ResultsDir(out)
    hooks = Hooks([check])
    for b in make_batches(plan_runs(exp), 1, "main"):
        for run in b.runs:
            t, r = run.treatment, run.replicate
            for hook, what in (("evaluation_finished", "evaluations"),
                               ("window_finished", "windows"), ("migration", "migrations")):
                for rec in real_read(results.part(t, r, what)).to_dict("records"):
                    hooks.call(hook, rec)
            hooks.call("run_finished", {"treatment": t, "replicate": r, "stage": "main"})
    assert len(check.calls) > 6 and _same_calls(logger.calls, check.calls)


def _same_calls(a, b) -> bool:
    if len(a) != len(b):
        return False
    for (ha, ra), (hb, rb) in zip(a, b, strict=True):
        if ha != hb or ra.keys() != rb.keys():
            return False
        for k in ra:
            x, y = ra[k], rb[k]
            if x != y and not (x != x and y != y):  # NaN mate_similarity of a clone
                return False
    return True


class Killed(BaseException):
    pass


@pytest.mark.parametrize("point", ["combine", "write_manifest"])
def test_kill_while_writing_then_resume(tiny, tmp_path, monkeypatch, point):
    """Only the first and the last batch are written: the five after the first
    are finished, unlisted, and keep their checkpoints. A kill as the last write
    starts (before the tables, or between the tables and the manifest) leaves
    the manifest listing the first run only; the resume redoes the rest from
    their checkpoints and ends with the bytes of one full combine."""
    exp, ref = tiny
    order = _order(exp)
    monkeypatch.setattr(storage, "COMBINE_SHARE", FIRST_AND_LAST)
    real = getattr(ResultsDir, point)
    calls = []

    def dying(self, *args, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise Killed
        return real(self, *args, **kw)

    monkeypatch.setattr(ResultsDir, point, dying)
    out = tmp_path / "out"
    with pytest.raises(Killed):
        run_experiment(exp, out, workers=1, quiet=True, batch_size=1, checkpoint_seconds=0)
    monkeypatch.setattr(ResultsDir, point, real)
    assert listed(out) == order[:1]
    batches = make_batches(plan_runs(exp), 1, "main")
    assert not ResultsDir(out).checkpoint(batches[0].batch_id).exists()
    for b in batches[1:]:  # finished, unlisted: still resumable
        assert ResultsDir(out).checkpoint(b.batch_id).exists()
    if point == "combine":
        assert_consistent(out, order, tmp_path / "listed")
    else:  # the tables already hold every run; the manifest still lists one
        assert combined(out) == full_combine(out, order, tmp_path / "all")
    monkeypatch.setattr(storage, "COMBINE_SHARE", 0.1)
    reads, real_read = [], pd.read_parquet

    def read_parquet(path, *args, **kw):
        if "parts" in Path(path).parts:
            reads.append(Path(path))
        return real_read(path, *args, **kw)

    monkeypatch.setattr(pd, "read_parquet", read_parquet)
    summary = run_experiment(exp, out, workers=1, quiet=True)
    monkeypatch.setattr(pd, "read_parquet", real_read)
    assert summary.ran_now == 5
    assert len(reads) == len(set(reads)) <= 6 * len(TABLES)  # the listed run's too, once
    assert listed(out) == order
    assert_consistent(out, order, tmp_path / "full")
    assert combined(out) == combined(ref)
    assert_same_results(ref, out)
    assert not list((out / "checkpoints").glob("*.npz"))


def test_writes_are_amortised_and_consistent(tiny, tmp_path, monkeypatch):
    """The rule of runner._Merge on a clock the test moves: a write that took
    c seconds makes the next wait c * (1 / storage.COMBINE_SHARE - 1); the last batch
    is written at once; between writes the manifest lists only what the
    tables hold, and unlisted batches keep their checkpoints."""
    exp, ref = tiny
    order = _order(exp)
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    (out / ".lock").unlink(missing_ok=True)
    for what in TABLES:
        (out / f"{what}.parquet").unlink()
    (out / "manifest.json").unlink()
    batches = make_batches(plan_runs(exp), 1, "main")
    results = ResultsDir(out)
    for b in batches:  # each finished batch left a checkpoint before its end
        results.checkpoint(b.batch_id).parent.mkdir(exist_ok=True)
        results.checkpoint(b.batch_id).write_bytes(b"")
    now = [100.0]
    real = ResultsDir.combine

    def combine(self, kept):  # a write takes 2 s of the test's clock
        now[0] += 2.0
        return real(self, kept)

    monkeypatch.setattr(ResultsDir, "combine", combine)
    monkeypatch.setattr(storage, "COMBINE_SHARE", 0.2)  # wait 4x a write
    st = runner_module._Stage(exp, results, "main", None)
    merge = runner_module._Merge(st, order, set(), Hooks(None), clock=lambda: now[0])

    def state():
        return listed(out), [b.batch_id for b in batches
                             if results.checkpoint(b.batch_id).exists()]

    merge.add(batches[0])  # the first write is due at once
    assert state() == (order[:1], [b.batch_id for b in batches[1:]])
    assert_consistent(out, order, tmp_path / "a")
    now[0] += 7.0
    merge.add(batches[1])  # 7 s after a 2 s write: not yet
    merge.poll()
    assert state() == (order[:1], [b.batch_id for b in batches[1:]])
    now[0] += 1.0
    merge.poll()  # 8 s: due, between batches
    assert state() == (order[:2], [b.batch_id for b in batches[2:]])
    assert_consistent(out, order, tmp_path / "b")
    for b in batches[2:5]:
        merge.add(b)
    assert state() == (order[:2], [b.batch_id for b in batches[2:]])
    merge.add(batches[5])  # the last batch: at once
    assert state() == (order, [])
    assert_consistent(out, order, tmp_path / "c")
    assert combined(out) == combined(ref)
    merge.close()  # nothing pending: no write
    assert now[0] == 100.0 + 2 + 8 + 2 + 2  # three writes
