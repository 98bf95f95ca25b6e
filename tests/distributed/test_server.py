"""The arena server's bookkeeping of clients, driven message by message without sockets
(docs/spec.md §3.4-§3.5, docs/wire-format.md "World protocol")."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
import zmq

from swarmevo.arena.config import ArenaConfig
from swarmevo.distributed import server as server_module
from swarmevo.distributed import world_protocol as wp
from swarmevo.distributed.server import ArenaServer

HELLO = wp.encode("hello", migrate="tcp://127.0.0.1:9", slot=-1)


class Frame:
    """What recv_multipart(copy=False) gives, for an insecure server."""

    def __init__(self, data: bytes) -> None:
        self.bytes = data

    def get(self, name: str):
        raise zmq.ZMQError(zmq.EINVAL)


@pytest.fixture
def server(monkeypatch):
    clock = SimpleNamespace(t=1000.0)
    monkeypatch.setattr(server_module, "time",
                        SimpleNamespace(monotonic=lambda: clock.t, sleep=time.sleep))
    s = ArenaServer(ArenaConfig(n_robots=2), bind="tcp://127.0.0.1:0")
    s.clock = clock
    yield s
    s._close()


def test_heartbeats_while_the_world_waits_for_robots_are_not_a_flood(server):
    rid = b"\x01" * 16
    for _ in range(200):  # 200 s of one heartbeat a second before the others join
        server._handle([Frame(rid), Frame(HELLO)])
        server.clock.t += 1.0
    assert server.stats["banned"] == 0 and server.live == [0]
    for _ in range(100):  # but 100 in one second are a flood
        server._handle([Frame(rid), Frame(HELLO)])
    assert server.stats["banned"] == 1 and server.live == []


def test_a_robot_reconnecting_with_a_new_route_keeps_its_slot_in_secure_mode(server):
    server.security = SimpleNamespace(insecure=False)
    key = b"k" * 40

    class Authenticated(Frame):
        def get(self, name: str):
            assert name == "User-Id"
            return key.decode()

    server._handle([Authenticated(b"\x01route-one"), Authenticated(HELLO)])
    server._handle([Authenticated(b"\x01route-two"), Authenticated(HELLO)])
    assert server.live == [0] and server.slots[0].route == b"\x01route-two"
    assert server.stats["joins"] == 1 and server.slots[0].key == key.decode()


# -- the world message models (swarmevo.io.schema Hello ... Stop) ------------------------
KEY = "k" * 40
OBS = {"tick": 1, "sensors": [0.0] * 12, "points": 1.0, "encounters": [[1, "a", True, KEY]]}


@pytest.mark.parametrize(("side", "t", "fields"), [
    ("robot", "hello", {"migrate": "", "slot": -1}),
    ("robot", "hello", {"migrate": "x" * 257, "slot": -1}),
    ("robot", "hello", {"migrate": "a", "slot": True}),
    ("robot", "act", {"tick": 3, "motors": [0.5, 1]}),
    ("robot", "act", {"tick": 3, "motors": [0.5, float("nan")]}),
    ("robot", "act", {"tick": 3, "motors": [0.5]}),
    ("robot", "bye", {"surplus": 1}),
    ("server", "welcome", {"robot": 1, "tick": 0, "session": "s" * 65, "max_rate": 0.1}),
    ("server", "welcome", {"robot": 1, "tick": 0, "session": "s", "max_rate": -0.1}),
    ("server", "obs", {**OBS, "sensors": [0.0] * 11}),
    ("server", "obs", {**OBS, "sensors": [0] * 12}),
    ("server", "obs", {**OBS, "points": True}),
    ("server", "obs", {**OBS, "encounters": [[1, "a", True, "k" * 39]]}),
    ("server", "obs", {**OBS, "encounters": [[1, "a", 1, KEY]]}),
    ("server", "obs", {**OBS, "encounters": [[1, "a", True]]}),
])
def test_world_messages_of_a_wrong_shape_are_refused(side, t, fields):
    # (an address over 256 characters is already refused by the msgpack reader)
    with pytest.raises(wp.ProtocolError, match=f"malformed {t} message|not msgpack"):
        wp.decode(wp.encode(t, **fields), side)


@pytest.mark.parametrize(("side", "t"), [("robot", "welcome"), ("server", "hello"),
                                         ("robot", "steal")])
def test_each_side_accepts_only_its_own_message_types(side, t):
    with pytest.raises(wp.ProtocolError, match="unexpected message type"):
        wp.decode(wp.encode(t), side)


def test_valid_world_messages_decode():
    m = wp.decode(wp.encode("act", tick=3, motors=[0.5, 2.0]), "robot")
    assert m["motors"] == [0.5, 1.0]  # clamped to [-1, 1] (docs/spec.md §4)
    assert wp.decode(wp.encode("obs", **OBS), "server")["encounters"] == OBS["encounters"]
    with pytest.raises(wp.ProtocolError, match="not a version 2"):
        wp.decode(wp.encode("bye").replace(b"\x02", b"\x03"), "robot")
