"""A robot brain resumed from its checkpoint, or whose world restarted, goes on where it was
(docs/spec.md §3.4-§3.5, docs/wire-format.md): counters carried over, swarm time never going back."""

from __future__ import annotations

import numpy as np

from swarmevo.algorithms.island import Island, IslandParams
from swarmevo.distributed.brain import RobotBrain, checkpoint_tick, load_checkpoint
from swarmevo.distributed.exchange import Endpoint
from swarmevo.distributed.transport import InProcessHub, InProcessTransport
from swarmevo.distributed.world import Percept, World, WorldRestarted
from tests.distributed.conftest import read_jsonl

PARAMS = IslandParams(mu=4)
EVAL = 10


class FakeWorld(World):
    """Ticks ``start`` .. ``end`` with one point per tick; may restart once at ``restart_at``."""

    def __init__(self, start: int, end: int, restart_at: int | None = None) -> None:
        self.tick, self.end, self.restart_at = start, end, restart_at

    def connect(self, migration_address: str) -> int:
        return 0

    def sense(self) -> Percept | None:
        if self.restart_at is not None and self.tick == self.restart_at:
            self.restart_at, self.tick = None, 0  # a new run of the world, from tick 0
            raise WorldRestarted(0, 0)
        if self.tick > self.end:
            return None
        p = Percept(self.tick, np.zeros(12), 1.0)
        self.tick += 1
        return p

    def act(self, motors: np.ndarray) -> None:
        pass


def brain(world: World, island: Island, tmp_path, resume_tick: int = 0) -> RobotBrain:
    endpoint = Endpoint(island, InProcessTransport(InProcessHub(), "r"))
    return RobotBrain(world, island, endpoint, eval_ticks=EVAL,
                      checkpoint=tmp_path / "robot.checkpoint.json",
                      log_path=tmp_path / "evaluations.jsonl", robot=0, resume_tick=resume_tick)


def test_resumed_robot_keeps_its_counters_and_never_repeats_a_tick(tmp_path):
    first = brain(FakeWorld(0, 35), Island.random(PARAMS, np.random.default_rng(1)), tmp_path)
    first.run()
    ckpt = tmp_path / "robot.checkpoint.json"
    island = load_checkpoint(ckpt, "paper")
    assert island.evaluations == 3 and island.evaluations == first.island.evaluations
    assert checkpoint_tick(ckpt) == 30
    # the world starts again at tick 0 (a new server); the robot resumes from its checkpoint
    second = brain(FakeWorld(0, 25), island, tmp_path, resume_tick=checkpoint_tick(ckpt))
    summary = second.run()
    ticks = [r["tick"] for r in read_jsonl(tmp_path / "evaluations.jsonl")]
    assert ticks == [0, 10, 20, 30, 40]
    assert summary["evaluations"] == len(ticks) == 5


def test_world_restart_voids_the_running_evaluation_and_goes_back_to_the_checkpoint(tmp_path):
    b = brain(FakeWorld(0, 28, restart_at=25), Island.random(PARAMS, np.random.default_rng(1)),
              tmp_path)
    summary = b.run()
    rows = read_jsonl(tmp_path / "evaluations.jsonl")
    assert summary["restarts"] == 1
    # evaluations of 0 and 10 were reported before the restart; the one started at
    # 20 was void; after the restart swarm time goes on at 20 (world tick 0 + 20)
    assert [r["tick"] for r in rows] == [0, 10, 20, 30]
    assert all(r["score"] == EVAL for r in rows)  # whole periods only, never a partial one
    assert summary["evaluations"] == 4 and summary["last_tick"] == 48
