"""Scenes of a running arena server for watchers (``arena-server --publish ADDR``).

A ZeroMQ PUB socket of its own, separate from the robots' ROUTER: it only
sends, nobody can send anything to the server through it, and it is never
waited on. At most ``rate`` times a second (wall clock) the server's tick hands
it the arena; it sends one msgpack map with a non-blocking send to a send
queue of two messages, so a slow or stuck watcher loses scenes instead of
slowing the world, and a lockstep run ticks exactly as it would unwatched (the
publisher reads the arena, never changes it, and draws no random numbers).

Message (``swarmevo view --connect`` reads it, ``swarmevo.viz.view``)::

    {"t": "scene", "v": 1, "tick": T, "scene": SCENE, "scores": [...],
     "dispensed": D, "migrations": [[i, j], ...], "live": [robot, ...]}

SCENE is the arena's scene description (docs/design.md "Scene description"),
``scores`` the points each robot gained since the server started (docs/spec.md
§4.4), ``migrations`` the encounters since the last message that named an
exchange between two robots with brains (docs/spec.md §3.4), ``live`` the
robots that have a brain connected. It is sent in the clear, so it binds to
loopback unless told otherwise, like ``--bind``.
"""

from __future__ import annotations

import time
from typing import Any

import msgpack
import numpy as np
import zmq

from swarmevo.distributed.security import check_address
from swarmevo.errors import SwarmError

__all__ = ["ScenePublisher", "VERSION"]

VERSION = 1
MAX_PAIRS = 1000  # encounters kept between two messages


class ScenePublisher:
    """See the module docstring. ``step`` is called once per simulated tick."""

    def __init__(self, address: str, context: zmq.Context, rate: float = 60.0) -> None:
        check_address(address, "--publish", bind=True)
        if not 0 < rate <= 1000:
            raise SwarmError(f"--publish-rate must be in (0, 1000], got {rate:g}")
        self.interval = 1.0 / rate
        self.sock = context.socket(zmq.PUB)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.SNDHWM, 2)
        try:
            self.sock.bind(address)
        except zmq.ZMQError as e:
            self.sock.close(0)
            raise SwarmError(f"cannot publish on {address}: {e.strerror}") from None
        self.address = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self._next = 0.0
        self._scores: np.ndarray | None = None
        self._pairs: list[list[int]] = []
        self.sent = self.dropped = 0

    def step(self, batch: Any, points: np.ndarray, pairs: list, live: list[int]) -> None:
        """After a tick: count its points and migrations; publish when it is time."""
        pts = np.asarray(points, dtype=np.float64)
        self._scores = pts.copy() if self._scores is None else self._scores + pts
        brains = set(live)
        if len(self._pairs) < MAX_PAIRS:  # only encounters that name an exchange
            self._pairs.extend([int(i), int(j)] for i, j in pairs if i in brains and j in brains)
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval
        message = msgpack.packb({
            "t": "scene", "v": VERSION, "tick": int(batch.tick), "scene": batch.scene(0),
            "scores": [float(s) for s in self._scores],
            "dispensed": int(np.asarray(batch.dispensed)[0]), "migrations": self._pairs,
            "live": [int(r) for r in live]}, use_bin_type=True)
        self._pairs = []
        try:
            self.sock.send(message, zmq.NOBLOCK)
            self.sent += 1
        except zmq.Again:  # a full queue: this scene is dropped, the world goes on
            self.dropped += 1

    def close(self) -> None:
        self.sock.close(0)
