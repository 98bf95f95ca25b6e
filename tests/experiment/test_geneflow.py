"""Gene-flow records of the runner: lineage.parquet and migrations.parquet.

Their schema, their agreement with the evaluations and the final populations,
the migration invariant (an emigrant is a member of its island when it is
sent) and resume: a run stopped after every evaluation and resumed each time
gives the same tables bit for bit."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from swarmevo.experiment import load_experiment, run_experiment
from swarmevo.experiment.plan import make_batches, plan_runs
from swarmevo.experiment.populations import read_populations
from swarmevo.experiment.storage import LINEAGE_DTYPES, MIGRATION_DTYPES, ResultsDir
from swarmevo.experiment.worker import BatchRunner

from .helpers import assert_same_results, write_tiny

MU = 10


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("geneflow")
    exp = load_experiment(write_tiny(folder, ticks=7500))
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True)
    return exp, ref


def test_tables_and_their_schema(tiny):
    _, ref = tiny
    for name, dtypes in (("lineage", LINEAGE_DTYPES), ("migrations", MIGRATION_DTYPES)):
        table = pq.read_table(ref / f"{name}.parquet")
        assert table.column_names == list(dtypes)
        assert table.schema.field("hidden_ids").type == pa.list_(pa.int64())
        assert table.num_rows > 0
        parts = sorted((ref / "parts").glob(f"*/*.{name}.parquet"))
        assert len(parts) == 6 and sum(pq.read_metadata(p).num_rows for p in parts) == \
            table.num_rows
    assert pq.read_table(ref / "lineage.parquet").schema.field("parents").type == \
        pa.list_(pa.int64())


def test_lineage_matches_the_evaluations(tiny):
    _, ref = tiny
    lin = pd.read_parquet(ref / "lineage.parquet")
    ev = pd.read_parquet(ref / "evaluations.parquet")
    founders = lin[lin["parents"].map(len) == 0]
    assert len(founders) == 6 * 4 * MU  # 6 runs, 4 robots, mu members each
    assert (founders["serial"] == founders["slot"]).all()
    off = lin[lin["parents"].map(len) > 0].reset_index(drop=True)
    assert len(off) == len(ev)
    keys = ["treatment", "replicate", "robot", "tick"]
    both = ev.merge(off, on=keys, validate="one_to_one")
    assert (both["hidden"] == both["hidden_ids"].map(len)).all()
    assert ((both["parents"].map(len) == 2) == both["recombinant"]).all()
    entered = both["serial"] >= 0
    assert ((both["slot"] >= 0) == entered).all() and entered.any() and (~entered).any()
    for _, run in lin.groupby(["treatment", "replicate"]):
        for _, robot in run.groupby("robot"):
            got = robot["serial"][robot["serial"] >= 0].tolist()
            assert len(set(got)) == len(got)


def _exchanges(mig: pd.DataFrame):
    """The migration rows in pairs: the two halves of one exchange."""
    rows = mig.sort_values("event").to_dict("records")
    assert len(rows) % 2 == 0
    for a, b in zip(rows[::2], rows[1::2], strict=True):
        assert b["event"] == a["event"] + 1 and a["tick"] == b["tick"]
        assert (a["origin"], a["destination"]) == (b["destination"], b["origin"])
        yield a, b


def test_every_emigrant_was_a_member_and_final_populations_match(tiny):
    _, ref = tiny
    lin = pd.read_parquet(ref / "lineage.parquet")
    mig = pd.read_parquet(ref / "migrations.parquet")
    assert len(mig) > 0
    for (t, r), run in lin.groupby(["treatment", "replicate"]):
        runmig = mig[(mig["treatment"] == t) & (mig["replicate"] == r)]
        pop = {robot: {} for robot in range(4)}   # robot -> slot -> (serial, ids)
        events = [("L", e) for e in run.to_dict("records")]
        pairs = {a["event"]: (a, b) for a, b in _exchanges(runmig)}
        events += [("M", p) for p in pairs.values()]
        events.sort(key=lambda e: e[1]["event"] if e[0] == "L" else e[1][0]["event"])
        seen = 0
        for kind, e in events:
            if kind == "L":
                if e["serial"] >= 0:
                    pop[e["robot"]][e["slot"]] = (e["serial"], list(e["hidden_ids"]))
                continue
            for half in e:  # both emigrants are members when the encounter happens
                members = {s: ids for s, ids in pop[half["origin"]].values()}
                assert half["origin_serial"] in members, (t, r, half)
                assert members[half["origin_serial"]] == list(half["hidden_ids"])
            for half in e:
                if half["serial"] >= 0:
                    pop[half["destination"]][half["slot"]] = (half["serial"],
                                                              list(half["hidden_ids"]))
                seen += 1
        assert seen == len(runmig)
        final = read_populations(ref / "populations" / t / f"{r}.json", "final")
        for robot, (genomes, _) in enumerate(final):
            assert [pop[robot][slot][1] for slot in range(MU)] == \
                [g.node_ids.tolist() for g in genomes]


def test_stopping_after_every_evaluation_gives_the_same_tables(tiny, tmp_path):
    exp, ref = tiny
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, quiet=True, batch_size=3)  # plan + config
    results = ResultsDir(out)
    for p in ("manifest.json", "windows.parquet", "evaluations.parquet", "lineage.parquet",
              "migrations.parquet"):
        (out / p).unlink()
    shutil.rmtree(out / "parts")
    shutil.rmtree(out / "populations")
    for batch in make_batches(plan_runs(exp), 3, "main"):
        stops = 0
        while not BatchRunner(exp, batch, results).run(should_stop=lambda: True):
            stops += 1
        assert stops >= 2
    run_experiment(exp, out, workers=1, quiet=True, batch_size=3)  # manifest, combined files
    assert_same_results(ref, out)
    for name in ("lineage", "migrations"):
        assert np.array_equal(pq.read_table(ref / f"{name}.parquet").column("event"),
                              pq.read_table(out / f"{name}.parquet").column("event"))
