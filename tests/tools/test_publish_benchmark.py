"""tools/publish_benchmark.py: finished experiments of a benchmark folder are published
compacted, part by part; unfinished ones wait; a published part or record that no
longer matches stops the call before anything is copied."""

from __future__ import annotations

import json

import pytest

from swarmevo.experiment.compact import check_compacted
from swarmevo.experiment.storage import file_digest
from tools.publish_benchmark import experiments, publish_benchmark


def _experiment(d, complete=True, pairs=False):
    (d / "parts").mkdir(parents=True)
    (d / "experiment.toml").write_text('name = "x"\nprepared_dir = "/abs/runs/b/prepare"\n')
    (d / "windows.parquet").write_bytes(b"windows " + d.name.encode())
    (d / "parts" / "t.0.evaluations.parquet").write_bytes(b"a part")
    names = ["experiment.toml", "windows.parquet", "parts/t.0.evaluations.parquet"]
    if pairs:
        for sub in ("prepared", "prepared/pair-1"):
            (d / sub).mkdir(parents=True)
            (d / sub / "H.json").write_text("{}")
        names.append("prepared/H.json")
    files = {n: file_digest(d / n) for n in names}
    (d / "manifest.json").write_text(json.dumps({"format": "swarmevo-manifest", "version": 2,
                                                 "complete": complete, "files": files}))


def _benchmark(root):
    src = root / "bench"
    src.mkdir()
    (src / "benchmark.json").write_text('{"format": "swarmevo-benchmark"}')
    _experiment(src / "prepare", pairs=True)
    _experiment(src / "tuning" / "paper" / "a=1")
    _experiment(src / "tuning" / "paper" / "a=2", complete=False)
    return src


def test_finished_parts_are_published_and_the_rest_on_a_later_call(tmp_path):
    src = _benchmark(tmp_path)
    out = tmp_path / "pub"
    assert [p.as_posix() for p in experiments(src)] == ["prepare", "tuning/paper/a=1",
                                                        "tuning/paper/a=2"]
    first = publish_benchmark(src, out)
    assert first["published"] == ["prepare", "tuning/paper/a=1", "benchmark.json"]
    assert first["unfinished"] == ["tuning/paper/a=2"]
    assert not (out / "tuning/paper/a=2").exists()
    assert {"prepared/H.json", "prepared/pair-1/H.json"} <= set(check_compacted(out / "prepare"))
    assert not (out / "prepare/parts").exists()
    assert 'prepared_dir = "runs/bench/prepare"' in (out / "tuning/paper/a=1/experiment.toml"
                                                    ).read_text()
    assert 'prepared_dir = "runs/prepare"' in (out / "prepare/experiment.toml").read_text()
    # the tuning finishes and chooses: the next call adds that, nothing else changes
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    d = src / "tuning" / "paper" / "a=2"
    m = json.loads((d / "manifest.json").read_text())
    (d / "manifest.json").write_text(json.dumps({**m, "complete": True}))
    (src / "tuning" / "choice.json").write_text('{"chosen": {}}')
    second = publish_benchmark(src, out)
    assert second["published"] == ["tuning/paper/a=2", "tuning/choice.json"]
    assert second["there"] == ["prepare", "tuning/paper/a=1"]
    assert all(p.read_bytes() == b for p, b in before.items())


def test_a_changed_published_part_or_another_benchmark_is_refused(tmp_path):
    src = _benchmark(tmp_path)
    out = tmp_path / "pub"
    publish_benchmark(src, out)
    (out / "tuning/paper/a=1/windows.parquet").write_bytes(b"edited")
    with pytest.raises(Exception, match="changed since"):
        publish_benchmark(src, out)
    (src / "benchmark.json").write_text('{"format": "swarmevo-benchmark", "other": 1}')
    with pytest.raises(SystemExit, match="differs"):
        publish_benchmark(src, out)
    with pytest.raises(SystemExit, match="no benchmark.json"):
        publish_benchmark(tmp_path / "pub" / "prepare", tmp_path / "x")
