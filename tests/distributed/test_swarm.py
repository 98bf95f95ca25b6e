"""An authenticated swarm of robot processes on loopback (docs/spec.md §3.4)."""

from __future__ import annotations

import json

import pytest

from tests.distributed.conftest import (
    ARENA,
    EVAL,
    final_island,
    initial_hidden_ids,
    read_jsonl,
    reference_run,
    robot_kwargs,
)

SEED = 11
TICKS = 1000


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    from swarmevo.distributed.launcher import Swarm, swarm_keys

    out = tmp_path_factory.mktemp("lockstep")
    swarm_keys(out, 4)  # an authenticated swarm: every process has its CURVE key
    with Swarm(out, secure=True) as s:
        s.start_server(seed=SEED, ticks=TICKS, robots=4, arena=ARENA, robot_timeout=20.0)
        for k in range(4):
            from swarmevo.distributed.api import robot_seed

            s.start_robot(k, seed=robot_seed(SEED, k), **robot_kwargs())
        assert s.wait_server(120) == 0, (out / "server.log").read_text()[-3000:]
        for p in s.robots.values():
            p.wait(30)
        codes = {k: p.returncode for k, p in s.robots.items()}
    return out, codes


pytestmark = pytest.mark.slow


def test_swarm_runs_migrates_and_mixes_lineages(lockstep_run):
    out, codes = lockstep_run
    assert codes == {0: 0, 1: 0, 2: 0, 3: 0}
    for k in range(4):  # every robot spoke CURVE with its own key
        assert f"as robot-{k}" in (out / f"robot-{k}.log").read_text()
    summary = json.loads((out / "server-summary.json").read_text())
    assert summary["ticks"] == TICKS and summary["drops"] == 0 and summary["joins"] == 4
    assert summary["exchanges_named"] > 4
    initial = initial_hidden_ids(SEED, 4)
    own = [ids - set().union(*(initial[j] for j in range(4) if j != k))
           for k, ids in enumerate(initial)]  # ids only robot k started with
    foreign_seen = 0
    for k in range(4):
        rows = read_jsonl(out / f"robot-{k}.evaluations.jsonl")
        assert len(rows) == TICKS // EVAL
        assert rows[-1]["migrations"] > 0
        pop = final_island(out, k)
        ids = {i for g in pop.genomes(0) for i in g.hidden_ids}
        foreign_seen += any(ids & own[j] for j in range(4) if j != k)
    assert foreign_seen >= 2  # genomes created on other robots now live here
    # recombination across robots: a recombinant whose parent and mate carry
    # hidden ids that only two different robots started with
    mixed = 0
    for k in range(4):
        for r in read_jsonl(out / f"robot-{k}.evaluations.jsonl"):
            if not r["recombinant"]:
                continue
            origin = [{j for j in range(4) if set(ids) & own[j]}
                      for ids in (r["parent_hidden_ids"], r["mate_hidden_ids"])]
            if origin[0] and origin[1] and origin[0] != origin[1]:
                mixed += 1
    assert mixed > 0


def test_lockstep_repeats_the_in_process_simulator(lockstep_run):
    """Same seeds, same settings: the same scores, populations and records, bit for bit."""
    out, _ = lockstep_run
    islands, scores, dispensed = reference_run(SEED, TICKS)
    summary = json.loads((out / "server-summary.json").read_text())
    assert summary["dispensed"] == dispensed
    for k, isl in enumerate(islands):
        rows = read_jsonl(out / f"robot-{k}.evaluations.jsonl")
        assert [r["score"] for r in rows] == scores[k]
        pop = final_island(out, k)
        assert list(pop.genomes(0)) == list(isl.population)
        assert list(pop.records(0)) == list(isl.records)
