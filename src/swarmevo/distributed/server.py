"""The foraging arena as a world for remote robots (docs/spec.md §3.4-§3.5, §4; docs/wire-format.md).

One arena (``ArenaBatch`` with one seed), stepped with ``observations()`` and
``step_actions()``; the arena's own encounter detection gives the docs/spec.md §3
migration range and grace. Each tick: send every live robot its 12 sensors,
points gained and encounters (``world_protocol.py``), collect motor commands,
step.

- lockstep (default): the tick waits for every live robot's command for that
  tick; a robot silent for ``robot_timeout`` seconds is dropped (its body
  stays, motors off) and the world goes on. Ticking starts once ``wait_for``
  robots have joined, and pauses while none is connected.
- realtime: ``rate`` ticks per second; a robot that is late is driven by its
  last command; a robot silent for ``robot_timeout`` is dropped.

A command counts only for a tick the protocol allows at that moment: the
current tick (realtime: the current one or an earlier one); one for a tick to
come is garbage, so no member can claim to have acted ahead and keep its
slot without acting.

Who may join (docs/wire-format.md, "Security"): with ``security`` (a
:class:`~swarmevo.distributed.security.Security` with keys) the ROUTER is a
CURVE server and only robots whose public key is in the swarm file get
through the handshake; a client's identity is that key (the ``User-Id`` of
its messages), so a robot that reconnects, even with a new routing id, gets
its own slot back and nobody else can take it. Without keys (insecure,
loopback only) the identity is the client's routing id. Routing ids are never
trusted for anything else: clients pick random ones, and the server seeds the
C library's ``rand()`` (which libzmq uses for the ids it assigns) from
``secrets`` so the ids it assigns cannot be predicted either.

Slot leases: a robot keeps its slot while it acts and while it is heard from
(robots send a heartbeat ``hello`` after each second without a message, also
while they are busy). A robot that has acted once and then is silent for
``lease`` seconds (3 s) loses its slot at once, so a robot that died costs the lockstep world at most that;
one that is heard from but has not acted for the current tick
``robot_timeout`` seconds (10 s) after its percept went out loses it too
(realtime: not acted for ``robot_timeout`` seconds). A client that loses its
slot so twice without having acted on ``good_ticks`` ticks in between is
refused (``full``) for
``ban_seconds``, doubling with each further time (at most ``max_ban``), so a
client that joins and stays silent cannot stall the world again and again.

Hostile clients: every message is size-checked (ZeroMQ ``MAXMSGSIZE`` and
again here) and validated; garbage is logged (rate-limited) and ignored; an
identity that sends more than ``flood_limit`` messages in one tick (or in one
second, when a tick lasts longer) is ignored for ``ban_seconds`` (and loses
its robot). Binds to loopback unless told
otherwise.
"""

from __future__ import annotations

import ctypes
import json
import logging
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zmq

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.distributed import world_protocol as wp
from swarmevo.distributed.logs import PROGRESS_SECONDS, LogLimiter, Progress
from swarmevo.distributed.security import Security, check_address
from swarmevo.errors import SwarmError

__all__ = ["ArenaServer", "seed_router_ids"]

log = logging.getLogger(__name__)


def seed_router_ids() -> bool:
    """Seed libc ``rand()`` from ``secrets``: libzmq numbers id-less ROUTER peers
    from it, and unseeded it gives every process the same sequence (0x006b8b4567,
    ...), which lets a peer take the next number and crash the ROUTER. Returns
    False where the C library cannot be reached (ids then stay predictable,
    which only matters for peers that set no id of their own)."""
    try:
        ctypes.CDLL(None).srand(ctypes.c_uint(secrets.randbits(32)))
        return True
    except (OSError, AttributeError):
        return False


@dataclass
class _Slot:
    identity: bytes | None = None  # who holds it: public key (secure) or routing id
    route: bytes = b""  # where to send: the holder's current routing id
    migrate: str = ""
    key: str = ""  # the holder's public key ("" when insecure)
    command: np.ndarray = field(default_factory=lambda: np.zeros(2))
    acted: int = -1  # last tick a command arrived for
    acted_at: float = 0.0  # when a command last arrived (or the join)
    seen: float = 0.0
    good: int = 0  # ticks acted on since the join
    last_obs: bytes = b""  # the last percept sent (resent if the robot says it lost it)
    points: float = 0.0
    encounters: list = field(default_factory=list)


