"""docs/spec.md §3.6-§3.9: the benchmark's algorithms in the experiment runner (treatment key
``algorithm``): config rules, scripted outcomes through the runner, gene-flow
tables a replay accepts, checkpoints that resume bit-identically."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from swarmevo.experiment import ConfigError, load_experiment, run_experiment
from swarmevo.experiment.config import parse_experiment
from tests.experiment.helpers import assert_same_results, read_results

BASE = """
name = "baselines"
seed = 11
replicates = 2
ticks = {ticks}
window_ticks = 2500

[arena]
n_robots = {robots}

[ea]
evaluation_ticks = 500

[ea.odneat]
energy_cost = 0.2
maturation = 1000

# every algorithm's period 500 ticks: one batch may hold them all
[ea.medea]
lifetime = 500

[ea.monee]
lifetime = 400
egg_ticks = 100

[[treatments]]
name = "paper"
network = "H"

[[treatments]]
name = "mu1"
network = "H"
structural = false
algorithm = "mu1-online"

[[treatments]]
name = "medea"
network = "H"
algorithm = "medea"

[[treatments]]
name = "monee"
network = "P"
structural = false
algorithm = "monee"

[[treatments]]
name = "odneat"
network = "H"
algorithm = "odneat"
"""


def experiment(tmp_path, ticks=5000, robots=4, extra=""):
    path = tmp_path / "exp.toml"
    path.write_text(BASE.format(ticks=ticks, robots=robots) + extra)
    return load_experiment(str(path))


def _data(**treatment):
    return {"name": "x", "ticks": 1000, "treatments": [{"name": "t", "network": "H",
                                                        **treatment}]}


def test_algorithm_key_is_checked():
    with pytest.raises(ConfigError, match="algorithm"):
        parse_experiment(_data(algorithm="neat"), "x.toml")
    with pytest.raises(ConfigError, match="structural = false"):
        parse_experiment(_data(algorithm="mu1-online"), "x.toml")
    with pytest.raises(ConfigError, match="population"):
        parse_experiment(_data(algorithm="mu1-online", structural=False,
                               population="prepared:H"), "x.toml")
    with pytest.raises(ConfigError, match=r"ea\.odneat\.population_size .* at least ea\.mu"):
        parse_experiment({**_data(algorithm="odneat"), "ea": {"odneat": {"population_size": 5}}},
                         "x.toml")
    with pytest.raises(ConfigError, match=r"ea\.odneat\.energy: unknown key"):
        parse_experiment({**_data(algorithm="odneat"), "ea": {"odneat": {"energy": 5}}},
                         "x.toml")
    with pytest.raises(ConfigError, match=r"ea\.odneat\.compatibility"):
        parse_experiment({**_data(), "ea": {"odneat": {"compatibility": 2.0}}}, "x.toml")
    # a small odNEAT population is fine for treatments that do not run odNEAT
    parse_experiment({**_data(), "ea": {"odneat": {"population_size": 5}}}, "x.toml")
    exp = parse_experiment(_data(algorithm="monee"), "x.toml")
    assert exp.treatments[0].algorithm == "monee"
    assert exp.resolved()["treatments"][0]["algorithm"] == "monee"
    assert parse_experiment(_data(), "x.toml").treatments[0].algorithm == "paper"


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("baselines")
    out = tmp / "out"
    run_experiment(experiment(tmp), out, workers=1, quiet=True)
    return out, read_results(out)


def test_every_algorithm_runs_and_records_its_evaluations(finished):
    _, res = finished
    ev = res["evaluations"]
    # 4 robots x 10 evaluation periods x 2 replicates per treatment
    assert ev.groupby("treatment").size().to_dict() == {t: 80 for t in
                                                        ("medea", "monee", "mu1", "odneat",
                                                         "paper")}
    mu1 = ev[ev["treatment"] == "mu1"]
    # (mu+1)-online: one fixed topology per robot, never a migration
    assert (mu1.groupby(["replicate", "robot"])["genome_size"].nunique() == 1).all()
    assert (mu1["migrations"] == 0).all() and mu1["mate_similarity"].isna().all()
    monee = ev[ev["treatment"] == "monee"]
    assert (monee["hidden"] == 0).all()  # P networks stay perceptrons
    for t in ("medea", "monee"):  # migrations count adoptions: never decreasing per robot
        g = ev[ev["treatment"] == t].sort_values("tick").groupby(["replicate", "robot"])
        assert g["migrations"].apply(lambda s: bool((np.diff(s) >= 0).all())).all()


def test_medea_adoptions_are_migration_rows_the_replay_accepts(finished):
    from swarmevo.analysis.geneflow import replay_run

    _, res = finished
    mig = res["migrations"].to_pandas()
    lin = res["lineage"].to_pandas()
    ad = mig[mig["treatment"].isin(["medea", "monee"])]
    assert len(ad) > 0 and (ad["slot"] == 0).all() and (ad["serial"] >= 1).all()
    assert ((ad["tick"] + 1) % 500 == 0).all()  # at the last tick of a lifetime
    assert (ad["origin"] != ad["destination"]).all()
    assert not len(mig[mig["treatment"] == "mu1"])
    for (t, r), rows in lin.groupby(["treatment", "replicate"]):
        m = mig[(mig["treatment"] == t) & (mig["replicate"] == r)]
        rp = replay_run(rows, m, 500, 2500, 5000)
        assert rp.stale_origins == 0 and rp.unknown_parents == 0, (t, r)
        if t in ("medea", "monee"):
            assert all(len(p) <= 1 for p in rp.final)  # one active genome or none


def test_odneat_lifetimes_and_exchanges_are_rows_the_replay_accepts(finished):
    from swarmevo.analysis.geneflow import replay_run

    _, res = finished
    lin = res["lineage"].to_pandas()
    mig = res["migrations"].to_pandas()
    ev = res["evaluations"]
    od_lin = lin[(lin["treatment"] == "odneat") & (lin["parents"].map(len) > 0)]
    od_mig = mig[mig["treatment"] == "odneat"]
    # a controller is one lineage row when its lifetime ends, after at least its
    # maturation (2 periods): fewer rows than evaluation periods
    od_ev = ev[ev["treatment"] == "odneat"]
    assert 0 < len(od_lin) <= len(od_ev) // 2
    assert ((od_lin["tick"] + 500) % 500 == 0).all() and (od_lin["tick"] >= 500).all()
    # every offer is a row: accepted ones got a slot and a serial, refused ones -1
    assert len(od_mig) > 0 and (od_mig["origin"] != od_mig["destination"]).all()
    assert ((od_mig["slot"] >= 0) == (od_mig["serial"] >= 0)).all()
    accepted = od_mig[od_mig["serial"] >= 0].groupby(["replicate", "destination"]).size()
    last = od_ev.sort_values("tick").groupby(["replicate", "robot"])["migrations"].last()
    assert (last.reindex(accepted.index) == accepted).all()
    for r in (0, 1):
        rp = replay_run(lin[(lin["treatment"] == "odneat") & (lin["replicate"] == r)],
                        od_mig[od_mig["replicate"] == r], 500, 2500, 5000)
        assert rp.stale_origins == 0 and rp.unknown_parents == 0
        assert all(10 <= len(p) <= 20 for p in rp.final)  # mu to population_size


def test_final_populations_hold_each_algorithms_members(finished):
    _, res = finished
    pops = res["populations"]
    mu1 = pops["populations/mu1/0.json"]["islands"]
    assert [len(i) for i in mu1] == [10] * 4
    medea = pops["populations/medea/0.json"]["islands"]
    assert all(len(i) <= 1 for i in medea)


def test_medea_robot_alone_goes_inactive_and_stands(tmp_path):
    # one robot meets nobody: after its first lifetime it runs the empty genome
    exp = experiment(tmp_path, ticks=2000, robots=1)
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, quiet=True)
    ev = pd.read_parquet(out / "evaluations.parquet")
    for t in ("medea", "monee"):
        e = ev[ev["treatment"] == t].sort_values("tick")
        assert e.groupby("replicate").head(1)["genome_size"].gt(0).all()
        assert (e[e["tick"] > 0]["genome_size"] == 0).all()
    lin = pd.read_parquet(out / "lineage.parquet")
    gone = lin[(lin["treatment"] == "medea") & (lin["serial"] == -1)]
    assert len(gone) == 2 and (gone["slot"] == 0).all()  # one per replicate, then nothing


def test_baselines_resume_bit_identically(tmp_path, finished):
    import shutil

    from swarmevo.experiment.plan import make_batches, plan_runs
    from swarmevo.experiment.storage import ResultsDir
    from swarmevo.experiment.worker import BatchRunner

    ref, _ = finished
    exp = experiment(tmp_path)
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, quiet=True, batch_size=10)  # plan + config
    (out / "manifest.json").unlink()
    for name in ("windows", "evaluations", "lineage", "migrations"):
        (out / f"{name}.parquet").unlink()
    shutil.rmtree(out / "parts")
    shutil.rmtree(out / "populations")
    results = ResultsDir(out)
    batch = make_batches(plan_runs(exp), 10, "main")[0]
    periods = iter(range(100))
    assert not BatchRunner(exp, batch, results).run(should_stop=lambda: next(periods) == 8)
    assert results.checkpoint(batch.batch_id).exists()
    # the restored batch holds robots of every algorithm, from their own documents
    restored = BatchRunner(exp, batch, results)
    kinds = {type(run[0]).__name__ for run in restored.islands}
    assert kinds == {"Island", "Mu1Online", "MedeaRobot", "OdneatRobot"}
    # and odNEAT's recombinants so far, rows with the parents' similarity
    od = [rows.tables()["evaluations"] for t, rows in zip(restored.treatments, restored.rows,
                                                           strict=True) if t.name == "odneat"]
    assert any(any(ev["recombinant"]) for ev in od)
    run_experiment(exp, out, workers=1, quiet=True, batch_size=10)
    assert_same_results(ref, out)


@pytest.mark.filterwarnings("ignore::swarmevo.analysis.load.AnalysisWarning")
def test_report_puts_the_algorithms_side_by_side(finished, tmp_path):
    from scipy import stats

    from swarmevo.analysis.report import make_report

    out, _ = finished
    report = make_report(out, formats=("png",), out_dir=tmp_path / "report")
    text = (report / "report.md").read_text()
    assert "## Algorithms side by side" in text
    table = pd.read_csv(report / "algorithms.csv")
    assert list(table["algorithm"]) == ["paper", "mu1-online", "medea", "monee", "odneat"]
    assert table["z_vs_paper"].isna().tolist() == [True, False, False, False, False]
    # the medians and the rank-sum p are those of the last full windows themselves
    w = pd.read_parquet(out / "windows.parquet")
    last = w[w["window"] == w["window"].max()]
    for row in table.itertuples():
        mine = last[last["treatment"] == row.treatment]["performance"]
        assert row.median_last_window == pytest.approx(mine.median())
        if row.algorithm != "paper":
            paper = last[last["treatment"] == "paper"]["performance"]
            if np.ptp(np.concatenate([mine, paper])) > 0:
                p = stats.mannwhitneyu(mine, paper, method="asymptotic").pvalue
                assert row.p_vs_paper == pytest.approx(p)
    kw = pd.read_csv(report / "algorithm_tests.csv")
    assert len(kw) == 1 and kw["treatments"].iloc[0] == 5


def test_hostile_odneat_settings_are_one_line_errors_or_valid():
    import math

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from swarmevo.algorithms.settings import OdneatSettings

    values = st.one_of(st.sampled_from([0, -1, 2**63, 10**400, math.inf, -math.inf, math.nan,
                                        1e308, True, "", None, [], {}]),
                       st.integers(), st.floats(allow_nan=True, allow_infinity=True))

    @settings(max_examples=200, deadline=None)
    @given(st.sampled_from(sorted(OdneatSettings.model_fields)), values)
    def check(key, value):
        data = {**_data(algorithm="odneat"), "ea": {"odneat": {key: value}}}
        try:
            exp = parse_experiment(data, "x.toml")
        except ConfigError as err:
            text = str(err)
            assert text.startswith("x.toml: ") and "\n" not in text
            assert "ea.odneat." in text and key in text  # the key the user wrote
        else:
            exp.ea.odneat_params("H", True, True)  # valid settings make valid params

    check()
