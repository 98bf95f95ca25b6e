"""What a robot brain sees of its world: sensors in, motors out, points, encounters.

The brain (``brain.py``) talks only to :class:`World`, so it runs unchanged on
a real robot: implement ``connect``/``sense``/``act`` over the robot's own
sensor and motor drivers and its range-limited link (docs/spec.md §3 migration range).
:class:`ArenaClient` is the implementation for the arena server
(``world_protocol.py``).
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import zmq

from swarmevo.distributed import world_protocol as wp
from swarmevo.distributed.logs import LogLimiter
from swarmevo.distributed.security import Security, check_address
from swarmevo.errors import SwarmError

__all__ = ["ArenaClient", "Encounter", "Percept", "World", "WorldGone", "WorldRestarted",
           "routing_id"]

log = logging.getLogger(__name__)


class WorldGone(RuntimeError):
    """The world cannot be reached (refused, full, or silent too long)."""


class WorldRestarted(RuntimeError):
    """The world came back as a new run (the server restarted): what the
    robot was evaluating is void; it resumes from its checkpoint. ``tick``:
    the new world's tick."""

    def __init__(self, tick: int, robot: int) -> None:
        super().__init__(f"the world restarted (tick {tick}, robot {robot})")
        self.tick, self.robot = tick, robot


@dataclass(frozen=True)
class Encounter:
    """Another robot in migration range (docs/spec.md §3): exchange ``xid`` with ``peer``.

    Both robots get the same ``xid``; exactly one of them has ``initiator``.
    """

    xid: int
    peer: str
    initiator: bool
    key: str = ""  # the peer's authenticated public key ("" when the world has none)


@dataclass(frozen=True)
class Percept:
    """One tick as the robot sees it.

    ``sensors``: the 12 inputs of docs/spec.md §4 for this tick; ``points``: performance
    points gained since the previous percept (docs/spec.md §4 stations); ``encounters``:
    robots met since the previous percept.
    """

    tick: int
    sensors: np.ndarray
    points: float
    encounters: tuple[Encounter, ...] = ()


class World(ABC):
    """A robot's body and surroundings (see module docstring)."""

    @abstractmethod
    def connect(self, migration_address: str) -> int:
        """Join; returns the robot's index (or any stable id) in this world."""

    @abstractmethod
    def sense(self) -> Percept | None:
        """Block until the next tick's percept; None when the world has ended."""

    @abstractmethod
    def act(self, motors: np.ndarray) -> None:
        """Motor commands (left, right) in [-1, 1] for the tick just sensed."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Leave the world."""


def routing_id() -> bytes:
    """A fresh unpredictable ZeroMQ routing id: 16 bytes, the first never 0.

    ROUTER sockets number peers without an id of their own 0x00 + a
    predictable counter; a peer that takes the next such number makes the
    ROUTER abort when the next id-less peer connects. Ids of our own are
    never in that space and cannot be guessed.
    """
    return bytes([1 + secrets.randbelow(255)]) + secrets.token_bytes(15)


