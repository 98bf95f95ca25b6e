"""What a robot brain sees of its world: sensors in, motors out, points, encounters.

The brain (``brain.py``) talks only to :class:`World`, so it runs unchanged on
a real robot: implement ``connect``/``sense``/``act`` over the robot's own
sensor and motor drivers and its range-limited link (SPEC 3 migration range).
:class:`ArenaClient` is the implementation for the arena server
(``world_protocol.py``).
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import zmq

from swarmevo.distributed import world_protocol as wp

__all__ = ["ArenaClient", "Encounter", "Percept", "World", "WorldGone"]

log = logging.getLogger(__name__)


class WorldGone(RuntimeError):
    """The world cannot be reached (refused, full, or silent too long)."""


@dataclass(frozen=True)
class Encounter:
    """Another robot in migration range (SPEC 3): exchange ``xid`` with ``peer``.

    Both robots get the same ``xid``; exactly one of them has ``initiator``.
    """

    xid: int
    peer: str
    initiator: bool


@dataclass(frozen=True)
class Percept:
    """One tick as the robot sees it.

    ``sensors``: the 12 inputs of SPEC 4 for this tick; ``points``: performance
    points gained since the previous percept (SPEC 4 stations); ``encounters``:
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


class ArenaClient(World):
    """The arena server as a world, over a ZeroMQ DEALER socket.

    ``slot``: the robot index to ask for (-1: any). ``idle_timeout``: seconds without any message from the server after which
    the world counts as gone (the server waits for slow robots, but not forever).
    """

    def __init__(self, address: str, *, slot: int = -1, idle_timeout: float = 30.0,
                 context: zmq.Context | None = None) -> None:
        self.address = address
        self.slot = slot
        self.idle_timeout = idle_timeout
        self._own_context = context is None
        self.context = zmq.Context() if context is None else context
        self.sock = self.context.socket(zmq.DEALER)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.MAXMSGSIZE, 64 * 1024)
        self.sock.connect(address)
        self.robot: int | None = None
        self._tick: int | None = None
        self.rejected = 0

    def _recv(self) -> dict | None:
        while True:
            if not self.sock.poll(int(self.idle_timeout * 1000)):
                raise WorldGone(f"no message from {self.address} in {self.idle_timeout} s")
            try:
                return wp.decode(self.sock.recv(), "server")
            except wp.ProtocolError as e:
                self.rejected += 1
                log.warning("ignored a bad message from the server: %s", e)

    def connect(self, migration_address: str) -> int:
        self.sock.send(wp.encode("hello", migrate=migration_address, slot=self.slot))
        m = self._recv()
        if m is None or m["t"] != "welcome":
            raise WorldGone(f"the arena at {self.address} did not admit us ({m and m['t']})")
        self.robot = int(m["robot"])
        return self.robot

    def sense(self) -> Percept | None:
        while True:
            m = self._recv()
            if m is None or m["t"] == "stop":
                return None
            if m["t"] != "obs":
                continue
            self._tick = int(m["tick"])
            return Percept(
                self._tick, np.array(m["sensors"], dtype=np.float64), float(m["points"]),
                tuple(Encounter(int(x), str(p), bool(i)) for x, p, i in m["encounters"]))

    def act(self, motors: np.ndarray) -> None:
        left, right = (float(v) for v in np.asarray(motors, dtype=np.float64).reshape(2))
        self.sock.send(wp.encode("act", tick=self._tick, motors=[left, right]))

    def close(self) -> None:
        try:
            self.sock.send(wp.encode("bye"), zmq.NOBLOCK)
        except zmq.ZMQError:
            pass
        self.sock.close(linger=100)
        if self._own_context:
            self.context.term()
