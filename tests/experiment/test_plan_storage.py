"""Seeding plan (keyed streams) and atomic storage."""

from __future__ import annotations

import os

import numpy as np
import pytest

from swarmevo.experiment import load_experiment, storage
from swarmevo.experiment.plan import (
    ARENA,
    ISLAND,
    RunSpec,
    default_batch_sizes,
    make_batches,
    plan_runs,
)

from .helpers import write_tiny


def test_streams_are_keyed_by_run_not_position(tmp_path):
    exp = load_experiment(write_tiny(tmp_path))
    runs = plan_runs(exp)
    assert len(runs) == 6 and runs[0] == RunSpec("main", "H-Rec-Struct", 0)
    a = runs[3].rng(exp.seed, ISLAND, 2).integers(1 << 62)
    # the same run in another batching or another file order gets the same stream
    assert RunSpec("main", runs[3].treatment, runs[3].replicate).rng(
        exp.seed, ISLAND, 2).integers(1 << 62) == a
    draws = {(r.run_id, p, k): r.rng(exp.seed, p, k).integers(1 << 62)
             for r in runs for p in (ARENA, ISLAND) for k in range(4)}
    assert len(set(draws.values())) == len(draws)  # all streams distinct
    prep = RunSpec("preparation", runs[3].treatment, runs[3].replicate)
    assert prep.rng(exp.seed, ISLAND, 2).integers(1 << 62) != a
    assert RunSpec("main", runs[3].treatment, runs[3].replicate).rng(
        exp.seed + 1, ISLAND, 2).integers(1 << 62) != a


def test_batches_cover_runs_once(tmp_path):
    runs = plan_runs(load_experiment(write_tiny(tmp_path)))
    for size in (1, 4, 6, 100):
        batches = make_batches(runs, size, "main")
        assert [r for b in batches for r in b.runs] == runs
        assert len({b.batch_id for b in batches}) == len(batches)


def test_default_batches_even_out_between_workers():
    """As many batches as a multiple of the workers, sizes within one of each other
    (larger first), none over 32, about four per worker, at least one arena per
    kernel thread where runs allow; every run once."""
    assert default_batch_sizes(20, 2, cores=2) == [3] * 4 + [2] * 4
    assert default_batch_sizes(400, 2, cores=2) == [29] * 8 + [28] * 6
    assert default_batch_sizes(200, 2, cores=2) == [25] * 8
    assert default_batch_sizes(400, 1, cores=2) == [31] * 10 + [30] * 3  # one worker: any count
    for n in (0, 1, 2, 3, 7, 20, 33, 100, 399, 400, 1000):
        for workers, cores in ((1, 1), (1, 2), (2, 2), (3, 2), (4, 16)):
            sizes = default_batch_sizes(n, workers, cores)
            assert sum(sizes) == n and all(s >= 1 for s in sizes)
            assert sizes == sorted(sizes, reverse=True) and max(sizes, default=0) <= 32
            if sizes:
                assert max(sizes) - min(sizes) <= 1
            if n >= workers:
                assert len(sizes) % workers == 0 or len(sizes) == n
    runs = [RunSpec("main", "T", k) for k in range(20)]
    batches = make_batches(runs, default_batch_sizes(20, 2, cores=2), "main")
    assert [len(b.runs) for b in batches] == [3] * 4 + [2] * 4
    assert [r for b in batches for r in b.runs] == runs
    with pytest.raises(ValueError, match="cover 4 of 20"):
        make_batches(runs, [2, 2], "main")


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "x.json"
    storage.atomic_write_json(target, {"v": 1})

    def boom(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr("swarmevo.io.files._replace", boom)
    with pytest.raises(OSError):
        storage.atomic_write_json(target, {"v": 2})
    assert target.read_text().strip().replace(" ", "").replace("\n", "") == '{"v":1}'
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # the temporary is gone


def test_clean_temporaries(tmp_path):
    (tmp_path / "sub").mkdir()
    left = tmp_path / "sub" / f".windows.parquet{storage.TMP_MARK}abc"
    left.write_bytes(b"half")
    keep = tmp_path / "sub" / "windows.parquet"
    keep.write_bytes(b"whole")
    assert storage.clean_temporaries(tmp_path) == 1
    assert not left.exists() and keep.exists()


def test_frames_have_the_documented_dtypes():
    df = storage.frame({}, storage.EVALUATION_DTYPES)
    assert list(df.columns) == list(storage.EVALUATION_DTYPES)
    rows = {k: [] for k in storage.WINDOW_DTYPES}
    for k in rows:
        rows[k].append("T" if k == "treatment" else 1)
    df = storage.frame(rows, storage.WINDOW_DTYPES)
    assert all(df[c].dtype == np.int64 for c in df.columns if c != "treatment")
    assert os.fspath(storage.ResultsDir(".").part("T", 3, "windows")).endswith(
        "parts/T/3.windows.parquet")


def _process_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_written_files_follow_the_umask(tmp_path):
    target = tmp_path / "r.json"
    storage.atomic_write_json(target, [1])
    assert target.stat().st_mode & 0o777 == 0o666 & ~_process_umask()


def test_prepared_selection_ignores_a_partial_last_window(tmp_path):
    """docs/spec.md §5: the kept run is the best in its last window (of window_ticks); a run
    whose length is not a whole number of windows ends with a partial window, which
    is no window of the performance measure and must not decide the selection."""
    import json

    import pandas as pd

    from swarmevo.experiment.config import Treatment
    from swarmevo.experiment.populations import select_prepared

    results = storage.ResultsDir(tmp_path)
    rows = []
    # run 0: last full window 10, partial tail 50; run 1: last full window 20, tail 5
    for rep, (full, tail) in enumerate([(10, 50), (20, 5)]):
        rows += [("H", rep, 0, 0, 999, full), ("H", rep, 1, 1000, 1499, tail)]
        storage.atomic_write_json(results.population("H", rep), {"rep": rep})
    df = pd.DataFrame(rows, columns=list(storage.WINDOW_DTYPES))
    storage.atomic_write_parquet(results.windows, storage.frame(df, storage.WINDOW_DTYPES))
    chosen = select_prepared(results, [Treatment(name="H", network="H")], [("H", 0), ("H", 1)],
                             window_ticks=1000)
    assert chosen["H"]["replicate"] == 1 and chosen["H"]["last_window_performance"] == 20
    assert json.loads((tmp_path / "prepared" / "H.json").read_text())["rep"] == 1
