"""The baseline algorithms in robot processes (docs/spec.md §3.6-§3.8, docs/wire-format.md
"Broadcast"): mEDEA/MONEE broadcasts over the authenticated path, (mu+1)-online silence,
checkpoints of every kind."""

from __future__ import annotations

import threading

import msgpack
import numpy as np
import pytest

from swarmevo.algorithms.medea import MedeaRobot
from swarmevo.algorithms.mu1online import Mu1Online
from swarmevo.distributed.api import read_start, robot_settings
from swarmevo.distributed.brain import RobotBrain, load_checkpoint, save_checkpoint, sender_id
from swarmevo.distributed.exchange import Endpoint, ImmigrationLimits
from swarmevo.distributed.transport import InProcessHub, InProcessTransport
from swarmevo.distributed.wire import Message, WireError, decode, encode
from swarmevo.distributed.world import Encounter, Percept, World
from swarmevo.genome import Genome
from swarmevo.io import robot_state_to_dict
from tests.distributed.conftest import make_robot, read_jsonl

EVAL = 10


def baseline(algorithm: str, seed: int):
    return make_robot(algorithm, seed, mu=4)


def genome(seed: int = 0) -> Genome:
    return Genome.random(np.random.default_rng(seed), "H", 3)


# -- the wire ----------------------------------------------------------------------
def test_broadcast_round_trip_is_bit_identical():
    g = genome()
    msg = decode(encode(Message("broadcast", 7, "tcp://a", g, score=12.5, serial=3)))
    assert (msg.kind, msg.xid, msg.sender, msg.score, msg.serial) == (
        "broadcast", 7, "tcp://a", 12.5, 3)
    assert msg.genome == g and msg.record is None


def _body(**over):
    body = msgpack.unpackb(encode(Message("broadcast", 1, "a", genome(), score=1.0, serial=0)))
    body.update(over)
    return {k: v for k, v in body.items() if v is not _DROP}


_DROP = object()


@pytest.mark.parametrize("over", [
    {"score": float("nan")}, {"score": float("inf")}, {"score": 1e300}, {"score": 3},
    {"score": True}, {"score": "1"}, {"serial": -1}, {"serial": 1.0}, {"serial": True},
    {"serial": 2**63}, {"score": _DROP}, {"serial": _DROP}, {"record": {}},
    {"genome": _DROP}, {"layout": [1, 2, 3]}])
def test_hostile_broadcast_fields_are_rejected(over):
    with pytest.raises(WireError):
        decode(msgpack.packb(_body(**over), use_bin_type=True, use_single_float=False))


def test_a_broadcast_needs_its_fields_to_be_sent():
    with pytest.raises(ValueError):
        encode(Message("broadcast", 1, "a", genome()))


# -- the encounter ------------------------------------------------------------------
def pair(a, b, **kw):
    hub = InProcessHub()
    return (Endpoint(a, InProcessTransport(hub, "a"), **kw),
            Endpoint(b, InProcessTransport(hub, "b"), **kw))


def meet_in_process(ea: Endpoint, eb: Endpoint, xid: int, sent_a, sent_b):
    """Both sides of broadcast encounter ``xid`` in this thread."""
    ea.begin_broadcast(xid, eb.address, sent_a)
    eb.begin_broadcast(xid, ea.address, sent_b)
    for _ in range(4):
        ea.pump(0.0)
        eb.pump(0.0)
    return ((ea.outcomes.get(xid), ea.heard.pop(xid, None)),
            (eb.outcomes.get(xid), eb.heard.pop(xid, None)))


def test_two_active_robots_hear_each_other():
    a, b = baseline("medea", 1), baseline("medea", 2)
    ea, eb = pair(a, b)
    (oa, ha), (ob, hb) = meet_in_process(ea, eb, 5, a.broadcast(3.0), b.broadcast(4.0))
    assert (oa, ob) == ("done", "done")
    assert ha.genome == b.active and (ha.score, ha.serial) == (4.0, 0)
    assert hb.genome == a.active and hb.score == 3.0


def test_an_inactive_robot_sends_no_genome_and_still_listens():
    a, b = baseline("medea", 1), baseline("medea", 2)
    b.report(0.0)  # heard nothing: inactive
    assert b.broadcast(0.0) is None
    ea, eb = pair(a, b)
    (oa, ha), (ob, hb) = meet_in_process(ea, eb, 5, a.broadcast(1.0), None)
    assert (oa, ha) == ("silent", None)  # told at once: no wait for a timeout
    assert ob == "done" and hb.genome == a.active


