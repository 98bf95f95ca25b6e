"""Attacks on and faults of a running swarm, each reproduced against real processes on loopback
(docs/spec.md §3.4-§3.5; the security model is docs/wire-format.md, "Security")."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zmq

from swarmevo.algorithms.island import FitnessRecord
from swarmevo.distributed import world_protocol as wp
from swarmevo.distributed.api import robot_seed
from swarmevo.distributed.launcher import swarm, swarm_keys
from swarmevo.distributed.security import Security, make_keys, resolve_security
from swarmevo.distributed.wire import Message, encode
from swarmevo.genome import Genome
from tests.distributed.conftest import ARENA, migration_address, read_jsonl, robot_kwargs, wait_for

pytestmark = pytest.mark.slow


def text(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def listening(out: Path) -> None:
    wait_for(lambda: "arena server at" in text(out / "server.log"), 60, "the server to listen")


def client(ctx: zmq.Context, address: str, *, routing_id: bytes | None = None,
           security: Security | None = None, server_key: str | None = None) -> zmq.Socket:
    sock = ctx.socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    if routing_id is not None:
        sock.setsockopt(zmq.ROUTING_ID, routing_id)
    if security is not None:
        security.client(sock, server_key)
    sock.connect(address)
    return sock


def replies(sock: zmq.Socket, seconds: float) -> list[dict]:
    got, deadline = [], time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        if sock.poll(int(left * 1000)):
            got.append(wp.decode(sock.recv(), "server"))
    return got


HELLO = wp.encode("hello", migrate="tcp://127.0.0.1:9", slot=-1)


def test_predicted_routing_ids_cannot_abort_the_server(make_swarm):
    """libzmq numbers id-less peers 0x006b8b4567, 0x006b8b4568, ... in every
    process; a peer that takes those numbers used to make the next id-less
    connection trip an assertion (SIGABRT)."""
    s = make_swarm()
    s.start_server(seed=0, ticks=None, robots=2, arena={**ARENA, "n_robots": 2})
    listening(s.out)
    ctx = zmq.Context()
    try:
        squatters = []
        for high in (0, 0x80000000):
            for k in range(8):
                rid = b"\x00" + ((0x6B8B4567 + k) | high).to_bytes(4, "big")
                squatters.append(client(ctx, s.bind, routing_id=rid))
                squatters[-1].send(b"squat")
        time.sleep(0.5)
        honest = client(ctx, s.bind)  # no routing id of its own: libzmq numbers it
        honest.send(HELLO)
        got = replies(honest, 2.0)
        assert s.server.poll() is None, text(s.out / "server.log")[-2000:]
        assert [m["t"] for m in got][:1] == ["welcome"]
    finally:
        ctx.destroy(linger=0)


def test_authenticated_server_and_robots_ignore_strangers(make_swarm, tmp_path):
    """No key, or a key outside the swarm file: no slot, no message through, nothing counted."""
    s = make_swarm()
    swarm_keys(s.out, 2)
    s.secure = True
    s.start_server(seed=3, ticks=600, robots=2, arena={**ARENA, "n_robots": 2}, wait_for=2)
    listening(s.out)
    stranger = make_keys(tmp_path / "other", 1)
    outsider = resolve_security(key=stranger["keys"]["robot-0"], swarm=stranger["swarm"],
                                insecure=False, role="robot", addresses={})
    server_key = json.loads((s.out / "keys" / "swarm.json").read_text())["server"]
    ctx = zmq.Context()
    try:
        plain = client(ctx, s.bind)
        curved = client(ctx, s.bind, security=outsider, server_key=server_key)
        for sock in (plain, curved):
            try:
                sock.send(HELLO, zmq.NOBLOCK)
            except zmq.Again:
                pass
        for k in range(2):
            s.start_robot(k, seed=robot_seed(3, k), **robot_kwargs())
        wait_for(lambda: all("(migration " in text(s.out / f"robot-{k}.log") for k in range(2)),
                 60, "robots to join")
        push = ctx.socket(zmq.PUSH)
        push.setsockopt(zmq.LINGER, 0)
        push.connect(migration_address(s.out, 0))
        offer = encode(Message("offer", 1, "tcp://127.0.0.1:1",
                               Genome.random(np.random.default_rng(0)), FitnessRecord(1.0)))
        try:
            push.send(offer, zmq.NOBLOCK)
        except zmq.Again:
            pass
        assert replies(plain, 0.5) == [] and replies(curved, 0.5) == []
        assert s.wait_server(120) == 0
        for p in s.robots.values():
            p.wait(30)
    finally:
        ctx.destroy(linger=0)
    assert [p.returncode for p in s.robots.values()] == [0, 0]
    summary = json.loads((s.out / "server-summary.json").read_text())
    assert summary["joins"] == 2 and summary["garbage"] == 0 and summary["ticks"] == 600
    for k in range(2):
        assert json.loads((s.out / f"robot-{k}.json").read_text())["rejected"] == 0


def test_silent_member_loses_its_slot_and_is_refused(make_swarm):
    """A member that joins and never acts stalls the world once or twice, then
    is refused for growing periods instead of stalling every tick."""
    s = make_swarm()
    keys = swarm_keys(s.out, 3)
    s.secure = True
    s.start_server(seed=3, ticks=None, robots=3, arena={**ARENA, "n_robots": 3}, wait_for=2,
                   robot_timeout=1.0, ban_seconds=4.0)
    for k in range(2):
        s.start_robot(k, seed=robot_seed(3, k), **robot_kwargs())
    rows = s.out / "robot-0.evaluations.jsonl"
    wait_for(lambda: len(read_jsonl(rows)) >= 1, 90, "the world to tick")
    sec = resolve_security(key=keys / "robot-2.key", swarm=keys / "swarm.json",
                           insecure=False, role="robot", addresses={})
    ctx = zmq.Context()
    kinds: list[str] = []
    try:
        silent = client(ctx, s.bind, security=sec, server_key=sec.server_key)
        deadline = time.monotonic() + 60
        while "full" not in kinds and time.monotonic() < deadline:
            try:
                silent.send(HELLO, zmq.NOBLOCK)
            except zmq.Again:
                pass
            kinds += [m["t"] for m in replies(silent, 0.3)]
        before = len(read_jsonl(rows))
        # refused, it stalls nobody: the world goes on at full speed
        wait_for(lambda: len(read_jsonl(rows)) > before, 30, "the world to go on")
        s.server.terminate()
        assert s.wait_server(30) == 143
    finally:
        ctx.destroy(linger=0)
    summary = json.loads((s.out / "server-summary.json").read_text())
    log = text(s.out / "server.log")
    assert "welcome" in kinds and "full" in kinds
    assert "refused for" in log and summary["drops"] >= 2
    # it got in a few times, then no more: counted from its own welcomes (the
    # server's join count also has the honest robots' rejoins, which a loaded
    # machine causes when a robot misses robot_timeout)
    assert kinds.count("welcome") <= 3


def test_a_member_gone_silent_loses_its_lease_long_before_robot_timeout(make_swarm):
    """Live robots send heartbeats even when busy; one that sends nothing is gone."""
    s = make_swarm()
    keys = swarm_keys(s.out, 3)
    s.secure = True
    s.start_server(seed=3, ticks=None, robots=3, arena={**ARENA, "n_robots": 3}, wait_for=2,
                   robot_timeout=60.0, lease=1.5)
    for k in range(2):
        s.start_robot(k, seed=robot_seed(3, k), **robot_kwargs())
    rows = s.out / "robot-0.evaluations.jsonl"
    wait_for(lambda: len(read_jsonl(rows)) >= 1, 90, "the world to tick")
    sec = resolve_security(key=keys / "robot-2.key", swarm=keys / "swarm.json",
                           insecure=False, role="robot", addresses={})
    ctx = zmq.Context()
    try:
        gone = client(ctx, s.bind, security=sec, server_key=sec.server_key)
        gone.send(HELLO)
        got: list[dict] = []
        wait_for(lambda: got.extend(replies(gone, 0.2)) or any(m["t"] == "obs" for m in got),
                 30, "a percept")
        assert got[0]["t"] == "welcome"
        tick = next(m["tick"] for m in got if m["t"] == "obs")
        gone.send(wp.encode("act", tick=tick, motors=[0.0, 0.0]))  # it took part once...
        t0 = time.monotonic()  # ... and then died
        wait_for(lambda: "dropped: silent for" in text(s.out / "server.log"), 30, "the drop")
        assert time.monotonic() - t0 < 15  # robot_timeout would have been 60 s
        before = len(read_jsonl(rows))
        wait_for(lambda: len(read_jsonl(rows)) > before, 30, "the world to go on")
    finally:
        ctx.destroy(linger=0)
        s.server.terminate()
        s.wait_server(30)
    for k in range(2):  # the live robots, busy or waiting, never lost their slots
        assert f"robot {k} dropped" not in text(s.out / "server.log")


def test_a_member_acting_for_a_tick_to_come_squats_no_slot(make_swarm):
    """One act for tick 2^62 used to make a member never late and never dropped
    (slots full, every encounter with it a timeout); now it is garbage: the
    member, heartbeating but not acting on the world's tick, loses its slot and
    the next member gets it."""
    s = make_swarm()
    s.start_server(seed=3, ticks=None, robots=2, arena={**ARENA, "n_robots": 2}, wait_for=1,
                   robot_timeout=2.0, ban_seconds=60.0)
    s.start_robot(0, seed=robot_seed(3, 0), **robot_kwargs())
    rows = s.out / "robot-0.evaluations.jsonl"
    wait_for(lambda: len(read_jsonl(rows)) >= 1, 90, "the world to tick")
    ctx = zmq.Context()
    try:
        squatter = client(ctx, s.bind)
        squatter.send(HELLO)
        got: list[dict] = []
        wait_for(lambda: got.extend(replies(squatter, 0.2)) or any(
            m["t"] == "welcome" for m in got), 30, "the squatter's welcome")
        squatter.send(wp.encode("act", tick=2**62, motors=[0.0, 0.0]))
        dropped = "robot 1 dropped"

        def heartbeat_until_dropped() -> bool:
            squatter.send(HELLO)
            replies(squatter, 0.2)
            return dropped in text(s.out / "server.log")

        wait_for(heartbeat_until_dropped, 60, "the squatter to lose its slot")
        newcomer = client(ctx, s.bind)
        newcomer.send(HELLO)
        seen: list[dict] = []
        wait_for(lambda: seen.extend(replies(newcomer, 0.2)) or any(
            m["t"] == "welcome" for m in seen), 30, "a welcome for the next member")
    finally:
        ctx.destroy(linger=0)
        s.server.terminate()
        s.wait_server(30)
    summary = json.loads((s.out / "server-summary.json").read_text())
    assert summary["garbage"] >= 1
    assert "the world is at tick" in text(s.out / "server.log")


def test_robots_survive_a_server_restart_and_resume_from_their_checkpoints(make_swarm):
    s = make_swarm()
    swarm_keys(s.out, 2)
    s.secure = True
    arena = {**ARENA, "n_robots": 2}
    s.start_server(seed=3, ticks=None, robots=2, arena=arena, robot_timeout=3.0)
    for k in range(2):
        s.start_robot(k, seed=robot_seed(3, k), **robot_kwargs(idle_timeout=2.0,
                                                               reconnect_timeout=60.0))
    rows = [s.out / f"robot-{k}.evaluations.jsonl" for k in range(2)]
    wait_for(lambda: all(len(read_jsonl(r)) >= 3 for r in rows), 90, "evaluations")
    s.server.kill()  # no goodbye: the robots just stop hearing from it
    s.server.wait(10)
    time.sleep(1.0)
    s.start_server(seed=4, ticks=600, robots=2, arena=arena, robot_timeout=3.0)
    assert s.wait_server(120) == 0, text(s.out / "server.log")[-3000:]
    for p in s.robots.values():
        p.wait(30)
    assert [p.returncode for p in s.robots.values()] == [0, 0]
    for k in range(2):
        log = text(s.out / f"robot-{k}.log")
        assert "resuming from the checkpoint" in log and "Traceback" not in log
        summary = json.loads((s.out / f"robot-{k}.json").read_text())
        assert summary["restarts"] == 1
        ticks = [r["tick"] for r in read_jsonl(rows[k])]
        assert ticks == sorted(set(ticks))  # never a tick twice, never back in time
        assert summary["evaluations"] == len(ticks)  # counters carried over the restart
    assert json.loads((s.out / "server-summary.json").read_text())["joins"] == 2


def busy_port() -> tuple[socket.socket, int]:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    return s, s.getsockname()[1]


def test_swarm_whose_robots_all_fail_exits_nonzero_within_seconds(tmp_path):
    holder, port = busy_port()
    try:
        t0 = time.monotonic()
        result = swarm(robots=2, ticks=None, out=tmp_path / "s", evaluation_ticks=100,
                       migrate_bind=f"tcp://127.0.0.1:{port}")
        took = time.monotonic() - t0
    finally:
        holder.close()
    assert result["failed"] == ["robot-0", "robot-1"] and result["stopped_by"] == ["robots"]
    assert took < 30
    assert result["exit_codes"]["server"] is not None  # stopped, not left listening
    assert "cannot listen" in text(tmp_path / "s" / "robot-0.log")


def test_swarm_whose_server_fails_stops_its_robots_and_exits_nonzero(tmp_path):
    holder, port = busy_port()
    try:
        t0 = time.monotonic()
        result = swarm(robots=2, ticks=None, out=tmp_path / "s", evaluation_ticks=100,
                       bind=f"tcp://127.0.0.1:{port}")
        took = time.monotonic() - t0
    finally:
        holder.close()
    assert result["failed"] == ["server"] and took < 30
    assert all(c is not None for c in result["exit_codes"].values())  # nobody left running
    assert "cannot listen" in text(tmp_path / "s" / "server.log")


def test_swarm_checks_the_arena_before_starting_anything(tmp_path):
    with pytest.raises(ValueError):
        swarm(robots=2, out=tmp_path / "s", arena={"migration_range": -1.0})
    assert not (tmp_path / "s" / "server.log").exists()


def cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarmevo.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ, PYTHONUNBUFFERED="1"))


def test_swarm_refuses_bad_populations_before_starting_anything(tmp_path):
    pop = tmp_path / "empty.json"
    pop.write_text(json.dumps({"format": "swarmevo-population", "version": 1,
                               "layout": {"n_inputs": 12, "n_outputs": 2, "id_space": 1000},
                               "islands": [[]]}))
    other = tmp_path / "other-layout.json"
    other.write_text(json.dumps({"format": "swarmevo-population", "version": 1,
                                 "layout": {"n_inputs": 3, "n_outputs": 2, "id_space": 1000},
                                 "islands": [[]]}))
    for f in (pop, other):
        t0 = time.monotonic()
        r = cli("swarm", "--robots", "2", "--out", str(tmp_path / f.stem), "--population", str(f))
        assert r.returncode == 2, r.stderr
        assert r.stderr.startswith("swarmevo: error:") and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / f.stem / "server.log").exists()
        assert time.monotonic() - t0 < 30


def test_sigterm_stops_the_whole_swarm(tmp_path):
    out = tmp_path / "s"
    p = subprocess.Popen([sys.executable, "-m", "swarmevo.cli", "swarm", "--robots", "2",
                          "--ticks", "10000000", "--eval-ticks", "100", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: all("(migration " in text(out / f"robot-{k}.log") for k in range(2)),
                 90, "robots to join")
        ports = [int(m) for m in re.findall(r"tcp://127\.0\.0\.1:(\d+)",
                                            text(out / "server.log") + text(out / "robot-0.log"))]
        p.send_signal(signal.SIGTERM)
        p.wait(20)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)
    assert p.returncode == 143
    for port in set(ports):  # nobody listens there any more
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", port))


@pytest.mark.parametrize("args, message", [
    (["robot", "--connect", "tcp://127.0.0.1", "--insecure"], "expected tcp://HOST:PORT"),
    (["robot", "--connect", "tcp://127.0.0.1:5570"], "no keys"),
    (["arena-server", "--bind", "tcp://0.0.0.0:5570", "--insecure"], "only allowed on loopback"),
    (["arena-server", "--bind", "tcp://127.0.0.1:{busy}", "--insecure"], "cannot listen"),
])
def test_address_and_key_mistakes_are_one_line_errors(args, message):
    holder, port = busy_port()
    try:
        r = cli(*[a.format(busy=port) for a in args])
    finally:
        holder.close()
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and message in r.stderr, r.stderr


def test_keys_command_makes_a_usable_swarm(tmp_path):
    r = cli("keys", "--out", str(tmp_path / "k"), "--robots", "2")
    assert r.returncode == 0, r.stderr
    made = json.loads(r.stdout)
    for name in ("server", "robot-0", "robot-1"):
        resolve_security(key=made["keys"][name], swarm=made["swarm"], insecure=False,
                         role="server" if name == "server" else "robot", addresses={})
    assert cli("keys", "--out", str(tmp_path / "k"), "--robots", "2").returncode == 2
