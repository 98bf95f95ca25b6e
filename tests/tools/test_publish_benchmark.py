"""tools/publish_benchmark.py: finished experiments of a benchmark folder are published
compacted, part by part; unfinished ones wait; a published part or record that no
longer matches stops the call before anything is copied."""

from __future__ import annotations

import json
import shutil

import pandas as pd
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


def test_the_same_choice_in_another_order_is_the_same_record(tmp_path):
    """A later `--algorithms` call writes the choice's table in another order: the
    call goes on and keeps the published bytes; another choice is refused."""
    src = _benchmark(tmp_path)
    out = tmp_path / "pub"
    rows = [{"algorithm": "paper", "order": 0, "score": 2.0},
            {"algorithm": "medea", "order": 0, "score": 1.0},
            {"algorithm": "odneat", "order": 0, "score": 3.0}]
    choice = {"seed": 1, "chosen": {"paper": "a", "medea": "b"}, "configurations": rows}
    (src / "tuning" / "choice.json").write_text(json.dumps(choice))
    publish_benchmark(src, out)
    published = (out / "tuning" / "choice.json").read_bytes()
    moved = {"seed": 1, "chosen": {"medea": "b", "paper": "a"},
             "configurations": [rows[0], rows[2], rows[1]]}
    (src / "tuning" / "choice.json").write_text(json.dumps(moved))
    assert publish_benchmark(src, out)["unfinished"] == ["tuning/paper/a=2"]
    assert (out / "tuning" / "choice.json").read_bytes() == published
    for other in ({**moved, "configurations": [rows[0], rows[2], {**rows[1], "score": 9}]},
                  {**moved, "chosen": {"medea": "c", "paper": "a"}},
                  {**moved, "configurations": rows[:2]}, {"seed": 1, "chosen": {}}):
        (src / "tuning" / "choice.json").write_text(json.dumps(other))
        with pytest.raises(SystemExit, match="differs"):
            publish_benchmark(src, out)
    (src / "tuning" / "choice.json").write_text("[not json")
    with pytest.raises(SystemExit, match="differs"):
        publish_benchmark(src, out)


def test_a_published_evaluation_keeps_its_summaries_for_the_report(mini_published, tmp_path):
    """The report of the published (compacted) copy has the gene flow and final genome
    sizes of the full folders, row for row; a copy published before they were kept
    gets them from a report made from the full folders, and only where every row
    is there."""
    from swarmevo.analysis.benchmark import GENE_FLOW_FILE, make_benchmark_report
    from swarmevo.analysis.recovery import FINAL_GENOME_SIZE_FILE
    from swarmevo.experiment.compact import read_record
    from tools.publish_benchmark import add_summaries

    tmp, _ = mini_published
    report = make_benchmark_report(tmp / "run", formats=("png",))
    full = {t: pd.read_csv(report / t) for t in ("gene_flow.csv", "recovery.csv")}
    assert full["gene_flow.csv"]["transfers_per_robot_10k_ticks"].gt(0).all()
    assert full["gene_flow.csv"]["final_foreign_share"].notna().all()  # islands: replayed
    assert full["recovery.csv"]["final_genome_size"].gt(0).all()
    pub = tmp_path / "pub"
    shutil.copytree(tmp / "pub", pub)
    assert not (pub / "evaluation" / "paper-n4" / "evaluations.parquet").exists()
    mine = make_benchmark_report(pub, formats=("png",), out_dir=tmp_path / "report")
    for name, table in full.items():
        pd.testing.assert_frame_equal(pd.read_csv(mine / name), table)
    # as published before: neither file, the record without them
    folder = pub / "evaluation" / "paper-n16"
    files = (GENE_FLOW_FILE, FINAL_GENOME_SIZE_FILE)
    published = {n: (folder / n).read_bytes() for n in files}
    raw = json.loads((folder / "compacted.json").read_text())
    for n in files:
        (folder / n).unlink()
        del raw["kept"][n]
    (folder / "compacted.json").write_text(json.dumps(raw))
    lacking = tmp_path / "lacking"
    lacking.mkdir()
    full["gene_flow.csv"].to_csv(lacking / "gene_flow.csv", index=False)
    rec = full["recovery.csv"]
    rec[~((rec["condition"] == "cyclic") & (rec["replicate"] == 1))].to_csv(
        lacking / "recovery.csv", index=False)
    with pytest.raises(Exception, match="one final genome size per run"):
        add_summaries(pub, lacking)
    assert not any((folder / n).exists() for n in files)
    assert add_summaries(pub, report) == ["evaluation/paper-n16"]
    assert {n: (folder / n).read_bytes() for n in files} == published
    assert read_record(folder)["kept"] == read_record(tmp / "pub" / "evaluation" /
                                                      "paper-n16")["kept"]
    assert add_summaries(pub, report) == []  # nothing left to add
    # a call cut off after writing a file but before the record: the next one finishes it
    (folder / "compacted.json").write_text(json.dumps(raw))
    assert add_summaries(pub, report) == ["evaluation/paper-n16"]
    assert read_record(folder)["kept"] == read_record(tmp / "pub" / "evaluation" /
                                                      "paper-n16")["kept"]