def test_a_broadcast_before_the_encounter_event_is_kept():
    a, b = baseline("monee", 1), baseline("monee", 2)
    ea, eb = pair(a, b)
    ea.begin_broadcast(9, eb.address, a.broadcast(2.0))
    eb.pump(0.0)  # b has not heard of encounter 9 yet
    eb.begin_broadcast(9, ea.address, b.broadcast(1.0))
    assert eb.outcomes[9] == "done" and eb.heard[9].genome == a.active


def test_a_broadcast_from_another_identity_never_counts():
    a = baseline("medea", 1)
    hub = InProcessHub()
    ea = Endpoint(a, InProcessTransport(hub, "a"))
    mallory = InProcessTransport(hub, "m")
    ea.begin_broadcast(3, "inproc-mig://b", a.broadcast(0.0))
    mallory.send(ea.address, encode(Message("broadcast", 3, "inproc-mig://b", genome(9),
                                            score=0.0, serial=0)))
    ea.pump(0.0)
    assert ea.rejected == 1 and 3 not in ea.outcomes and not ea.heard


def test_oversized_or_impossible_broadcasts_are_refused():
    a, b = baseline("medea", 1), baseline("medea", 2)
    big = Genome.random(np.random.default_rng(0), "H", 30)
    ea, eb = pair(a, b, immigration=ImmigrationLimits(max_score=10.0))
    sent = type(b.broadcast(0.0))
    (oa, ha), _ = meet_in_process(ea, eb, 1, a.broadcast(0.0), sent(big, 0.0, 0))
    assert (oa, ha) == ("refused", None) and ea.refusals == {"size": 1}
    (oa, ha), _ = meet_in_process(ea, eb, 2, a.broadcast(0.0), sent(b.active, 11.0, 0))
    assert (oa, ha) == ("refused", None) and ea.refusals == {"size": 1, "record": 1}


def test_garbage_and_migration_messages_do_not_disturb_a_broadcast():
    a, b = baseline("medea", 1), baseline("medea", 2)
    ea, eb = pair(a, b)
    ea.begin_broadcast(4, eb.address, a.broadcast(0.0))
    eb.transport.send(ea.address, b"\xc1garbage")
    eb.transport.send(ea.address, encode(Message("commit", 4, eb.address)))
    ea.pump(0.0)
    ea.pump(0.0)
    assert ea.rejected == 2 and 4 not in ea.outcomes
    eb.begin_broadcast(4, ea.address, b.broadcast(0.0))
    ea.pump(0.0)
    assert ea.outcomes[4] == "done"


def test_a_vanished_peer_times_out():
    class Clock:
        t = 0.0

        def __call__(self):
            return self.t

    clock = Clock()
    a, b = baseline("medea", 1), baseline("medea", 2)
    ea, _ = pair(a, b, clock=clock, timeout=1.0)
    ea.begin_broadcast(1, "inproc-mig://b", a.broadcast(0.0))
    clock.t = 2.0
    ea.pump(0.0)
    assert ea.outcomes[1] == "timeout"


# -- the brain ------------------------------------------------------------------------
class ScriptedWorld(World):
    """Ticks 0 .. ``end``, one point per tick; ``meets``: tick -> encounters."""

    def __init__(self, end: int, meets: dict[int, list[Encounter]] | None = None) -> None:
        self.tick, self.end, self.meets = 0, end, meets or {}
        self.motors: list[np.ndarray] = []

    def connect(self, migration_address: str) -> int:
        return 0

    def sense(self) -> Percept | None:
        if self.tick > self.end:
            return None
        p = Percept(self.tick, np.full(12, 0.5), 1.0, tuple(self.meets.get(self.tick, ())))
        self.tick += 1
        return p

    def act(self, motors: np.ndarray) -> None:
        self.motors.append(np.asarray(motors))


def run_brains(brains):
    threads = [threading.Thread(target=b.run) for b in brains]
    for t in threads:
        t.start()
    for t in threads:
        t.join(600)  # a bound for a bug, not a timing: a loaded machine may be slow
    assert not any(t.is_alive() for t in threads)


