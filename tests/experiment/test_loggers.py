"""Logger hooks on the runner (swarmevo.experiment.loggers, run_experiment(loggers=...))."""

from __future__ import annotations

import pandas as pd

from swarmevo.experiment.loggers import CSVLogger, Logger
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.runner import run_experiment

TOML = """
name = "hooks"
seed = 5
replicates = 2
ticks = 2000
window_ticks = 1000

[arena]
n_robots = 4

[ea]
evaluation_ticks = 250

[[treatments]]
name = "H"
network = "H"
"""


class Counting(Logger):
    def __init__(self) -> None:
        self.seen: dict[str, list] = {"e": [], "w": [], "m": [], "r": []}

    def evaluation_finished(self, record):
        self.seen["e"].append(record)

    def window_finished(self, record):
        self.seen["w"].append(record)

    def migration(self, record):
        self.seen["m"].append(record)

    def run_finished(self, summary):
        self.seen["r"].append(summary)


def test_the_runner_calls_every_hook_from_the_written_files(tmp_path):
    path = tmp_path / "hooks.toml"
    path.write_text(TOML)
    log, csv = Counting(), CSVLogger(tmp_path / "csv")
    out = tmp_path / "out"
    run_experiment(load_experiment(str(path)), out, workers=1, quiet=True, loggers=[log, csv])
    csv.close()
    windows = pd.read_parquet(out / "windows.parquet")
    evaluations = pd.read_parquet(out / "evaluations.parquet")
    migrations = pd.read_parquet(out / "migrations.parquet")
    assert [(w["replicate"], w["window"]) for w in log.seen["w"]] == \
        list(zip(windows.replicate, windows.window, strict=True))
    assert len(log.seen["e"]) == len(evaluations) > 0
    assert len(log.seen["m"]) == len(migrations)
    assert [(r["treatment"], r["replicate"]) for r in log.seen["r"]] == [("H", 0), ("H", 1)]
    assert len(pd.read_csv(tmp_path / "csv" / "windows.csv")) == len(windows)
    assert len(pd.read_csv(tmp_path / "csv" / "runs.csv")) == 2
