"""The runs of an experiment, their seeds and their batches.

One ``SeedSequence`` per experiment seeds everything, and every stream is
*keyed*, not spawned in order: the generator of robot ``r`` in replicate ``k``
of treatment ``T`` is ``SeedSequence(seed, spawn_key=(stage, key(T), k,
purpose, r))``. So a run's randomness depends only on the experiment seed and
the run's identity, never on which batch, worker or machine runs it, nor on
which other treatments the file lists; this is what makes results identical for
any ``--workers``, any batching, local or Dask.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass

import numpy as np

from swarmevo.experiment.config import Experiment
from swarmevo.experiment.errors import ConfigError

STAGES = ("main", "preparation")

# purposes of the keyed streams of one run
ARENA = 0  # station placement, start poses, phases, gradual orders (the arena's own)
ISLAND = 1  # one per robot: the island's generator (docs/spec.md §3)
POPULATION = 2  # one per robot: the random initial population (docs/spec.md §2 "Initial random networks")


def treatment_key(name: str) -> int:
    """A stable 32-bit key of a treatment name (independent of its position in the file)."""
    return int.from_bytes(hashlib.blake2b(name.encode("utf-8"), digest_size=4).digest(), "big")


@dataclass(frozen=True, order=True)
class RunSpec:
    """One run: a replicate of a treatment, in the main experiment or its preparation."""

    stage: str
    treatment: str
    replicate: int

    @property
    def run_id(self) -> str:
        return f"{self.stage}/{self.treatment}/{self.replicate}"

    def seed(self, root: int, purpose: int, robot: int = 0) -> np.random.SeedSequence:
        """The keyed seed of one stream of this run (see the module docstring)."""
        key = (STAGES.index(self.stage), treatment_key(self.treatment), self.replicate,
               purpose, robot)
        return np.random.SeedSequence(root, spawn_key=key)

    def rng(self, root: int, purpose: int, robot: int = 0) -> np.random.Generator:
        return np.random.default_rng(self.seed(root, purpose, robot))


@dataclass(frozen=True)
class BatchSpec:
    """Runs executed together in one compiled arena batch (same stage, same length)."""

    batch_id: str
    runs: tuple[RunSpec, ...]

    def to_dict(self) -> dict:
        return {"batch_id": self.batch_id, "runs": [asdict(r) for r in self.runs]}

    @classmethod
    def from_dict(cls, d: dict) -> BatchSpec:
        return cls(str(d["batch_id"]), tuple(RunSpec(**r) for r in d["runs"]))


def plan_runs(exp: Experiment, stage: str = "main") -> list[RunSpec]:
    """All runs of one stage, replicate-major so that early results cover every treatment."""
    keys = [treatment_key(t.name) for t in exp.treatments]
    if len(set(keys)) != len(keys):  # 1 in ~10^8 for a handful of names; still, be sure
        raise ConfigError("two treatment names hash to the same seed key; rename one")
    runs = [RunSpec(stage, t.name, k) for k in range(exp.replicates) for t in exp.treatments]
    check_run_relocations(exp, runs)
    return runs


def check_run_relocations(exp: Experiment, runs: list[RunSpec]) -> None:
    """Raise :class:`ConfigError` when a relocation of some run's schedule lands too
    near one of that run's own stations (docs/spec.md §4.5): their initial places
    are random per replicate, so an experiment file alone cannot tell."""
    from swarmevo.arena.batch import station_layout
    from swarmevo.arena.schedule import Relocate, ScheduleError, check_relocations

    moving = {t.name: (k, t) for k, t in enumerate(exp.treatments)
              if any(isinstance(e, Relocate) for e in t.schedule)}
    for run in runs:
        if run.treatment not in moving:
            continue
        k, t = moving[run.treatment]
        stations = station_layout(exp.arena_config, run.seed(exp.seed, ARENA))
        try:
            check_relocations(t.schedule, exp.arena_config, stations)
        except ScheduleError as err:
            raise ConfigError(
                f"treatments[{k}] ({t.name}), replicate {run.replicate}: {err}, where that "
                "replicate's stations stand (they are random per replicate: move every "
                "station, or choose places clear of them)") from None


def default_batch_size(n_runs: int, workers: int, cores: int | None = None) -> int:
    """About four batches per worker (finished runs show up as the run goes, and
    the last batches even out between workers), each with at least one arena per
    kernel thread of a worker, none over 32 (a checkpoint stays light)."""
    import os

    workers = max(1, workers)
    threads = max(1, (cores or os.cpu_count() or 1) // workers)
    size = -(-n_runs // (4 * workers))
    return max(1, min(32, max(threads, size), n_runs))


def make_batches(runs: list[RunSpec], batch_size: int, stage: str) -> list[BatchSpec]:
    size = max(1, int(batch_size))
    return [
        BatchSpec(f"{stage}-{k // size:04d}", tuple(runs[k:k + size]))
        for k in range(0, len(runs), size)
    ]