@pytest.mark.parametrize("algorithm", ["medea", "monee"])
def test_robots_that_meet_run_each_others_genome_and_a_lonely_one_goes_inactive(
        tmp_path, algorithm):
    hub = InProcessHub()
    robots = [baseline(algorithm, k) for k in range(3)]
    first = [r.active for r in robots]
    ends = [InProcessTransport(hub, f"r{k}") for k in range(3)]
    meet = {5: [Encounter(1, ends[1].address, True)]}, {5: [Encounter(1, ends[0].address,
                                                                      False)]}, {}
    brains = [RobotBrain(ScriptedWorld(2 * EVAL, meet[k]), robots[k],
                         Endpoint(robots[k], ends[k]), eval_ticks=EVAL, robot=k,
                         log_path=tmp_path / f"r{k}.jsonl",
                         checkpoint=tmp_path / f"r{k}.checkpoint.json")
              for k in range(3)]
    run_brains(brains)
    rows = [read_jsonl(tmp_path / f"r{k}.jsonl") for k in range(3)]
    assert [len(r) for r in rows] == [2, 2, 2]
    for k, other in ((0, 1), (1, 0)):
        r = brains[k].island
        assert r.adoptions == 1 and r.migrations == 1 and r.lifetimes == 2
        assert brains[k].exchanges == {"done": 1}
        # lifetime 1 ran the other's genome, mutated (its hidden ids, parent = it)
        assert rows[k][0]["score"] == EVAL and rows[k][0]["replaced"] == 0
        assert rows[k][0]["migrations"] == 1
        assert rows[k][1]["hidden_ids"] == rows[k][1]["parent_hidden_ids"]
        assert set(rows[k][1]["hidden_ids"]) & set(first[other].hidden_ids)
        assert r.adopted_from is None  # lifetime 1 heard nobody: now inactive
        assert r.population == ()
    lonely = brains[2]
    assert lonely.island.active is None and lonely.island.adoptions == 0
    assert rows[2][0]["replaced"] is None and rows[2][1]["parent_hidden_ids"] is None
    assert rows[2][1]["genome_size"] == 0  # lifetime 1 ran the empty genome
    assert np.allclose(lonely.world.motors[EVAL:], 0.0)  # motors 0 while inactive


def test_adopted_genome_comes_from_the_peer(tmp_path):
    hub = InProcessHub()
    robots = [baseline("medea", k) for k in range(2)]
    first = [r.active for r in robots]
    ends = [InProcessTransport(hub, f"r{k}") for k in range(2)]
    meet = [{3: [Encounter(1, ends[1].address, True)]}, {3: [Encounter(1, ends[0].address,
                                                                      False)]}]
    brains = [RobotBrain(ScriptedWorld(EVAL, meet[k]), robots[k], Endpoint(robots[k], ends[k]),
                         eval_ticks=EVAL, robot=k) for k in range(2)]
    run_brains(brains)
    for k, other in ((0, 1), (1, 0)):
        r = brains[k].island
        assert r.adopted_from == (sender_id(ends[other].address), 0)
        # the peer's genome, mutated: its hidden neurons, not ours
        assert r.active != first[other] and r.state().parent == 0
        assert set(r.active.hidden_ids) & set(first[other].hidden_ids)
        assert not set(r.active.hidden_ids) & set(first[k].hidden_ids)


def test_mu1_online_sends_nothing_at_encounters(tmp_path):
    hub = InProcessHub()
    robot = baseline("mu1-online", 1)
    peer = InProcessTransport(hub, "peer")
    end = InProcessTransport(hub, "r")
    sent: list = []
    orig = end.send
    end.send = lambda *a, **k: sent.append(a) or orig(*a, **k)
    world = ScriptedWorld(2 * EVAL, {3: [Encounter(1, peer.address, True)]})
    b = RobotBrain(world, robot, Endpoint(robot, end), eval_ticks=EVAL, robot=0,
                   log_path=tmp_path / "r.jsonl")
    b.run()
    assert sent == [] and peer.recv(0.0) is None
    assert b.exchanges == {"none": 1}
    rows = read_jsonl(tmp_path / "r.jsonl")
    assert len(rows) == 2 and all(r["migrations"] == 0 for r in rows)
    assert robot.evaluations == 2


# -- checkpoints ----------------------------------------------------------------------
@pytest.mark.parametrize("algorithm", ["mu1-online", "medea", "monee"])
def test_checkpoints_of_the_baselines_continue_bit_identically(tmp_path, algorithm):
    robot = baseline(algorithm, 3)
    robot.next_offspring()
    if algorithm != "mu1-online":
        robot.receive(1, genome(1), 2.0, 4)
    robot.report(5.0)
    path = tmp_path / "c.json"
    save_checkpoint(path, robot, 40)
    back = load_checkpoint(path, algorithm)
    assert robot_state_to_dict(back) == robot_state_to_dict(robot)
    a, b = robot.next_offspring(), back.next_offspring()
    assert a == b
    for other in ("paper", "mu1-online", "medea", "monee"):
        if other != algorithm:
            with pytest.raises(ValueError, match="algorithm"):
                load_checkpoint(path, other)


def test_an_inactive_robot_checkpoints_and_resumes(tmp_path):
    robot = baseline("medea", 3)
    robot.next_offspring()
    robot.report(0.0)
    path = tmp_path / "c.json"
    save_checkpoint(path, robot, 10)
    back = load_checkpoint(path, "medea")
    assert isinstance(back, MedeaRobot) and back.active is None