class ArenaClient(World):
    """The arena server as a world, over a ZeroMQ DEALER socket.

    ``slot``: the robot index to ask for (-1: any). ``security``: our key pair
    and the server's public key (CURVE); None: plain TCP (insecure, loopback).

    Liveness (docs/wire-format.md, "World protocol"): whenever ``heartbeat``
    seconds pass without a message to the server (waiting for a percept, or
    busy: a genome exchange, a checkpoint, a compilation) a background thread
    sends ``hello`` again, which keeps the slot's lease and finds out whether
    the server restarted; after
    ``idle_timeout`` seconds of silence it counts the world as gone and keeps
    saying hello with exponential backoff (up to ``backoff_max`` s apart) until
    ``reconnect_timeout`` seconds have passed, then raises :class:`WorldGone`.
    A welcome from a new server run raises :class:`WorldRestarted` from
    ``sense``.
    """

    def __init__(self, address: str, *, slot: int = -1, idle_timeout: float = 30.0,
                 heartbeat: float = 1.0, reconnect_timeout: float = 60.0,
                 backoff_max: float = 5.0, security: Security | None = None,
                 context: zmq.Context | None = None, stop_when=None) -> None:
        check_address(address, "arena server address", bind=False)
        self.address = address
        self.slot = slot
        self.idle_timeout, self.heartbeat = idle_timeout, heartbeat
        self.reconnect_timeout, self.backoff_max = reconnect_timeout, backoff_max
        self.stop_when = stop_when  # polled: True ends the world as if the server said stop
        self.security = Security() if security is None else security
        self._own_context = context is None
        self.context = zmq.Context() if context is None else context
        self.sock = self.context.socket(zmq.DEALER)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.MAXMSGSIZE, 64 * 1024)
        self.sock.setsockopt(zmq.ROUTING_ID, routing_id())
        self.sock.setsockopt(zmq.IMMEDIATE, 1)  # no queue for a server that is not there
        self.sock.setsockopt(zmq.RECONNECT_IVL, 100)
        self.sock.setsockopt(zmq.RECONNECT_IVL_MAX, int(backoff_max * 1000))
        self.sock.setsockopt(zmq.SNDHWM, 64)
        if not self.security.insecure:
            self.security.client(self.sock, self.security.server_key)
        try:
            self.sock.connect(address)
        except zmq.ZMQError as e:
            self.sock.close(linger=0)
            raise SwarmError(f"cannot connect to {address}: {e.strerror}") from None
        self.robot: int | None = None
        self.session: str | None = None
        self.max_rate: float | None = None
        self._migrate = ""
        self._tick: int | None = None
        self.rejected = 0
        self.reconnects = 0
        self._warn = LogLimiter(log)
        self._lock = threading.Lock()  # the socket is used by us and the heartbeat thread
        self._last_send = time.monotonic()
        self._gone = False  # the server is silent: hellos follow the backoff, not the beat
        self._closing = threading.Event()
        self._beat = threading.Thread(target=self._heartbeats, daemon=True,
                                      name="swarmevo-heartbeat")
        self._beat.start()

    def _heartbeats(self) -> None:
        while not self._closing.wait(self.heartbeat / 4):
            if (self.robot is not None and not self._gone
                    and time.monotonic() - self._last_send >= self.heartbeat):
                self._hello()

    def _send(self, data: bytes) -> bool:
        with self._lock:
            if self._closing.is_set():
                return False
            self._last_send = time.monotonic()
            try:
                self.sock.send(data, zmq.NOBLOCK)
                return True
            except zmq.ZMQError:  # not connected (IMMEDIATE) or queue full: try later
                return False

    def _poll_recv(self, timeout: float) -> bytes | None:
        with self._lock:
            if self.sock.poll(max(1, int(timeout * 1000))):
                try:
                    return self.sock.recv(zmq.NOBLOCK)
                except zmq.Again:
                    return None
        return None

    def _hello(self) -> None:
        self._send(wp.encode("hello", migrate=self._migrate, slot=self.slot))

    def _recv(self) -> dict:
        """Next valid server message; heartbeats and reconnects meanwhile."""
        start = time.monotonic()
        gone_since: float | None = None
        wait = self.heartbeat
        while True:
            if self.stop_when is not None and self.stop_when():
                return {"t": "stop", "v": wp.VERSION}
            data = self._poll_recv(min(wait, 0.1))
            if data is not None:
                self._gone = False
                try:
                    return wp.decode(data, "server")
                except wp.ProtocolError as e:
                    self.rejected += 1
                    self._warn.warning("ignored a bad message from the server: %s", e)
                    continue
            now = time.monotonic()
            if gone_since is None and now - start >= self.idle_timeout:
                gone_since, self._gone = now, True
                self._warn.warning("no message from %s in %.0f s: reconnecting", self.address,
                                   self.idle_timeout)
            if gone_since is not None and now - gone_since >= self.reconnect_timeout:
                hint = ""
                if self.session is None:  # never got in: most often a key mismatch
                    hint = ("; is it running, and with the server key of our swarm file?"
                            if not self.security.insecure else
                            "; is it running, and with --insecure like us?")
                raise WorldGone(f"the arena server at {self.address} is gone "
                                f"(silent for {now - start:.0f} s){hint}")
            if now - self._last_send >= wait:
                self._hello()
                if gone_since is not None:
                    wait = min(self.backoff_max, wait * 2)

    def _welcomed(self, m: dict) -> bool:
        """Take a welcome; True if it comes from a new run of the server."""
        new = self.session is not None and m["session"] != self.session
        if new:
            self._tick = None  # a new world counts from its own start
        self.robot, self.session = int(m["robot"]), m["session"]
        self.max_rate = float(m["max_rate"])
        return new

    def connect(self, migration_address: str) -> int:
        self._migrate = migration_address
        self._hello()
        deadline = time.monotonic() + self.idle_timeout + self.reconnect_timeout
        while True:
            m = self._recv()
            if m["t"] == "welcome":
                self._welcomed(m)
                return int(self.robot)
            if self.stop_when is not None and self.stop_when():
                raise WorldGone("stopped before the arena admitted us")
            if time.monotonic() > deadline:
                raise WorldGone(f"the arena at {self.address} did not admit us ({m['t']})")
            if m["t"] in ("full", "stop"):
                time.sleep(min(self.backoff_max, 1.0))  # a slot may come free: ask again
                self._hello()

    def sense(self) -> Percept | None:
        while True:
            m = self._recv()
            if m["t"] == "stop":
                return None
            if m["t"] == "welcome":
                if self._welcomed(m):
                    self.reconnects += 1
                    raise WorldRestarted(int(m["tick"]), int(self.robot))
                continue
            if m["t"] == "full":
                self._warn.warning("the arena at %s no longer has a slot for us; retrying",
                                   self.address)
                time.sleep(min(self.backoff_max, 1.0))
                self._hello()
                continue
            if m["t"] != "obs" or (self._tick is not None and m["tick"] <= self._tick):
                continue  # a percept resent after a reconnect that we did get after all
            self._tick = int(m["tick"])
            return Percept(
                self._tick, np.array(m["sensors"], dtype=np.float64), float(m["points"]),
                tuple(Encounter(int(x), str(p), bool(i), str(k))
                      for x, p, i, k in m["encounters"]))

    def act(self, motors: np.ndarray) -> None:
        left, right = (float(v) for v in np.asarray(motors, dtype=np.float64).reshape(2))
        self._send(wp.encode("act", tick=self._tick, motors=[left, right]))

    def close(self) -> None:
        self._send(wp.encode("bye"))
        self._closing.set()
        self._beat.join(5)
        self.sock.close(linger=100)
        if self._own_context:
            self.context.term()
