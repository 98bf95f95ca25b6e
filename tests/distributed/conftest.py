"""Helpers for process-level tests: swarms on loopback that are always cleaned up."""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.distributed.api import build_robot, robot_seed, robot_settings
from swarmevo.distributed.launcher import Swarm
from swarmevo.io import load_population

# Short evaluations and migrations that happen often, so a few seconds show a lot.
ARENA = {"n_robots": 4, "migration_range": 3.0, "migration_grace": 100}
EA = {"mu": 6, "similarity_window": (0.1, 1.0)}
EVAL = 100


def load_factor() -> float:
    """How many times slower than alone a process runs now, about: the one-minute
    load average per core, from 1 to 8 (``SWARMEVO_TEST_PATIENCE`` overrides it)."""
    forced = os.environ.get("SWARMEVO_TEST_PATIENCE")
    if forced:
        return max(1.0, float(forced))
    try:
        per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    except OSError:
        return 1.0
    return min(8.0, max(1.0, per_core))


def wait_for(cond, timeout: float, what: str, poll: float = 0.05) -> None:
    """Wait until ``cond()``, at most ``timeout`` seconds of an unloaded machine:
    the deadline stretches with :func:`load_factor`, so that a liveness test ("the
    world goes on", "a welcome comes") does not turn into a speed test beside
    other CPU-bound work. A condition that never holds still fails."""
    start = time.monotonic()
    while not cond():
        waited = time.monotonic() - start
        assert waited < timeout * load_factor(), \
            f"timed out waiting for {what} ({waited:.0f} s, load factor {load_factor():.1f})"
        time.sleep(poll)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile, once and in this process, what the server and the robot processes
    compile: the arena's observations and step, and each algorithm's offspring
    operators (the cache on disk is shared with the processes the tests start).
    The tests' timeouts (20 s) measure the protocol; with a cold cache on a loaded
    machine the first compile in a process can take longer than that."""
    from swarmevo.algorithms.registry import ALGORITHMS

    batch = ArenaBatch(ArenaConfig(**ARENA), [1])
    batch.observations()
    batch.step_actions(np.zeros((1, ARENA["n_robots"], 2)))
    for name in ALGORITHMS:
        if name in ("frozen", "random"):  # the floors: no robot process runs them
            continue
        robot = make_robot(name, seed=1)
        for _ in range(3):
            robot.next_offspring()
            robot.report(1.0)


def robot_kwargs(**over):
    """Keyword arguments of ``api.robot`` for the test swarms; ``ea`` keys among
    ``over`` (``mu=4``) go into its ``[ea]`` table."""
    ea = {"evaluation_ticks": EVAL, **EA, **over.pop("ea", {})}
    ea["similarity_window"] = list(ea["similarity_window"])
    kw = {"ea": ea, "idle_timeout": 20.0, "exchange_timeout": 1.0}
    kw.update(over)
    return kw


def make_robot(algorithm: str, seed: int | None, index: int = 0, start=None, **ea):
    """A robot as a robot process builds it, with the test swarms' settings."""
    settings = robot_settings({"evaluation_ticks": EVAL, **EA, **ea})
    return build_robot(algorithm, settings, seed=seed, start=start, index=index)


@pytest.fixture
def make_swarm(tmp_path):
    """``make_swarm(name)`` -> a started-nothing Swarm; every one is stopped at teardown."""
    made: list[Swarm] = []

    def make(name: str = "swarm") -> Swarm:
        s = Swarm(tmp_path / name)
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop(grace=3.0)


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def final_island(out: Path, k: int):
    return load_population(out / f"robot-{k}.checkpoint.json")


def migration_address(out: Path, k: int) -> str:
    m = re.search(r"\(migration (tcp://[^)]+)\)", (out / f"robot-{k}.log").read_text())
    assert m, f"robot {k} did not log its migration address"
    return m.group(1)


def reference_run(seed: int, ticks: int):
    """The in-process simulator's loop (experiment/worker.py) with the swarm's seeds."""
    config = ArenaConfig(**ARENA)
    batch = ArenaBatch(config, [seed], [[]])
    islands = [make_robot("paper", robot_seed(seed, k), k) for k in range(config.n_robots)]
    scores: list[list[float]] = [[] for _ in islands]
    for _ in range(ticks // EVAL):
        active = [isl.next_offspring() for isl in islands]
        batch.set_genomes([active])
        enc = batch.run(EVAL)
        for i, j in zip(enc.robot_a.tolist(), enc.robot_b.tolist(), strict=True):
            ti, tj = islands[i].emigrant(), islands[j].emigrant()
            islands[i].immigrate(tj.genome, tj.record, ti)
            islands[j].immigrate(ti.genome, ti.record, tj)
        for k, isl in enumerate(islands):
            s = float(batch.scores[0, k])
            isl.report(s)
            scores[k].append(s)
        batch.reset_scores()
    return islands, scores, int(batch.dispensed[0])


def initial_hidden_ids(seed: int, n: int) -> list[set[int]]:
    return [{int(i) for g in make_robot("paper", robot_seed(seed, k), k).population
             for i in g.hidden_ids} for k in range(n)]


__all__ = ["ARENA", "EVAL", "final_island", "initial_hidden_ids", "make_robot", "make_swarm",
           "migration_address", "np", "read_jsonl", "reference_run", "robot_kwargs"]
