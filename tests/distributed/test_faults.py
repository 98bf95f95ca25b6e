"""Faults and hostile input (docs/spec.md §3.4-§3.5, docs/wire-format.md): all survive, nothing lost."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zmq

from swarmevo.algorithms.island import FitnessRecord
from swarmevo.distributed.api import robot_seed
from swarmevo.distributed.wire import Message, encode
from tests.distributed.conftest import (
    ARENA,
    EA,
    final_island,
    migration_address,
    read_jsonl,
    robot_kwargs,
    wait_for,
)

DIE_AFTER_ANSWER = """\
import os, sys, time
from swarmevo.distributed import exchange

_send = exchange.Endpoint._send

def send_then_die(self, ex, kind, ticket=None):
    _send(self, ex, kind, ticket)
    if kind == "answer":  # killed in the middle of a genome exchange
        time.sleep(0.2)
        os._exit(9)

exchange.Endpoint._send = send_then_die
from swarmevo.distributed.__main__ import main
sys.exit(main(sys.argv[1:]))
"""


def log_has(path: Path, text: str) -> bool:
    return path.exists() and text in path.read_text()


def assert_whole(out: Path, k: int) -> None:
    pop = final_island(out, k)
    assert len(pop.islands[0]) == EA["mu"]
    assert all(np.isfinite(g.link_weight).all() for g in pop.genomes(0))


def start(s, ticks: int, n: int = 4, **server) -> None:
    # on a loaded machine a live robot can be many seconds late, and a drop of
    # it would count as a fault of its own: a live robot heartbeats, so only
    # silence (the 30 s lease) drops one, as it drops a killed robot
    s.start_server(seed=3, ticks=ticks, robots=n, arena={**ARENA, "n_robots": n},
                   robot_timeout=120.0, lease=30.0, **server)
    for k in range(n):
        s.start_robot(k, seed=robot_seed(3, k), **robot_kwargs())


@pytest.mark.slow
def test_killed_robot_stops_alone_and_rejoins_from_its_checkpoint(make_swarm):
    s = make_swarm()
    start(s, ticks=None)  # runs until we stop it
    out = s.out
    rows = out / "robot-3.evaluations.jsonl"
    wait_for(lambda: len(read_jsonl(rows)) >= 2, 600, "evaluations")
    s.kill_robot(3)
    wait_for(lambda: log_has(out / "server.log", "robot 3 dropped"), 120, "the drop")
    before = len(read_jsonl(rows))
    s.start_robot(3, seed=robot_seed(3, 3), **robot_kwargs())
    wait_for(lambda: len(read_jsonl(rows)) > before, 600, "an evaluation after the rejoin")
    s.server.terminate()  # the server stops cleanly and tells the robots to stop
    assert s.wait_server(60) == 143
    for p in s.robots.values():
        p.wait(30)
    assert all(p.returncode == 0 for p in s.robots.values())
    summary = json.loads((out / "server-summary.json").read_text())
    assert summary["joins"] == 5 and summary["drops"] == 1
    assert log_has(out / "robot-3.log", "resuming from checkpoint")
    for k in range(4):
        assert_whole(out, k)
    r3 = json.loads((out / "robot-3.json").read_text())
    ticks = [r["tick"] for r in read_jsonl(rows)]
    assert r3["ticks"] > 0 and ticks == sorted(set(ticks))
    assert r3["evaluations"] == len(ticks)  # the counter went on from the checkpoint


@pytest.mark.slow
def test_robot_killed_during_a_genome_exchange(make_swarm, tmp_path):
    """Event-driven, so it holds on a loaded machine: the dead robot goes silent
    and loses its slot by its lease (no heartbeat for 30 s), while a live robot,
    heartbeating however slow it is, keeps its slot (robot_timeout is long); the
    waits below are only there so that a bug fails instead of hanging."""
    script = tmp_path / "die_after_answer.py"
    script.write_text(DIE_AFTER_ANSWER)
    s = make_swarm()
    s.start_server(seed=3, ticks=600, robots=4, arena=ARENA, robot_timeout=600.0, lease=30.0)
    for k in range(4):
        s.start_robot(k, script=str(script) if k == 3 else None, seed=robot_seed(3, k),
                      **robot_kwargs(idle_timeout=600.0))
    assert s.robots[3].wait(600) == 9  # it died right after sending its answer
    assert s.wait_server(600) == 0
    for p in s.robots.values():
        p.wait(120)
    assert s.robots[3].returncode == 9  # it died right after sending its answer
    assert [s.robots[k].returncode for k in range(3)] == [0, 0, 0]
    summary = json.loads((s.out / "server-summary.json").read_text())
    assert summary["drops"] == 1 and summary["ticks"] == 600
    assert "robot 3 dropped: silent for" in (s.out / "server.log").read_text()
    for k in range(3):
        assert_whole(s.out, k)
    # robot 3 answered robot 2 at tick 0 (pairs (0,1) and (2,3) meet first)
    r2 = json.loads((s.out / "robot-2.json").read_text())
    assert sum(r2["exchanges"].values()) >= 1


def hostile_offers(xid: int, sender: str) -> list[bytes]:
    rng = np.random.default_rng(0)
    from swarmevo.genome import Genome

    g = Genome.random(rng)
    good = msgpack.unpackb(encode(Message("offer", xid, sender, g, FitnessRecord(1.0))))
    out = [b"", b"\xff" * 64, b"\x00" * (1 << 20)]
    for key, value in [("v", 2), ("kind", "steal"), ("layout", [12, 2, 5])]:
        out.append(msgpack.packb({**good, key: value}))
    bad = dict(good, genome=dict(good["genome"], link_weight=[math.nan] * g.n_links))
    out.append(msgpack.packb(bad))
    return out


@pytest.mark.slow
def test_server_and_robots_survive_garbage_oversize_and_floods(make_swarm):
    s = make_swarm()
    start(s, ticks=800, n=2)
    out = s.out
    wait_for(lambda: all(log_has(out / f"robot-{k}.log", "(migration ") for k in range(2)),
             60, "robots to join")
    ctx = zmq.Context()
    try:
        attacker = ctx.socket(zmq.DEALER)
        attacker.setsockopt(zmq.LINGER, 0)
        attacker.connect(s.bind)
        for data in [b"garbage", msgpack.packb([1, 2, 3]),
                     msgpack.packb({"t": "act", "v": 1, "tick": 0, "motors": [1.0, 1.0]}),
                     msgpack.packb({"t": "hello", "v": 1, "migrate": 5, "slot": 0}),
                     msgpack.packb({"t": "hello", "v": 2, "migrate": "x", "slot": 0}),
                     b"\x00" * (1 << 20)]:
            attacker.send(data)
        attacker.send_multipart([b"a", b"b", b"c"])
        flooder = ctx.socket(zmq.DEALER)
        flooder.setsockopt(zmq.LINGER, 0)
        flooder.connect(s.bind)
        for _ in range(3000):
            flooder.send(b"\x93\x01\x02\x03")
        for k in range(2):
            push = ctx.socket(zmq.PUSH)
            push.setsockopt(zmq.LINGER, 0)
            push.connect(migration_address(out, k))
            for data in hostile_offers(10**9 + k, "tcp://127.0.0.1:1"):
                push.send(data)
            time.sleep(0.2)
            push.close()
        assert s.wait_server(120) == 0
        for p in s.robots.values():
            p.wait(30)
    finally:
        ctx.destroy(linger=0)
    assert [p.returncode for p in s.robots.values()] == [0, 0]
    summary = json.loads((out / "server-summary.json").read_text())
    assert summary["ticks"] == 800 and summary["drops"] == 0
    assert summary["garbage"] >= 5 and summary["banned"] >= 1
    log = (out / "server.log").read_text()
    assert "ignored bad message" in log and "floods" in log
    # a flood is counted exactly but logged sparingly (it used to be megabytes)
    assert len(log) < 30_000 and (out / "robot-0.log").stat().st_size < 30_000
    for k in range(2):
        assert_whole(out, k)
        assert json.loads((out / f"robot-{k}.json").read_text())["rejected"] >= 1