class ArenaServer:
    """See module docstring. ``serve()`` runs until ``ticks`` ticks (None: until
    ``stop()``) and returns a summary dict (also written to ``summary``)."""

    def __init__(self, config: ArenaConfig | None = None, seed: int = 0, *,
                 schedule: list | None = None, bind: str = "tcp://127.0.0.1:5570",
                 realtime: bool = False, rate: float = 50.0, ticks: int | None = None,
                 wait_for: int | None = None, robot_timeout: float = 10.0,
                 flood_limit: int = 64, ban_seconds: float = 5.0, max_ban: float = 300.0,
                 good_ticks: int = 100, lease: float = 3.0, security: Security | None = None,
                 summary: str | Path | None = None, context: zmq.Context | None = None,
                 stop_when=None, publish: str | None = None,
                 publish_rate: float = 60.0, progress_seconds: float = PROGRESS_SECONDS) -> None:
        check_address(bind, "--bind", bind=True)
        self.progress_seconds = progress_seconds  # a progress line in the log this often
        self.config = ArenaConfig() if config is None else config
        self.realtime, self.rate, self.ticks = realtime, rate, ticks
        self.wait_for = self.config.n_robots if wait_for is None else wait_for
        self.robot_timeout, self.flood_limit, self.ban_seconds = robot_timeout, flood_limit, ban_seconds
        self.max_ban, self.good_ticks, self.lease = max_ban, good_ticks, lease
        self.stop_when = stop_when  # polled: a signal handler sets it, the loop ends cleanly
        self.security = Security() if security is None else security
        self.summary_path = None if summary is None else Path(summary)
        self.session = secrets.token_hex(8)  # names this run (robots notice a restart)
        seed_router_ids()
        self._own_context = context is None
        self.context = zmq.Context() if context is None else context
        self.publisher = None  # scenes for watchers (publish.py), when ``publish`` is given
        self.sock = self.context.socket(zmq.ROUTER)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.MAXMSGSIZE, wp.MAX_MESSAGE + 256)
        self.sock.setsockopt(zmq.RCVHWM, 10000)
        # A reconnecting client with the same routing id replaces its old
        # connection instead of being ignored; duplicate ids never abort.
        self.sock.setsockopt(zmq.ROUTER_HANDOVER, 1)
        self._auth = self.security.serve(self.sock, self.context)
        try:
            self.sock.bind(bind)
        except zmq.ZMQError as e:
            self._close()
            raise SwarmError(f"cannot listen on {bind}: {e.strerror}") from None
        self.address = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        try:  # after the bind: a busy address is reported before anything compiles
            if publish is not None:
                from swarmevo.distributed.publish import ScenePublisher

                self.publisher = ScenePublisher(publish, self.context, publish_rate)
            self.batch = ArenaBatch(self.config, [seed], [list(schedule or [])])
        except BaseException:
            self._close()
            raise
        self.slots = [_Slot() for _ in range(self.config.n_robots)]
        self._by_id: dict[bytes, int] = {}
        self._counts: dict[bytes, int] = {}  # messages per identity in this tick or second
        self._counted_since = time.monotonic()
        self._banned: dict[bytes, float] = {}
        self._strikes: dict[bytes, int] = {}  # lease losses without acting in between
        self._stop = False
        self._warn = LogLimiter(log)
        # the most points a robot can gain per tick: one per charge_ticks (docs/spec.md §4)
        self.max_rate = 1.0 / self.config.charge_ticks
        self.stats = {"joins": 0, "drops": 0, "garbage": 0, "banned": 0, "encounters": 0,
                      "exchanges_named": 0, "refused_joins": 0}

    def _close(self) -> None:
        if self.publisher is not None:
            self.publisher.close()
        self.sock.close(linger=200)
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        if self._own_context:
            self.context.term()

    # -- connections -------------------------------------------------------------
    @property
    def live(self) -> list[int]:
        return [r for r, s in enumerate(self.slots) if s.identity is not None]

    def _send(self, route: bytes, data: bytes) -> None:
        try:
            self.sock.send_multipart([route, data], zmq.NOBLOCK)
        except zmq.ZMQError:  # a vanished peer's queue is full: it will be dropped
            pass

    def _drop(self, r: int, why: str, strike: bool = False) -> None:
        s = self.slots[r]
        log.warning("robot %d dropped: %s", r, why)
        self._by_id.pop(s.identity, None)
        if strike and s.identity is not None:
            if s.good >= self.good_ticks:
                self._strikes.pop(s.identity, None)
            n = self._strikes[s.identity] = self._strikes.get(s.identity, 0) + 1
            if n >= 2:  # lost its lease again without really taking part: refuse it a while
                seconds = min(self.max_ban, self.ban_seconds * 2 ** (n - 2))
                self._banned[s.identity] = time.monotonic() + seconds
                self._warn.warning("client %s lost its slot %d times: refused for %.0f s",
                                   self._name(s.identity), n, seconds)
        self.slots[r] = _Slot()
        self.stats["drops"] += 1

    def _name(self, identity: bytes) -> str:
        return identity.decode("ascii", "replace") if not self.security.insecure else identity.hex()

    def _garbage(self, identity: bytes, why: str) -> None:
        self.stats["garbage"] += 1
        self._warn.warning("ignored bad message from client %s: %s (%d so far)",
                           self._name(identity), why, self.stats["garbage"])

    def _pump(self, timeout: float) -> None:
        """Handle at most all currently queued messages, waiting ``timeout`` for the first."""
        if not self.sock.poll(max(0, int(timeout * 1000))):
            return
        for _ in range(10000):  # bounded: a flood cannot pin us here
            try:
                frames = self.sock.recv_multipart(zmq.NOBLOCK, copy=False)
            except zmq.Again:
                return
            self._handle(frames)

    def _identity(self, frames: list) -> bytes:
        """Who sent this: the authenticated key (CURVE) or the routing id (insecure)."""
        if self.security.insecure:
            return frames[0].bytes
        return str(frames[-1].get("User-Id")).encode("ascii")

    def _handle(self, frames: list) -> None:
        route = frames[0].bytes
        identity = self._identity(frames)
        now = time.monotonic()
        if identity in self._banned:
            if now < self._banned[identity]:
                if len(frames) == 2 and self._is_hello(frames[1].bytes):
                    self._send(route, wp.encode("full"))  # not now: ask again later
                return
            del self._banned[identity]
        if now - self._counted_since >= 1.0:  # ticks can be long (waiting): a second at most
            self._counts.clear()
            self._counted_since = now
            if len(self._banned) > 4096:  # insecure mode: identities cost nothing to make
                self._banned = {i: t for i, t in self._banned.items() if t > now}
            if len(self._strikes) > 4096:
                self._strikes.clear()
        n = self._counts[identity] = self._counts.get(identity, 0) + 1
        if n > self.flood_limit:
            self._warn.warning("client %s floods (%d messages in one tick): ignored for %.0f s",
                               self._name(identity), n, self.ban_seconds)
            self._banned[identity] = now + self.ban_seconds
            self.stats["banned"] += 1
            if identity in self._by_id:
                self._drop(self._by_id[identity], "flooding")
            return
        if len(frames) != 2:
            return self._garbage(identity, f"{len(frames) - 1} frames")
        try:
            m = wp.decode(frames[1].bytes, "robot")
        except wp.ProtocolError as e:
            return self._garbage(identity, str(e))
        r = self._by_id.get(identity)
        if r is not None:
            s = self.slots[r]
            s.seen, s.route = now, route  # a reconnect may bring a new routing id
        if m["t"] == "hello":
            self._hello(identity, route, m["migrate"], m["slot"], r)
        elif r is None:
            self._garbage(identity, f"{m['t']} from a client that has not joined")
        elif m["t"] == "bye":
            log.info("robot %d left", r)
            self._by_id.pop(identity, None)
            self.slots[r] = _Slot()
        else:  # act
            self._act(identity, self.slots[r], m["tick"], m["motors"], now)

    def _act(self, identity: bytes, s: _Slot, tick: int, motors: list, now: float) -> None:
        """A motor command, taken only for a tick the protocol allows now: the
        current tick (lockstep), or the current or an earlier one (realtime: the
        newest command drives the robot, late or not). A command for a tick that
        has not come is garbage: nobody can act ahead of the world, so nobody
        can hold a slot by claiming to have acted on ticks to come."""
        t = self.batch.tick
        if tick > t:
            return self._garbage(identity, f"act for tick {tick}, the world is at tick {t}")
        if tick < t and not self.realtime:
            return  # a late duplicate (a reconnect): the world has gone on
        if tick >= s.acted or self.realtime:
            s.command = np.array(motors, dtype=np.float64)
            if tick > s.acted:
                s.good += 1
            s.acted = max(s.acted, tick)
            s.acted_at = now

    @staticmethod
    def _is_hello(data: bytes) -> bool:
        try:
            return wp.decode(data, "robot")["t"] == "hello"
        except wp.ProtocolError:
            return False

    def _hello(self, identity: bytes, route: bytes, migrate: str, want: int,
               r: int | None) -> None:
        if r is None:
            free = [k for k, s in enumerate(self.slots) if s.identity is None]
            if not free:
                self.stats["refused_joins"] += 1
                self._send(route, wp.encode("full"))
                return
            r = want if want in free else free[0]
            now = time.monotonic()
            key = "" if self.security.insecure else identity.decode("ascii")
            self.slots[r] = _Slot(identity, route, migrate, key, seen=now, acted_at=now)
            self._by_id[identity] = r
            self.stats["joins"] += 1
            log.info("robot %d joined (migration address %s)", r, migrate)
        else:
            s = self.slots[r]
            s.migrate = migrate
            if not self.realtime and s.last_obs and s.acted < self.batch.tick:
                # joined, waiting, yet no command for this tick: its percept
                # was lost (a reconnect); the robot ignores a duplicate
                self._send(route, s.last_obs)
                return
        self._send(route, wp.encode("welcome", robot=r, tick=self.batch.tick,
                                    session=self.session, max_rate=self.max_rate))

    # -- the loop --------------------------------------------------------------
    def stop(self) -> None:
        self._stop = True

    def _running(self) -> bool:
        if self.stop_when is not None and self.stop_when():
            self._stop = True
        return not self._stop and (self.ticks is None or self.batch.tick < self.ticks)

    def _tick(self, next_time: float, step: bool = True) -> None:
        """One tick; ``step=False`` only delivers the last tick's points and
        encounters (so the robots can close the last evaluation) and waits."""
        b, t = self.batch, self.batch.tick
        obs = b.observations()[0]
        self._counts.clear()
        self._counted_since = time.monotonic()
        # robots that join during this tick start with the next one
        expected = {r: self.slots[r].identity for r in self.live}
        for r in expected:
            s = self.slots[r]
            s.last_obs = wp.encode("obs", tick=t, sensors=obs[r].tolist(), points=s.points,
                                   encounters=s.encounters)
            self._send(s.route, s.last_obs)
            s.points, s.encounters = 0.0, []
        if self.realtime:
            while time.monotonic() < next_time:
                self._pump(next_time - time.monotonic())
        else:
            deadline = time.monotonic() + self.robot_timeout

            def waiting() -> list[int]:
                return [r for r, i in expected.items()
                        if self.slots[r].identity == i and self.slots[r].acted < t]

            while (late := waiting()) and time.monotonic() < deadline:
                self._pump(min(0.25, deadline - time.monotonic()))
                now = time.monotonic()  # after the pump: queued heartbeats count
                for r in late:
                    s = self.slots[r]
                    # the lease runs once a robot has acted: before its first
                    # command (loading, compiling) it has robot_timeout
                    if (s.identity == expected[r] and s.acted < t and s.good > 0
                            and now - s.seen > self.lease):
                        self._drop(r, f"silent for {self.lease:.0f} s", strike=True)
        now = time.monotonic()
        for r, ident in expected.items():
            s = self.slots[r]
            if s.identity != ident:
                continue  # left or was dropped meanwhile
            if self.realtime and s.good > 0 and now - s.seen > self.lease:
                self._drop(r, f"silent for {self.lease:.0f} s", strike=True)
                continue
            late = s.acted < t if not self.realtime else now - s.acted_at > self.robot_timeout
            if late:
                self._drop(r, f"no command for {self.robot_timeout} s", strike=True)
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
            xid = secrets.randbits(63)  # unpredictable: nobody can pre-empt an exchange
            si.encounters.append([xid, sj.migrate, True, sj.key])
            sj.encounters.append([xid, si.migrate, False, si.key])
            self.stats["exchanges_named"] += 1
        if self.publisher is not None:  # read-only, never blocks (publish.py)
            self.publisher.step(b, points, zip(enc.robot_a.tolist(), enc.robot_b.tolist(),
                                               strict=True), self.live)

    def serve(self) -> dict[str, Any]:
        log.info("arena server at %s (%s), waiting for %d robots", self.address,
                 f"realtime {self.rate:.0f} ticks/s" if self.realtime else "lockstep",
                 self.wait_for)
        while self._running() and len(self.live) < self.wait_for:
            self._pump(0.1)
        t0, tick0 = time.monotonic(), self.batch.tick
        next_time = t0
        progress, last = Progress(self.progress_seconds), (t0, tick0)
        try:
            while self._running():
                if progress.due():
                    now = time.monotonic()
                    log.info("tick %d (%.0f ticks/s), %d robots live, %d joins, %d drops, "
                             "%d encounters", self.batch.tick,
                             (self.batch.tick - last[1]) / max(now - last[0], 1e-9),
                             len(self.live), self.stats["joins"], self.stats["drops"],
                             self.stats["encounters"])
                    last = (now, self.batch.tick)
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
                self._send(self.slots[r].route, wp.encode("stop"))
            time.sleep(0.05)  # let the stop messages leave before closing
            self._close()
        ticks = self.batch.tick - tick0
        out = {"address": self.address, "mode": "realtime" if self.realtime else "lockstep",
               "ticks": ticks, "seconds": seconds,
               "ticks_per_second": ticks / seconds if seconds > 0 else None,
               "dispensed": int(self.batch.dispensed[0]), **self.stats}
        log.info("arena server done: %s", out)
        if self.summary_path is not None:
            self.summary_path.write_text(json.dumps(out, indent=1), encoding="utf-8")
        return out