def test_a_paper_checkpoint_is_not_a_baseline_one(tmp_path):
    island = baseline("paper", 1)
    path = tmp_path / "c.json"
    save_checkpoint(path, island, 0)
    with pytest.raises(ValueError, match="algorithm"):
        load_checkpoint(path, "medea")
    assert not isinstance(load_checkpoint(path, "paper"), Mu1Online)


def test_unknown_algorithm_and_mu1_from_a_population_are_one_line_errors(tmp_path):
    from swarmevo.distributed.api import treatment_settings
    from swarmevo.errors import UsageError
    from swarmevo.io import save_population

    settings = robot_settings(mu=4)
    with pytest.raises(UsageError, match="algorithm"):
        treatment_settings(settings, "neat", "H", True, True)
    pop = tmp_path / "pop.json"
    save_population(pop, [baseline("paper", 1)])
    with pytest.raises(UsageError, match="mu1-online"):
        read_start(pop, "mu1-online", settings)
    with pytest.raises(UsageError, match="mu is 6"):
        read_start(pop, "paper", robot_settings(mu=6))
    start = read_start(pop, "medea", settings)
    assert isinstance(make_robot("medea", 1, start=start, mu=4), MedeaRobot)


# -- a lockstep swarm repeats the in-process runner ------------------------------------------
def medea_reference(seed: int, ticks: int):
    """The runner's loop (experiment/worker.py) for mEDEA with the swarm's seeds: a
    period's encounters are broadcasts at its end, then every robot reports."""
    from swarmevo.algorithms.registry import meet
    from swarmevo.arena.batch import ArenaBatch
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.distributed.api import robot_seed
    from tests.distributed.conftest import ARENA
    from tests.distributed.conftest import EVAL as SWARM_EVAL

    config = ArenaConfig(**ARENA)
    batch = ArenaBatch(config, [seed], [[]])
    robots = [make_robot("medea", robot_seed(seed, k), k) for k in range(config.n_robots)]
    scores: list[list[float]] = [[] for _ in robots]
    for _ in range(ticks // SWARM_EVAL):
        batch.set_genomes([[r.next_offspring() for r in robots]])
        enc = batch.run(SWARM_EVAL)
        now = [float(batch.scores[0, k]) for k in range(len(robots))]
        for i, j in zip(enc.robot_a.tolist(), enc.robot_b.tolist(), strict=True):
            meet("medea", robots[i], robots[j], i, j, now[i], now[j])
        for k, r in enumerate(robots):
            r.report(now[k])
            scores[k].append(now[k])
        batch.reset_scores()
    return robots, scores, int(batch.dispensed[0])


@pytest.mark.slow
def test_a_lockstep_medea_swarm_repeats_the_in_process_runner(tmp_path):
    import json

    from swarmevo.distributed.api import robot_seed
    from swarmevo.distributed.launcher import Swarm, swarm_keys
    from tests.distributed.conftest import ARENA, robot_kwargs

    seed, ticks = 11, 1000
    swarm_keys(tmp_path, 4)  # authenticated: broadcasts go over CURVE
    with Swarm(tmp_path, secure=True) as s:
        s.start_server(seed=seed, ticks=ticks, robots=4, arena=ARENA, robot_timeout=20.0)
        for k in range(4):
            s.start_robot(k, seed=robot_seed(seed, k), **robot_kwargs(algorithm="medea"))
        assert s.wait_server(600) == 0, (tmp_path / "server.log").read_text()[-3000:]
        for p in s.robots.values():
            p.wait(30)
        assert {k: p.returncode for k, p in s.robots.items()} == {0: 0, 1: 0, 2: 0, 3: 0}
    robots, scores, dispensed = medea_reference(seed, ticks)
    assert json.loads((tmp_path / "server-summary.json").read_text())["dispensed"] == dispensed
    assert sum(r.adoptions for r in robots) > 0  # genomes did spread
    for k, ref in enumerate(robots):
        rows = read_jsonl(tmp_path / f"robot-{k}.evaluations.jsonl")
        assert [r["score"] for r in rows] == scores[k]
        assert [r["migrations"] for r in rows][-1] == ref.migrations
        got = load_checkpoint(tmp_path / f"robot-{k}.checkpoint.json", "medea")
        assert got.active == ref.active and got.serial == ref.serial
        assert (got.lifetimes, got.adoptions) == (ref.lifetimes, ref.adoptions)
        summary = json.loads((tmp_path / f"robot-{k}.json").read_text())
        assert set(summary["exchanges"]) <= {"done", "silent"}
