"""Shared helpers of the experiment tests: a tiny experiment and result comparison."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

TINY = """
name = "tiny"
description = "test experiment"
seed = 7
replicates = 3
ticks = {ticks}
window_ticks = {window}

[arena]

[ea]

[[treatments]]
name = "H-Rec-Struct"
network = "H"
population = "random"
schedule = [
    {{ kind = "change", tick = 0, mode = "red_shining" }},
    {{ kind = "change", tick = 3000, mode = "red_blinking", station = 2 }},
    {{ kind = "gradual", start = 4000, end = 6000, mode = "blue_blinking" }},
]

[[treatments]]
name = "P"
network = "P"
structural = false
recombination = false
population = "random"
schedule = [{{ kind = "change", tick = 0, mode = "red_shining" }}]
"""


def write_tiny(folder: Path, ticks: int = 7500, window: int = 1000, name: str = "tiny.toml") -> Path:
    path = Path(folder) / name
    path.write_text(TINY.format(ticks=ticks, window=window))
    return path


def read_results(out: Path) -> dict:
    """Everything a run leaves that must be reproducible (not timings or plans)."""
    out = Path(out)
    res = {
        "windows": pd.read_parquet(out / "windows.parquet"),
        "evaluations": pd.read_parquet(out / "evaluations.parquet"),
        "populations": {str(p.relative_to(out)): json.loads(p.read_text())
                        for p in sorted((out / "populations").rglob("*.json"))},
        "finished": json.loads((out / "manifest.json").read_text())["finished"],
    }
    for name in ("lineage", "migrations"):  # gene flow: compared as Arrow tables (list columns)
        res[name] = pq.read_table(out / f"{name}.parquet")
    return res


def assert_same_results(a: Path, b: Path) -> None:
    ra, rb = read_results(a), read_results(b)
    pd.testing.assert_frame_equal(ra["windows"], rb["windows"])
    pd.testing.assert_frame_equal(ra["evaluations"], rb["evaluations"])
    assert ra["populations"].keys() == rb["populations"].keys()
    assert ra["populations"] == rb["populations"]
    assert ra["finished"] == rb["finished"]
    for name in ("lineage", "migrations"):
        assert ra[name].equals(rb[name]), name


def stop_after_one_evaluation(exp, ref: Path, out: Path, batch_size: int = 3,
                              which: tuple[int, ...] = (0,)):
    """``out``: a copy of the finished folder ``ref`` whose batches ``which`` stopped
    after their first evaluation (a checkpoint each) and nothing finished.
    Returns its ResultsDir and the batches."""
    import shutil

    from swarmevo.experiment.plan import make_batches, plan_runs
    from swarmevo.experiment.storage import ResultsDir
    from swarmevo.experiment.worker import BatchRunner

    shutil.copytree(ref, out)
    (out / ".lock").unlink(missing_ok=True)
    (out / "manifest.json").unlink()
    for what in ("windows", "evaluations", "lineage", "migrations"):
        (out / f"{what}.parquet").unlink()
    shutil.rmtree(out / "parts")
    shutil.rmtree(out / "populations")
    results = ResultsDir(out)
    batches = make_batches(plan_runs(exp), batch_size, "main")
    for k in which:
        assert not BatchRunner(exp, batches[k], results).run(should_stop=lambda: True)
    return results, batches


def assert_same_runs(a: Path, b: Path, runs) -> None:
    """The parts and population files of ``runs`` (RunSpecs) are equal in both folders."""
    from swarmevo.experiment.storage import TABLES, ResultsDir

    ra, rb = ResultsDir(a), ResultsDir(b)
    for r in runs:
        for what in TABLES:
            x = pq.read_table(ra.part(r.treatment, r.replicate, what))
            y = pq.read_table(rb.part(r.treatment, r.replicate, what))
            assert x.equals(y), (r, what)
        assert json.loads(ra.population(r.treatment, r.replicate).read_text()) == \
            json.loads(rb.population(r.treatment, r.replicate).read_text())
