"""tools/restore_benchmark.py: a published benchmark becomes a run folder that
`swarmevo run benchmark` resumes: published experiments count as finished, an
unpublished one runs again and gives the records the first run gave."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from swarmevo.analysis.benchmark import make_benchmark_report
from swarmevo.experiment.benchmark import run_benchmark
from tools.restore_benchmark import main, restore_benchmark


@pytest.fixture
def published(mini_published):
    return mini_published


def test_a_restored_benchmark_resumes_as_finished(published, tmp_path, monkeypatch):
    tmp, d = published
    monkeypatch.chdir(tmp_path)  # published paths are relative: the plan's come from here
    done = restore_benchmark(tmp / "pub", tmp_path / "again")
    assert done == ["prepare", "tuning/paper/structural_rate=0.05",
                    "tuning/paper/structural_rate=0.2", "evaluation/paper-n4",
                    "evaluation/paper-n16"]
    for name in ("benchmark.json", "tuning/choice.json"):
        assert (tmp_path / "again" / name).read_bytes() == (tmp / "pub" / name).read_bytes()
    lines: list[str] = []
    run_benchmark(d, tmp_path / "again", algorithms=["paper"], workers=1, quiet=True,
                  say=lines.append)
    steps = [s for s in lines if "chosen for" not in s]
    assert len(steps) == 5 and all(s.endswith("(finished)") for s in steps)
    assert not (tmp / "pub" / "evaluation" / "paper-n4" / "parts").exists()  # only read


def test_the_report_reads_a_restored_benchmark(published, tmp_path, monkeypatch):
    # the restored prepared_dir differs from the published one, so the compaction
    # record's digests must be renewed with the manifest's, or the report refuses it
    tmp, _ = published
    monkeypatch.chdir(tmp_path)
    restore_benchmark(tmp / "pub", tmp_path / "again")
    toml = tmp_path / "again" / "evaluation" / "paper-n4" / "experiment.toml"
    assert toml.read_bytes() != (tmp / "pub" / "evaluation" / "paper-n4" /
                                 "experiment.toml").read_bytes()
    make_benchmark_report(tmp_path / "again", formats=("svg",), out_dir=tmp_path / "r1")
    make_benchmark_report(tmp / "pub", formats=("svg",), out_dir=tmp_path / "r2")
    for name in ("performance.csv", "floors.csv", "gene_flow.csv", "recovery.csv"):
        if (tmp_path / "r2" / name).is_file():
            assert (tmp_path / "r1" / name).read_bytes() == (tmp_path / "r2" / name).read_bytes()


def test_an_unpublished_experiment_runs_again_to_the_same_records(published, tmp_path,
                                                                   monkeypatch):
    tmp, d = published
    monkeypatch.chdir(tmp_path)
    pub = tmp_path / "pub"
    shutil.copytree(tmp / "pub", pub)
    shutil.move(pub / "evaluation" / "paper-n16", tmp_path / "aside")
    restore_benchmark(pub, tmp_path / "again")
    lines: list[str] = []
    run_benchmark(d, tmp_path / "again", algorithms=["paper"], workers=1, quiet=True,
                  say=lines.append)
    assert [s for s in lines if "(finished)" not in s and "chosen" not in s] == \
        ["benchmark mini: 5/5 evaluation: paper at 16 robots"]
    mine = pd.read_parquet(tmp_path / "again" / "evaluation" / "paper-n16" / "windows.parquet")
    first = pd.read_parquet(tmp / "run" / "evaluation" / "paper-n16" / "windows.parquet")
    pd.testing.assert_frame_equal(mine, first)


def test_bad_input_is_one_line_and_exit_2(published, tmp_path, capsys):
    tmp, _ = published
    assert main([]) == 2
    assert main([str(tmp_path), str(tmp_path / "x")]) == 2  # no benchmark.json
    assert main([str(tmp / "pub"), str(tmp_path)]) == 2  # exists
    pub = tmp_path / "pub"
    shutil.copytree(tmp / "pub", pub)
    record = json.loads((pub / "benchmark.json").read_text())
    (pub / "benchmark.json").write_text(json.dumps({**record, "scale": 0.5}))
    assert main([str(pub), str(tmp_path / "y")]) == 2  # another plan than this build's
    del record["seeds"]
    (pub / "benchmark.json").write_text(json.dumps(record))
    assert main([str(pub), str(tmp_path / "z")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 5 and all(line.startswith(("usage:", "error:")) for line in err)
    assert "exists" in err[2] and "seeds" in err[4]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pub"]  # nothing left behind
