"""The foraging arena as a world for remote robots (SPEC 4; issue 7 "arena-server").

One arena (``ArenaBatch`` with one seed), stepped with ``observations()`` and
``step_actions()``; the arena's own encounter detection gives the SPEC 3
migration range and grace. Each tick: send every live robot its 12 sensors,
points gained and encounters (``world_protocol.py``), collect motor commands,
step.

- lockstep (default): the tick waits for every live robot's command for that
  tick; a robot silent for ``robot_timeout`` seconds is dropped (its body
  stays, motors off) and the world goes on. Ticking starts once ``wait_for``
  robots have joined, and pauses while none is connected.
- realtime: ``rate`` ticks per second; a robot that is late is driven by its
  last command; a robot silent for ``robot_timeout`` is dropped.

Hostile clients: every message is size-checked (ZeroMQ ``MAXMSGSIZE`` and
again here) and validated; garbage is logged and ignored; an identity that
sends more than ``flood_limit`` messages in one tick is ignored for
``ban_seconds`` (and loses its robot). Binds to loopback unless told otherwise.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zmq

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.distributed import world_protocol as wp

__all__ = ["ArenaServer"]

log = logging.getLogger(__name__)


@dataclass
class _Slot:
    identity: bytes | None = None
    migrate: str = ""
    command: np.ndarray = field(default_factory=lambda: np.zeros(2))
    acted: int = -1  # last tick a command arrived for
    seen: float = 0.0
    points: float = 0.0
    encounters: list = field(default_factory=list)


class ArenaServer:
    """See module docstring. ``serve()`` runs until ``ticks`` ticks (None: until
    ``stop()``) and returns a summary dict (also written to ``summary``)."""

    def __init__(self, config: ArenaConfig | None = None, seed: int = 0, *,
                 schedule: list | None = None, bind: str = "tcp://127.0.0.1:5570",
                 realtime: bool = False, rate: float = 50.0, ticks: int | None = None,
                 wait_for: int | None = None, robot_timeout: float = 10.0,
                 flood_limit: int = 64, ban_seconds: float = 5.0,
                 summary: str | Path | None = None, context: zmq.Context | None = None) -> None:
        self.config = ArenaConfig() if config is None else config
        self.batch = ArenaBatch(self.config, [seed], [list(schedule or [])])
        self.realtime, self.rate, self.ticks = realtime, rate, ticks
        self.wait_for = self.config.n_robots if wait_for is None else wait_for
        self.robot_timeout, self.flood_limit, self.ban_seconds = robot_timeout, flood_limit, ban_seconds
        self.summary_path = None if summary is None else Path(summary)
        self._own_context = context is None
        self.context = zmq.Context() if context is None else context
        self.sock = self.context.socket(zmq.ROUTER)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.MAXMSGSIZE, wp.MAX_MESSAGE + 256)
        self.sock.setsockopt(zmq.RCVHWM, 10000)
        self.sock.bind(bind)
        self.address = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self.slots = [_Slot() for _ in range(self.config.n_robots)]
        self._by_id: dict[bytes, int] = {}
        self._counts: dict[bytes, int] = {}
        self._banned: dict[bytes, float] = {}
        self._xid = 0
        self._stop = False
        self.stats = {"joins": 0, "drops": 0, "garbage": 0, "banned": 0, "encounters": 0,
                      "exchanges_named": 0}

    # -- connections -------------------------------------------------------------
    @property
    def live(self) -> list[int]:
        return [r for r, s in enumerate(self.slots) if s.identity is not None]

    def _send(self, identity: bytes, data: bytes) -> None:
        try:
            self.sock.send_multipart([identity, data], zmq.NOBLOCK)
        except zmq.ZMQError:  # a vanished peer's queue is full: it will be dropped
            pass

    def _drop(self, r: int, why: str) -> None:
        s = self.slots[r]
        log.warning("robot %d dropped: %s", r, why)
        self._by_id.pop(s.identity, None)
        self.slots[r] = _Slot()
        self.stats["drops"] += 1

    def _garbage(self, identity: bytes, why: str) -> None:
        self.stats["garbage"] += 1
        n = self.stats["garbage"]
        if n <= 20 or n % 1000 == 0:  # say so in the log, without flooding it
            log.warning("ignored bad message from client %s: %s (%d so far)",
                        identity.hex(), why, n)

    def _pump(self, timeout: float) -> None:
        """Handle at most all currently queued messages, waiting ``timeout`` for the first."""
        if not self.sock.poll(max(0, int(timeout * 1000))):
            return
        for _ in range(10000):  # bounded: a flood cannot pin us here
            try:
                frames = self.sock.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            self._handle(frames)

    def _handle(self, frames: list[bytes]) -> None:
        identity = frames[0]
        now = time.monotonic()
        if identity in self._banned:
            if now < self._banned[identity]:
                return
            del self._banned[identity]
        n = self._counts[identity] = self._counts.get(identity, 0) + 1
        if n > self.flood_limit:
            log.warning("client %s floods (%d messages in one tick): ignored for %.0f s",
                        identity.hex(), n, self.ban_seconds)
            self._banned[identity] = now + self.ban_seconds
            self.stats["banned"] += 1
            if identity in self._by_id:
                self._drop(self._by_id[identity], "flooding")
            return
        if len(frames) != 2:
            return self._garbage(identity, f"{len(frames) - 1} frames")
        try:
            m = wp.decode(frames[1], "robot")
        except wp.ProtocolError as e:
            return self._garbage(identity, str(e))
        r = self._by_id.get(identity)
        if m["t"] == "hello":
            self._hello(identity, m["migrate"], m["slot"], r)
        elif r is None:
            self._garbage(identity, f"{m['t']} from a client that has not joined")
        elif m["t"] == "bye":
            log.info("robot %d left", r)
            self._by_id.pop(identity, None)
            self.slots[r] = _Slot()
        else:  # act
            s = self.slots[r]
            s.seen = now
            if m["tick"] >= s.acted or self.realtime:
                s.command = np.array(m["motors"], dtype=np.float64)
                s.acted = max(s.acted, m["tick"])

    def _hello(self, identity: bytes, migrate: str, want: int, r: int | None) -> None:
        if r is None:
            free = [k for k, s in enumerate(self.slots) if s.identity is None]
            if not free:
                self._send(identity, wp.encode("full"))
                return
            r = want if want in free else free[0]
            self.slots[r] = _Slot(identity, migrate, seen=time.monotonic())
            self._by_id[identity] = r
            self.stats["joins"] += 1
            log.info("robot %d joined (migration address %s)", r, migrate)
        self._send(identity, wp.encode("welcome", robot=r, tick=self.batch.tick))

    # -- the loop --------------------------------------------------------------
    def stop(self) -> None:
        self._stop = True

    def _running(self) -> bool:
        return not self._stop and (self.ticks is None or self.batch.tick < self.ticks)

    def _tick(self, next_time: float, step: bool = True) -> None:
        """One tick; ``step=False`` only delivers the last tick's points and
        encounters (so the robots can close the last evaluation) and waits."""
        b, t = self.batch, self.batch.tick
        obs = b.observations()[0]
        self._counts.clear()
        # robots that join during this tick start with the next one
        expected = {r: self.slots[r].identity for r in self.live}
        for r in expected:
            s = self.slots[r]
            self._send(s.identity, wp.encode(
                "obs", tick=t, sensors=obs[r].tolist(), points=s.points, encounters=s.encounters))
            s.points, s.encounters = 0.0, []
        if self.realtime:
            while time.monotonic() < next_time:
                self._pump(next_time - time.monotonic())
        else:
            deadline = time.monotonic() + self.robot_timeout
            def waiting() -> bool:
                return any(self.slots[r].identity == i and self.slots[r].acted < t
                           for r, i in expected.items())

            while waiting() and time.monotonic() < deadline:
                self._pump(min(0.5, deadline - time.monotonic()))
        now = time.monotonic()
        for r, ident in expected.items():
            s = self.slots[r]
            if s.identity != ident:
                continue  # left or was dropped meanwhile
            late = s.acted < t if not self.realtime else now - s.seen > self.robot_timeout
            if late:
                self._drop(r, f"no command for {self.robot_timeout} s")
        if not step:
            return
        actions = np.zeros((1, len(self.slots), 2))
        for r in self.live:
            actions[0, r] = self.slots[r].command
        enc = b.step_actions(actions)
        points = b.scores[0]
        b.reset_scores()
        for r in self.live:
            self.slots[r].points += float(points[r])
        for i, j in zip(enc.robot_a.tolist(), enc.robot_b.tolist(), strict=True):
            self.stats["encounters"] += 1
            si, sj = self.slots[i], self.slots[j]
            if si.identity is None or sj.identity is None:
                continue  # only one of them has a brain: nothing to swap
            self._xid += 1
            si.encounters.append([self._xid, sj.migrate, True])
            sj.encounters.append([self._xid, si.migrate, False])
            self.stats["exchanges_named"] += 1

    def serve(self) -> dict[str, Any]:
        log.info("arena server at %s (%s), waiting for %d robots", self.address,
                 f"realtime {self.rate:.0f} ticks/s" if self.realtime else "lockstep",
                 self.wait_for)
        while self._running() and len(self.live) < self.wait_for:
            self._pump(0.1)
        t0, tick0 = time.monotonic(), self.batch.tick
        next_time = t0
        try:
            while self._running():
                if not self.live:
                    self._pump(0.1)  # nobody to simulate for: pause the world
                    next_time = time.monotonic()
                    continue
                next_time += 1.0 / self.rate
                self._tick(next_time)
            if not self._stop and self.live:
                self._tick(time.monotonic() + 1.0 / self.rate, step=False)
        finally:
            seconds = time.monotonic() - t0
            for r in self.live:
                self._send(self.slots[r].identity, wp.encode("stop"))
            time.sleep(0.05)  # let the stop messages leave before closing
            self.sock.close(linger=200)
            if self._own_context:
                self.context.term()
        ticks = self.batch.tick - tick0
        out = {"address": self.address, "mode": "realtime" if self.realtime else "lockstep",
               "ticks": ticks, "seconds": seconds,
               "ticks_per_second": ticks / seconds if seconds > 0 else None,
               "dispensed": int(self.batch.dispensed[0]), **self.stats}
        log.info("arena server done: %s", out)
        if self.summary_path is not None:
            self.summary_path.write_text(json.dumps(out, indent=1), encoding="utf-8")
        return out
