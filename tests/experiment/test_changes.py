"""The built-in change suite (docs/spec.md §5.5): it runs, and its report measures
the drop and the recovery after every kind of change."""

from __future__ import annotations

import warnings

import pandas as pd

from swarmevo.analysis.report import make_report
from swarmevo.arena.schedule import Change, Cycle, Gradual, Relocate
from swarmevo.experiment import load_experiment
from swarmevo.experiment.runner import run_experiment


def test_the_suite_has_one_treatment_per_kind_of_change():
    exp = load_experiment("changes")
    kinds = {t.name: {type(e) for e in t.schedule} for t in exp.treatments}
    assert kinds == {"sudden": {Change}, "gradual": {Change, Gradual},
                     "cyclic": {Change, Cycle}, "relocation": {Change, Relocate}}
    assert all(t.network == "H" and t.structural and t.recombination for t in exp.treatments)


def test_a_tiny_run_reports_recovery_for_every_treatment(tmp_path):
    exp = load_experiment("changes", scale=0.01, replicates=2)
    run_experiment(exp, tmp_path, workers=1, quiet=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = make_report(tmp_path, formats=("png",))
    rec = pd.read_csv(out / "recovery.csv")
    assert set(rec["treatment"]) == {"sudden", "gradual", "cyclic", "relocation"}
    # the cycle's switches at 10k, 15k, 20k, 25k are four changes of one run
    cyc = rec[(rec["treatment"] == "cyclic") & (rec["replicate"] == 0)]
    assert cyc["change_tick"].tolist() == [10_000, 15_000, 20_000, 25_000]
    moved = rec[rec["treatment"] == "relocation"]
    assert set(moved["change_tick"]) == {15_000} and set(moved["mode"]) == {"relocate"}
    assert rec["final_genome_size"].gt(0).all()
    assert "## Coping with the changes" in (out / "report.md").read_text()
