"""Gene flow (swarmevo.analysis.geneflow): a hand-built lineage gives the spread,
the foreign shares and the genealogy worked out by hand; the report on a real
tiny run has the section, on a folder without the tables it has none."""

import shutil
import warnings

import matplotlib

matplotlib.use("Agg")

import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from swarmevo.analysis import AnalysisWarning, make_report  # noqa: E402
from swarmevo.analysis.geneflow import (  # noqa: E402
    foreign_table,
    genealogy,
    replay_run,
    spread_table,
)
from tests.analysis.synthetic import structural_results  # noqa: E402

# 2 robots, mu = 2, evaluation period 10, windows 10, 30 ticks.
# Founders: robot 0 holds ids [1], [2]; robot 1 holds [3], [4].
# tick 5: exchange: robot 1's serial 1 ([4]) -> robot 0 slot 0 (serial 2),
#                   robot 0's serial 0 ([1]) -> robot 1 slot 1 (serial 2).
# period 0: robot 0's offspring of serial 2 ([4, 5], new id 5) enters slot 1 (serial 3);
#           robot 1's offspring is discarded.
# period 1: robot 1's recombinant of serials 2 and 0 ([1, 3]) enters slot 0 (serial 3).
# tick 25: exchange: robot 1's serial 3 -> robot 0 slot 1 (serial 4),
#                    robot 0's serial 3 -> robot 1 slot 0 (serial 4).
L = [  # robot, event, tick, parents, serial, slot, ids
    (0, 0, 0, [], 0, 0, [1]), (0, 1, 0, [], 1, 1, [2]),
    (1, 2, 0, [], 0, 0, [3]), (1, 3, 0, [], 1, 1, [4]),
    (0, 6, 0, [2], 3, 1, [4, 5]), (1, 7, 0, [0], -1, -1, [3]),
    (1, 8, 10, [2, 0], 3, 0, [1, 3]), (0, 9, 10, [3], -1, -1, [4, 5]),
    (0, 12, 20, [2], -1, -1, [4]), (1, 13, 20, [2], -1, -1, [1]),
]
M = [  # event, tick, origin, destination, origin_serial, serial, slot, ids
    (4, 5, 1, 0, 1, 2, 0, [4]), (5, 5, 0, 1, 0, 2, 1, [1]),
    (10, 25, 1, 0, 3, 4, 1, [1, 3]), (11, 25, 0, 1, 3, 4, 0, [4, 5]),
]


def tables():
    lin = pd.DataFrame(L, columns=["robot", "event", "tick", "parents", "serial", "slot",
                                   "hidden_ids"])
    mig = pd.DataFrame(M, columns=["event", "tick", "origin", "destination", "origin_serial",
                                   "serial", "slot", "hidden_ids"])
    for df in (lin, mig):
        df.insert(0, "replicate", 0)
        df.insert(0, "treatment", "T")
    return lin, mig


def test_replay_spread_foreign_share_and_genealogy():
    lin, mig = tables()
    rp = replay_run(lin.sample(frac=1, random_state=1), mig, 10, 10, 30)  # any row order
    assert rp.stale_origins == 0 and rp.unknown_parents == 0
    assert rp.sample_ticks == [0, 10, 20, 30]
    assert rp.carriers[:, 1:6].tolist() == [[1, 1, 1, 1, 0], [1, 0, 1, 1, 1],
                                            [1, 0, 1, 1, 1], [2, 0, 1, 2, 1]]
    assert rp.foreign.tolist() == [[0, 0], [1, 0.5], [1, 1], [0.5, 0.5]]

    spread = spread_table({("T", 0): rp}, ["T"])
    assert spread["age"].tolist() == [0, 10, 20, 30]
    assert spread["ids"].tolist() == [5, 5, 5, 4]
    assert spread["median"].tolist() == [1, 1, 1, 1.5]
    assert spread["p90"].tolist() == pytest.approx([1, 1, 1, 2])
    assert spread["mean"].tolist() == pytest.approx([1, 0.8, 0.8, 1.25])
    assert spread["surviving"].tolist() == pytest.approx([1, 0.8, 0.8, 0.75])

    foreign = foreign_table({("T", 0): rp}, ["T"])
    assert foreign["tick"].tolist() == [0, 10, 20, 30]
    assert foreign["mean"].tolist() == pytest.approx([0, 0.75, 1, 0.5])

    assert {r: sorted(p.values()) for r, p in enumerate(rp.final)} == \
        {0: [(0, 2), (0, 4)], 1: [(1, 2), (1, 4)]}
    chain = genealogy(rp, (1, 4))
    assert chain["kind"].tolist() == ["immigrant", "offspring", "immigrant", "initial"]
    assert list(zip(chain["robot"], chain["serial"], strict=True)) == \
        [(1, 4), (0, 3), (0, 2), (1, 1)]
    assert chain["tick"].tolist() == [25, 0, 5, 0]
    assert chain["hidden_ids"].tolist() == ["4 5", "4 5", "4", "4"]
    assert chain["home"].tolist() == [1, 1, 1, 1]
    mate = genealogy(rp, (1, 3))
    assert (mate["parent"].iloc[0], mate["mate"].iloc[0]) == (2, 0)


def test_a_migration_of_a_member_that_was_not_there_is_counted():
    lin, mig = tables()
    mig.loc[2, "origin_serial"] = 1  # robot 1's serial 1 had left at tick 5
    assert replay_run(lin, mig, 10, 10, 30).stale_origins == 1


def test_report_without_gene_flow_tables_has_no_section(tmp_path):
    d = tmp_path / "old"
    structural_results(d, replicates=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnalysisWarning)
        out = make_report(d, formats=("png",))
    assert "## Gene flow" not in (out / "report.md").read_text()
    assert not list(out.glob("gene_spread*")) and not (out / "genealogy.csv").exists()


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    from swarmevo.experiment import load_experiment, run_experiment
    from tests.experiment.helpers import write_tiny

    folder = tmp_path_factory.mktemp("flowrun")
    run_experiment(load_experiment(write_tiny(folder, ticks=7500)), folder / "run", workers=1,
                   quiet=True)
    return folder / "run"


def test_report_on_a_real_run_has_the_gene_flow_section(real_run, tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = make_report(real_run, formats=("png",), out_dir=tmp_path / "report")
    assert not [w for w in caught if "gene flow" in str(w.message)]
    text = (out / "report.md").read_text()
    assert "## Gene flow" in text and "Genealogy of the best final genome" in text
    for name in ("gene_spread", "foreign_share", "genealogy"):
        assert (out / f"{name}.png").stat().st_size > 0
        assert len(pd.read_csv(out / f"{name}.csv")) > 0
    chain = pd.read_csv(out / "genealogy.csv")
    assert chain["kind"].iloc[-1] == "initial" and chain["step"].tolist() == \
        list(range(len(chain)))
    spread = pd.read_csv(out / "gene_spread.csv")
    assert set(spread["treatment"]) == {"H-Rec-Struct"}  # P has no hidden neurons
    assert (spread[spread["age"] == 0]["surviving"] == 1).all()


def test_report_reads_the_parts_when_a_combined_table_is_missing(real_run, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(real_run, d)
    (d / "lineage.parquet").unlink()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = make_report(d, formats=("png",))
    assert any("lineage.parquet" in str(w.message) for w in caught)
    assert "## Gene flow" in (out / "report.md").read_text()
