"""One robot's brain: its island, its network, its evaluation cycle, its exchanges (docs/spec.md §2, 3).

The island is the paper's (``algorithm = "paper"``) or a baseline robot of
:mod:`swarmevo.algorithms.registry` (docs/spec.md §3.6-§3.8): at encounters
(mu+1)-online exchanges nothing, mEDEA/MONEE robots send each other their
active genome with the score of the current lifetime so far
(:meth:`~swarmevo.distributed.exchange.Endpoint.broadcast`); everything else
below is the same for every algorithm.

Per percept, in this order (the in-process runner's order, per island, so
that a lockstep swarm repeats a simulator run; see ``docs/wire-format.md``):

1. add the points gained to the running score;
2. exchange genomes with each robot met, in the world's order (the world
   lists encounters in tick order, then pair order, so the blocking
   exchanges of all robots never wait on each other in a cycle);
3. at an evaluation boundary (world tick a multiple of ``eval_ticks``, so
   evaluations are aligned across robots, docs/spec.md §4.2): report the finished
   offspring's score, checkpoint, make the next offspring and its network;
4. step the network on the sensors and send the motor commands.

A robot that joins mid-period stands still until the next boundary.

Resuming (docs/spec.md §3.4-§3.5, docs/wire-format.md): the checkpoint written at each
boundary holds the island (its generator state and its evaluation and
migration counters included) and the robot's *swarm time* of that boundary.
A robot resumed from it, or one whose world restarted
(:class:`~swarmevo.distributed.world.WorldRestarted`: the evaluation under way
is void), goes on from that state; its swarm time is the world tick plus an
offset, a multiple of ``eval_ticks`` chosen so that time never goes back, so
``evaluations.jsonl`` never repeats a tick.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from swarmevo.algorithms.island import Island, IslandParams, IslandState
from swarmevo.distributed.exchange import Endpoint, robot_layout
from swarmevo.distributed.world import World, WorldRestarted
from swarmevo.genome import Genome
from swarmevo.network import Network

__all__ = ["RobotBrain", "algorithm_of", "checkpoint_tick", "drop_orphan_rows", "load_checkpoint",
           "save_checkpoint", "sender_id"]

log = logging.getLogger(__name__)
CHECKPOINT_KIND = "swarmevo-robot-checkpoint"


def algorithm_of(robot: Any) -> str:
    """The ``algorithm`` name (``swarmevo.algorithms.ALGORITHMS``) of a robot object."""
    if isinstance(robot, Island):
        return "paper"
    name = getattr(getattr(robot, "params", None), "name", None)  # MedeaParams: medea, monee
    return name if name in ("medea", "monee") else "mu1-online"


def save_checkpoint(path: str | Path, island: Any, tick: int) -> None:
    """Population file (``swarmevo.io``) of this one island plus its generator
    state, so a restarted robot continues its own random stream. A baseline
    robot's file holds its members and, in ``metadata.state``, its whole state
    (``swarmevo.io.robot_state_to_dict``: data only)."""
    from swarmevo.io import save_population

    if not isinstance(island, Island):
        from swarmevo.io import robot_state_to_dict

        save_population(path, [island], metadata={
            "kind": CHECKPOINT_KIND, "algorithm": algorithm_of(island), "tick": int(tick),
            "evaluations": island.evaluations, "migrations": island.migrations,
            "state": robot_state_to_dict(island)},
            layout=robot_layout(island))
        return
    state = island.generator.bit_generator.state
    save_population(path, [island], metadata={
        "kind": CHECKPOINT_KIND, "tick": int(tick), "evaluations": island.evaluations,
        "migrations": island.migrations, "rng": _jsonable(state)})


def _count(meta: dict, name: str, path: str | Path) -> int:
    v = meta.get(name, 0)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError(f"{path}: checkpoint field {name!r} is not a count")
    return v


def load_checkpoint(path: str | Path, params: IslandParams | None,
                    algorithm: str = "paper") -> Any:
    """The island of a checkpoint, generator state and counters included; for
    a baseline ``algorithm`` its robot (``params`` unused). A checkpoint of
    another algorithm is a ValueError."""
    from swarmevo.io import load_population

    pop = load_population(path, None if params is None else params.layout)
    meta = pop.metadata
    if len(pop.islands) != 1 or meta.get("kind") != CHECKPOINT_KIND:
        raise ValueError(f"{path} is not a robot checkpoint")
    found = meta.get("algorithm", "paper")
    if found != algorithm:
        raise ValueError(f"{path} is a checkpoint of algorithm {str(found)[:40]!r}, "
                         f"not {algorithm!r}")
    if algorithm != "paper":
        from swarmevo.io import robot_state_from_dict

        robot = robot_state_from_dict(meta.get("state"), f"{path}: state")
        if algorithm_of(robot) != algorithm:
            raise ValueError(f"{path}: its state is not of algorithm {algorithm!r}")
        return robot
    members = tuple((g, r, k) for k, (g, r) in enumerate(zip(pop.genomes(0), pop.records(0),
                                                             strict=True)))
    try:
        return Island.from_state(IslandState(
            params=params, members=members, next_serial=len(members), generator=meta["rng"],
            pending=None, last=None, migrations=_count(meta, "migrations", path),
            evaluations=_count(meta, "evaluations", path)))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not a usable robot checkpoint: {e}") from None


def checkpoint_tick(path: str | Path) -> int:
    """The swarm time a checkpoint was written at (0 if it does not say)."""
    from swarmevo.io import load_population

    v = load_population(path).metadata.get("tick", 0)
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else 0


def drop_orphan_rows(log_path: str | Path, resume_tick: int) -> int:
    """Make ``evaluations.jsonl`` agree with the checkpoint a robot resumes from.

    At a boundary the robot appends the finished evaluation's row and then
    writes its checkpoint; a robot killed between the two leaves a row for an
    evaluation its checkpoint does not know (the resumed island redoes it, so
    the row count would run ahead of the evaluation counter). Rows of
    evaluations that started at or after the checkpoint's swarm time
    (``tick >= resume_tick``) and a line cut off by the kill are dropped; the
    file is replaced atomically. Returns the number of lines dropped.
    """
    import os

    path = Path(log_path)
    if not path.exists():
        return 0
    kept, dropped = [], 0
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
            tick = row.get("tick") if isinstance(row, dict) else None
        except ValueError:
            tick = None
        if isinstance(tick, int) and not isinstance(tick, bool) and tick < resume_tick:
            kept.append(line)
        else:
            dropped += 1
    if dropped:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("".join(k + "\n" for k in kept), encoding="utf-8")
        os.replace(tmp, path)
        log.warning("%s: dropped %d row(s) the checkpoint of tick %d does not know", path,
                    dropped, resume_tick)
    return dropped


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, np.integer | np.ndarray):
        return x.tolist()
    return x


def sender_id(identity: str) -> int:
    """The number a peer goes by in ``MedeaRobot.receive``: 56 bits of the SHA-256
    of the identity the transport vouches for (its key, or its address when
    insecure), the same in every robot and across restarts."""
    return int.from_bytes(hashlib.sha256(identity.encode("utf-8")).digest()[:7], "big")


class RobotBrain:
    """Runs one robot against a :class:`World` (see module docstring).

    ``island``: an :class:`~swarmevo.algorithms.island.Island` (the paper's algorithm) or a
    baseline robot of :func:`swarmevo.algorithms.make_robot`.
    """

    def __init__(self, world: World, island: Any, endpoint: Endpoint, *,
                 eval_ticks: int = 2500, checkpoint: str | Path | None = None,
                 log_path: str | Path | None = None, robot: int | None = None,
                 resume_tick: int = 0) -> None:
        if eval_ticks < 1:
            raise ValueError("eval_ticks must be >= 1")
        self.algorithm = algorithm_of(island)
        if not self._idle(island):
            raise ValueError("the island has an offspring under evaluation")
        self.world, self.island, self.endpoint = world, island, endpoint
        # what we go back to if the world restarts: the island at the last
        # boundary (= the checkpoint file) and its swarm time
        self._snapshot: IslandState | Any = island.state()
        self._snapshot_tick = resume_tick
        self.offset: int | None = None  # swarm time - world tick, set by the first percept
        self.restarts = 0
        self.eval_ticks = eval_ticks
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.log_path = None if log_path is None else Path(log_path)
        self.robot = robot
        self.network: Network | None = None
        self.genome: Genome | None = None
        self.parents: tuple[Genome, Genome | None] | None = None
        self.score = 0.0
        self.eval_start = 0
        self.ticks = 0
        self.last_tick = resume_tick  # swarm time of the last percept
        self.exchanges: dict[str, int] = {}

    def _idle(self, robot: Any) -> bool:
        """No offspring under evaluation (mEDEA/MONEE keep none between lifetimes)."""
        if self.algorithm == "paper":
            return robot.active is None
        return self.algorithm != "mu1-online" or robot.active_parents is None

    def _log(self, row: dict) -> None:
        if self.log_path is not None:
            with self.log_path.open("a", encoding="utf-8") as f:
                f.write(json.dumps(row) + "\n")

    def _align(self, world_tick: int) -> None:
        """Choose the offset at the first percept of a world: the smallest
        multiple of ``eval_ticks`` that keeps swarm time from going back."""
        behind = self._snapshot_tick - world_tick
        self.offset = 0 if behind <= 0 else -(-behind // self.eval_ticks) * self.eval_ticks

    def _restart(self, why: WorldRestarted) -> None:
        log.warning("%s: resuming from the checkpoint of tick %d", why, self._snapshot_tick)
        self.restarts += 1
        self.island = self.endpoint.island = type(self.island).from_state(self._snapshot)
        self.network, self.genome, self.parents = None, None, None  # stand still
        self.score = 0.0
        self.robot = why.robot
        self.offset = None

    def _boundary(self, tick: int) -> None:
        """``tick``: swarm time (world tick + offset)."""
        isl = self.island
        # mEDEA/MONEE: a lifetime under way is simply a genome running (none pends)
        if self.genome is not None and (self.algorithm in ("medea", "monee")
                                        or not self._idle(isl)):
            if self.algorithm == "paper":
                info = isl.last_offspring
                isl.report(self.score)
                parent, mate = self.parents
                replaced = isl.last_offspring.replaced
            else:
                info, parent, mate, replaced = self._report_baseline(isl)
            sim = info.mate_similarity
            self._log({"robot": self.robot, "tick": self.eval_start, "score": self.score,
                       "genome_size": len(self.genome), "hidden": self.genome.n_nodes,
                       "hidden_ids": list(self.genome.hidden_ids),
                       "recombinant": bool(info.recombinant),
                       "mate_similarity": None if sim is None or math.isnan(sim) else sim,
                       "parent_hidden_ids": None if parent is None else list(parent.hidden_ids),
                       "mate_hidden_ids": None if mate is None else list(mate.hidden_ids),
                       "migrations": isl.migrations, "replaced": replaced})
        if self.checkpoint is not None:
            save_checkpoint(self.checkpoint, isl, tick)
        self._snapshot, self._snapshot_tick = isl.state(), tick
        pop = isl.population
        self.genome = isl.next_offspring()
        if self.algorithm == "paper":
            info = isl.last_offspring
            self.parents = (pop[info.parent], None if info.mate is None else pop[info.mate])
        self.network = Network(self.genome, layout=self.endpoint.layout)
        self.score = 0.0
        self.eval_start = tick

    def _report_baseline(self, robot: Any) -> tuple[Any, Genome | None, Genome | None,
                                                    int | None]:
        """Report a baseline's lifetime; (offspring info, parent, mate, replaced) for
        its ``evaluations.jsonl`` row. Parents are members named by serial (an
        mEDEA/MONEE robot's is its active genome; none while inactive); replaced:
        the slot taken ((mu+1)-online), 0 when mEDEA/MONEE adopted a genome."""
        info = robot.last_offspring
        members = dict(zip(robot.serials, robot.population, strict=True))
        parent = members.get(info.parent)
        mate = None if info.mate is None else members.get(info.mate)
        took = robot.report(self.score)
        replaced = took if self.algorithm == "mu1-online" else (0 if took else None)
        return info, parent, mate, replaced

    def _meet(self, e: Any) -> str:
        """One encounter of a baseline robot; its outcome (``"none"``: (mu+1)-online)."""
        if self.algorithm == "mu1-online":
            return "none"
        robot = self.island
        outcome, heard = self.endpoint.broadcast(e.xid, e.peer, robot.broadcast(self.score),
                                                 e.key or None)
        if heard is not None:
            robot.receive(sender_id(e.key or e.peer), heard.genome, heard.score, heard.serial)
        return outcome

    def step(self) -> bool:
        """Handle one percept; False when the world has ended."""
        try:
            p = self.world.sense()
        except WorldRestarted as why:
            self._restart(why)
            return True
        if p is None:
            return False
        if self.offset is None:
            self._align(p.tick)
        self.last_tick = p.tick + self.offset
        self.score += p.points
        if self.algorithm == "mu1-online":
            self.endpoint.pump(0.0)  # nothing is expected: drop what a peer sends anyway
        for e in p.encounters:
            if self.algorithm == "paper":
                outcome = self.endpoint.exchange(e.xid, e.peer, e.initiator, e.key or None)
            else:
                outcome = self._meet(e)
            self.exchanges[outcome] = self.exchanges.get(outcome, 0) + 1
        if p.tick % self.eval_ticks == 0:
            self._boundary(self.last_tick)
        motors = self.network.step(p.sensors) if self.network is not None else np.zeros(2)
        self.world.act(motors)
        self.ticks += 1
        return True

    def run(self, max_ticks: int | None = None, stop_when=None) -> dict[str, Any]:
        """Until the world ends (or ``max_ticks`` percepts, or ``stop_when()``); returns a summary."""
        while ((max_ticks is None or self.ticks < max_ticks)
               and not (stop_when is not None and stop_when()) and self.step()):
            pass
        return {"robot": self.robot, "ticks": self.ticks, "evaluations": self.island.evaluations,
                "migrations": self.island.migrations, "exchanges": dict(self.exchanges),
                "rejected": self.endpoint.rejected, "refused": self.endpoint.refused,
                "refusals": dict(self.endpoint.refusals), "restarts": self.restarts,
                "last_tick": self.last_tick}
