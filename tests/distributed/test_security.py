"""Keys, swarm files, CURVE transports, immigration limits and log limits (docs/spec.md §3.4-§3.5, docs/wire-format.md).

Each test reproduces an attack or fault that worked before the security
model existed (docs/wire-format.md, "Security"); all traffic is on loopback.
"""

from __future__ import annotations

import logging
import os
import socket
import stat
import threading
import time

import numpy as np
import pytest
import zmq

from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.distributed.exchange import Endpoint, ImmigrationLimits
from swarmevo.distributed.logs import LogLimiter
from swarmevo.distributed.security import (
    KeyPair,
    Security,
    SwarmFile,
    check_address,
    is_loopback,
    make_keys,
    resolve_security,
)
from swarmevo.distributed.transport import InProcessHub, InProcessTransport, ZmqTransport
from swarmevo.distributed.wire import Message, encode
from swarmevo.distributed.world import routing_id
from swarmevo.genome import Genome

PARAMS = IslandParams(mu=4)


def island(seed: int) -> Island:
    return Island.random(PARAMS, np.random.default_rng(seed))


@pytest.fixture
def keys(tmp_path):
    made = make_keys(tmp_path / "keys", 3)
    sec = {n: resolve_security(key=p, swarm=made["swarm"], insecure=False,
                               role="server" if n == "server" else "robot", addresses={})
           for n, p in made["keys"].items()}
    return made, sec


# -- key files ---------------------------------------------------------------------


def test_make_keys_writes_private_key_files_and_a_swarm_file(tmp_path, keys):
    made, _ = keys
    for path in made["keys"].values():
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        KeyPair.load(path)
    members = SwarmFile.load(made["swarm"])
    assert sorted(members.robots) == ["robot-0", "robot-1", "robot-2"]
    assert members.server == KeyPair.load(made["keys"]["server"]).public
    with pytest.raises(ValueError, match="exists"):
        make_keys(tmp_path / "keys", 3)  # never overwritten by accident


def test_key_and_role_mistakes_are_one_line_errors(tmp_path, keys):
    made, _ = keys
    with pytest.raises(ValueError, match="no keys"):
        resolve_security(key=None, swarm=None, insecure=False, role="robot", addresses={})
    with pytest.raises(ValueError, match="not the server key"):
        resolve_security(key=made["keys"]["robot-0"], swarm=made["swarm"], insecure=False,
                         role="server", addresses={})
    with pytest.raises(ValueError, match="not a robot"):
        resolve_security(key=made["keys"]["server"], swarm=made["swarm"], insecure=False,
                         role="robot", addresses={})
    # robot-0's key under robot-1's name: its key is listed, but not under that name
    renamed = KeyPair.load(made["keys"]["robot-0"])
    impostor = KeyPair("robot-1", renamed.public, renamed.secret).save(tmp_path / "r.key")
    with pytest.raises(ValueError, match="calls itself 'robot-1'.*lists its key as 'robot-0'"):
        resolve_security(key=impostor, swarm=made["swarm"], insecure=False, role="robot",
                         addresses={})
    bad = tmp_path / "bad.key"
    bad.write_text('{"format": "swarmevo-key", "v": 1, "name": "x", "public": "a", "secret": "b"}')
    with pytest.raises(ValueError, match="not a CURVE key"):
        KeyPair.load(bad)


def test_insecure_is_refused_off_loopback():
    for address in ("tcp://0.0.0.0:5570", "tcp://192.168.1.5:5570", "tcp://*:5570"):
        assert not is_loopback(address)
        with pytest.raises(ValueError, match="only allowed on loopback"):
            resolve_security(key=None, swarm=None, insecure=True, role="server",
                             addresses={"--bind": address})
    for address in ("tcp://127.0.0.1:5570", "tcp://localhost:1", "tcp://[::1]:5", "ipc:///tmp/x"):
        assert is_loopback(address)
    assert resolve_security(key=None, swarm=None, insecure=True, role="robot",
                            addresses={"--connect": "tcp://127.0.0.1:5570"}).insecure


@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "foo://x", "tcp://127.0.0.1:99999",
                                     "tcp://no-such-host.invalid:5570", "5570"])
def test_malformed_addresses_are_one_line_errors(address):
    with pytest.raises(ValueError) as e:
        check_address(address, "--connect", bind=False)
    assert "\n" not in str(e.value) and address in str(e.value)


def test_busy_address_is_a_one_line_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ValueError, match=f"cannot listen on tcp://127.0.0.1:{port}"):
            ZmqTransport(f"tcp://127.0.0.1:{port}")


def test_routing_ids_are_unpredictable_and_outside_libzmq_numbering():
    ids = {routing_id() for _ in range(200)}
    assert len(ids) == 200
    assert all(len(i) == 16 and i[0] != 0 for i in ids)  # 0x00... is libzmq's own numbering


# -- CURVE transports ----------------------------------------------------------------


def exchange_in_threads(a: Endpoint, b: Endpoint, xid: int, key_a, key_b):
    out = {}
    t = threading.Thread(target=lambda: out.setdefault(
        "b", b.exchange(xid, a.address, False, key_a)))
    t.start()
    out["a"] = a.exchange(xid, b.address, True, key_b)
    t.join(10)
    return out


def test_authenticated_exchange_between_swarm_members(keys):
    _, sec = keys
    a = Endpoint(island(1), ZmqTransport(security=sec["robot-0"]), timeout=5.0)
    b = Endpoint(island(2), ZmqTransport(security=sec["robot-1"]), timeout=5.0)
    try:
        out = exchange_in_threads(a, b, 7, sec["robot-0"].public, sec["robot-1"].public)
        assert out == {"a": "done", "b": "done"}
        assert a.island.migrations == b.island.migrations == 1
    finally:
        a.close()
        b.close()


def test_unauthenticated_peer_cannot_deliver_anything(keys, tmp_path):
    """Plain TCP and a CURVE key outside the swarm file both fail the handshake."""
    _, sec = keys
    robot = Endpoint(island(1), ZmqTransport(security=sec["robot-0"]), timeout=5.0)
    stranger = make_keys(tmp_path / "other", 1)
    outsider = resolve_security(key=stranger["keys"]["robot-0"], swarm=stranger["swarm"],
                                insecure=False, role="robot", addresses={})
    before = robot.island.population
    ctx = zmq.Context()
    try:
        robot.begin(5, "tcp://127.0.0.1:1", initiator=False, key=sec["robot-1"].public)
        offer = encode(Message("offer", 5, "tcp://127.0.0.1:1", island(9).population[0],
                               FitnessRecord(1.0)))
        plain = ctx.socket(zmq.PUSH)
        plain.setsockopt(zmq.LINGER, 0)
        plain.connect(robot.address)
        wrong = ctx.socket(zmq.PUSH)
        wrong.setsockopt(zmq.LINGER, 0)
        Security(outsider.key).client(wrong, sec["robot-0"].public)
        wrong.connect(robot.address)
        for sock in (plain, wrong):
            try:
                sock.send(offer, zmq.NOBLOCK)
            except zmq.Again:
                pass  # nothing to send to: the handshake never completed
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            assert robot.transport.recv_from(0.1) is None
        assert robot.rejected == 0 and robot.island.population == before
    finally:
        ctx.destroy(linger=0)
        robot.close()


def test_member_forging_another_members_sender_is_rejected(keys):
    """Robot 2 (a valid member) answers exchange 11 pretending to be robot 1."""
    _, sec = keys
    a = Endpoint(island(1), ZmqTransport(security=sec["robot-0"]), timeout=5.0)
    forger = ZmqTransport(security=sec["robot-2"])
    real = ZmqTransport(security=sec["robot-1"])
    try:
        pa = a.island.population
        a.begin(11, real.address, initiator=True, key=sec["robot-1"].public)
        forged = encode(Message("answer", 11, real.address, island(5).population[0],
                                FitnessRecord(1.0)))
        assert forger.send(a.address, forged, sec["robot-0"].public)
        deadline = time.monotonic() + 3
        while a.rejected == 0 and time.monotonic() < deadline:
            a.pump(0.1)
        assert a.rejected == 1 and a.island.population == pa and 11 not in a.outcomes
    finally:
        a.close()
        forger.close()
        real.close()


def test_in_process_forged_sender_is_rejected():
    hub = InProcessHub()
    a = Endpoint(island(1), InProcessTransport(hub, "a"))
    peer, third = InProcessTransport(hub, "peer"), InProcessTransport(hub, "third")
    a.begin(3, peer.address, initiator=True)
    third.send(a.address, encode(Message("answer", 3, peer.address, island(5).population[0],
                                         FitnessRecord(1.0))))
    a.pump()
    assert a.rejected == 1 and 3 not in a.outcomes


# -- limits of the EA ------------------------------------------------------------------


def hostile_genome(n_links: int = 16000) -> Genome:
    """As many links as the wire allows: all from inputs/outputs into hidden ids."""
    rng = np.random.default_rng(0)
    src = np.repeat(np.arange(998, 1014), 1000)[:n_links]
    dst = np.tile(np.arange(1000), 16)[:n_links]
    return Genome.from_arrays(np.zeros(0, np.int64), np.zeros(0), src, dst,
                              rng.uniform(-1, 1, n_links))


@pytest.mark.parametrize("initiator", [True, False])
@pytest.mark.parametrize("what", ["size", "record"])
def test_hostile_but_valid_immigrants_are_refused_and_counted(initiator, what):
    hub = InProcessHub()
    a = Endpoint(island(1), InProcessTransport(hub, "a"),
                 immigration=ImmigrationLimits(max_score=101.0))
    raw = InProcessTransport(hub, "attacker")
    genome = hostile_genome() if what == "size" else island(5).population[0]
    record = FitnessRecord(1.0) if what == "size" else FitnessRecord(1e6)
    assert len(hostile_genome()) == 16000
    pa, ra = a.island.population, a.island.records
    if initiator:
        a.begin(2, raw.address, initiator=True)
        assert raw.recv(0) is not None  # our offer
        raw.send(a.address, encode(Message("answer", 2, raw.address, genome, record)))
    else:
        a.begin(2, raw.address, initiator=False)
        raw.send(a.address, encode(Message("offer", 2, raw.address, genome, record)))
    a.pump()
    assert a.outcomes[2] == "refused" and a.refused == 1 and a.refusals == {what: 1}
    assert a.island.population == pa and a.island.records == ra
    reply = raw.recv(0)
    assert reply is not None and b'"abort"'[1:-1] in reply  # the peer is told at once


def test_limits_accept_what_a_robot_can_earn():
    limits = ImmigrationLimits(max_score=101.0)
    isl = island(1)
    g = isl.population[0]
    assert limits.check(g, FitnessRecord(100.0, 3.0, 300.0), isl) is None
    assert "offspring score sum" in limits.check(g, FitnessRecord(50.0, 1.0, 500.0), isl)
    assert "own score" in limits.check(g, FitnessRecord(-1.0), isl)
    assert ImmigrationLimits().check(g, FitnessRecord(1e6), isl) is None  # no score bound given


# -- rate-limited logs -----------------------------------------------------------------


def test_flood_of_bad_messages_is_counted_exactly_but_logged_sparingly(caplog):
    hub = InProcessHub(max_queue=10_000)
    a = Endpoint(island(1), InProcessTransport(hub, "a"))
    raw = InProcessTransport(hub, "flood")
    with caplog.at_level(logging.WARNING, logger="swarmevo.distributed.exchange"):
        for _ in range(5000):
            raw.send(a.address, b"\xff" * 64)
        while a.pump():
            pass
    assert a.rejected == 5000
    assert len(caplog.records) <= 10


def test_log_limiter_reports_what_it_held_back(caplog):
    clock = [0.0]
    lim = LogLimiter(logging.getLogger("t"), burst=2, period=10.0, clock=lambda: clock[0])
    with caplog.at_level(logging.WARNING, logger="t"):
        assert [lim.warning("bad %d", i) for i in range(5)] == [True, True, False, False, False]
        assert lim.warning("floods %d", 1)  # another kind of line has its own budget
        clock[0] = 11.0
        assert lim.warning("bad %d", 9)
    assert caplog.records[-1].getMessage() == "bad 9 (and 3 more like it not logged)"


def test_size_bound_cannot_ratchet_past_the_ceiling():
    # an island that already holds a big member (say, an accepted immigrant) still
    # refuses a genome 4 times as big once the absolute ceiling is passed
    rng = np.random.default_rng(3)
    big = Genome.random(rng, "H", hidden=40)  # 42 x 54 = 2,268 links + 40 nodes
    isl = Island([big] * 10, IslandParams(), 0)
    limits = ImmigrationLimits()
    assert limits.check(big, FitnessRecord(1.0), isl) is None
    bigger = Genome.random(rng, "H", hidden=60)  # 62 x 74 + 60 = 4,648 > 4,096 genes
    why = limits.check(bigger, FitnessRecord(1.0), isl)
    assert why is not None and "ceiling is 4096" in why
    # without the ceiling the relative bound alone (4 x 2,308) would have let it in
    assert ImmigrationLimits(max_genes=10**9).check(bigger, FitnessRecord(1.0), isl) is None
    with pytest.raises(ValueError, match="max_genes"):
        ImmigrationLimits(max_genes=10)
