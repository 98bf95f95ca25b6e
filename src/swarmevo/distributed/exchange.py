"""The genome exchange protocol between two robots (docs/spec.md §3, "Migration").

``offer -> answer -> commit`` over any :class:`~swarmevo.distributed.transport.Transport`
(the message table and failure cases are in ``docs/wire-format.md``). The
endpoint is an event-driven state machine, so the same code serves:

- a robot process: ``endpoint.exchange(xid, peer, initiator)`` blocks until the
  exchange is done or timed out, handling any other messages meanwhile;
- islands in one thread (the simulator): ``begin`` both sides, then ``pump``
  each endpoint in turn until ``done`` (see :func:`exchange_in_process`).

Whole islands: an island is only touched through ``Island.emigrant()`` (which
changes nothing) and ``Island.immigrate(genome, record, ticket)``, called once
the peer's genome has arrived and been validated, into the sent member's place.

Broadcasts (mEDEA/MONEE, docs/spec.md §3.6): ``endpoint.broadcast(xid, peer,
sent)`` sends one ``broadcast`` (``sent``: the active genome, this lifetime's
score, its serial) or, from an inactive robot, one ``abort`` ("nothing to
send"), and waits for the peer's one message; nothing answers either. The
robot is never touched here: the caller gets the validated genome, score and
serial and hands them to ``MedeaRobot.receive``. The same identity check and
the same :class:`ImmigrationLimits` (size, and the score as an ``own_score``)
apply as for migrants.

Who sent a message is what the transport vouches for (``recv_from``: the
CURVE key that authenticated the connection, or the in-process sender), not
the message's ``from`` field; only a transport that cannot tell (insecure
ZeroMQ, loopback only) falls back to ``from``. On top of the wire limits, an
immigrant must pass :class:`ImmigrationLimits` (docs/spec.md §3.4):
limits of the EA, not of the format. A refused immigrant is counted in
``Endpoint.refused`` and the exchange ends ``"refused"`` (the peer gets an
``abort``).
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Literal

from swarmevo.algorithms.island import Emigrant, Island
from swarmevo.distributed.logs import LogLimiter
from swarmevo.distributed.transport import Transport
from swarmevo.distributed.wire import Message, WireError, WireLimits, decode, encode
from swarmevo.genome import Genome, NeuronLayout

__all__ = ["Endpoint", "ImmigrationLimits", "Outcome", "exchange_in_process", "robot_layout"]

log = logging.getLogger(__name__)

Outcome = Literal["done", "timeout", "rejected", "aborted", "stale", "refused", "silent"]
"""done: we immigrated the peer's genome (a broadcast: we heard it); stale: it
arrived but our sent member had been replaced meanwhile, so the island dropped
it (Island.immigrate); refused: it failed :class:`ImmigrationLimits`; silent:
the peer of a broadcast encounter was inactive (it sent an ``abort``)."""


@dataclass(frozen=True)
class ImmigrationLimits:
    """What an immigrant may be, judged against our own island (docs/spec.md §3.4).

    - size: at most ``max_growth`` times the genes (``len(genome)``) of our
      largest member, never refused below ``size_floor`` genes, and never
      more than ``max_genes`` (an absolute ceiling: without it a chain of
      accepted immigrants, each ``max_growth`` times the last, could grow a
      population without bound);
    - record: with ``max_score`` set (the most points one evaluation period
      can earn), a record must be one a robot can earn in the periods it
      claims: ``min_score <= own_score <= max_score`` and
      ``min_score * w <= offspring_score_sum <= max_score * w`` for its
      ``offspring_weight_sum`` w (so its fitness is within the score range);
    - record weight: with ``offspring_weight`` (the largest weight one
      evaluated offspring adds to a parent's record) and ``eval_ticks`` set, at
      swarm time ``tick`` a member can have been a parent in at most
      ``tick // eval_ticks + 1`` evaluations since it joined the swarm (one
      offspring is evaluated per period on the one island a member is on), so
      ``w <= start_weight + (tick // eval_ticks + 1) * offspring_weight``
      (``start_weight``: the heaviest record the swarm started with); a larger
      weight would make a record immortal (Formula 2 would hardly move);
    - a broadcast score (mEDEA/MONEE: the sender's score of its lifetime so
      far): with ``max_rate`` (points per tick) and ``eval_ticks`` set, at most
      what the ticks of the current period so far can give, plus one point.
    """

    max_growth: float = 4.0
    size_floor: int = 64
    #: the paper's genomes have a few hundred genes; 4,096 leaves room for long
    #: structural evolution (docs/spec.md §3.4)
    max_genes: int = 4096
    max_score: float | None = None
    min_score: float = 0.0
    eval_ticks: int | None = None
    offspring_weight: float | None = None
    start_weight: float = 0.0
    max_rate: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_growth) and self.max_growth >= 1.0):
            raise ValueError("ImmigrationLimits.max_growth must be a finite number >= 1")
        if isinstance(self.max_genes, bool) or not isinstance(self.max_genes, int) \
                or self.max_genes < self.size_floor:
            raise ValueError("ImmigrationLimits.max_genes must be an integer >= size_floor")
        if self.max_score is not None and not (math.isfinite(self.max_score)
                                               and self.max_score >= self.min_score):
            raise ValueError("ImmigrationLimits.max_score must be finite and >= min_score")
        if self.eval_ticks is not None and not (isinstance(self.eval_ticks, int)
                                                and self.eval_ticks >= 1):
            raise ValueError("ImmigrationLimits.eval_ticks must be a positive integer")
        for name in ("offspring_weight", "start_weight", "max_rate"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"ImmigrationLimits.{name} must be finite and >= 0")

    def max_weight(self, tick: int | None) -> float | None:
        """The largest ``offspring_weight_sum`` a record can have at swarm time ``tick``."""
        if tick is None or self.eval_ticks is None or self.offspring_weight is None:
            return None
        return self.start_weight + (max(0, int(tick)) // self.eval_ticks + 1) \
            * self.offspring_weight

    def max_broadcast_score(self, tick: int | None) -> float | None:
        """The most points a lifetime can have earned by world tick ``tick``: its
        period's ticks so far (``((tick - 1) mod eval_ticks) + 1``; evaluations
        are aligned on world ticks, docs/spec.md §4.2) at ``max_rate``, plus one."""
        if tick is None or self.eval_ticks is None or self.max_rate is None:
            return self.max_score
        elapsed = (int(tick) - 1) % self.eval_ticks + 1
        bound = self.max_rate * elapsed + 1.0
        return bound if self.max_score is None else min(bound, self.max_score)

    def check(self, genome: Genome, record: Any, island: Island,
              tick: int | None = None) -> str | None:
        """Why ``genome``/``record`` may not immigrate into ``island`` at swarm
        time ``tick``, or None."""
        why = self._size(genome, island)
        if why is not None:
            return why
        w = record.offspring_weight_sum
        most = self.max_weight(tick)
        if most is not None and w > most * (1.0 + 1e-9):
            return (f"record weight {w} impossible by tick {tick} (at most {most} in "
                    f"{tick // self.eval_ticks + 1} periods)")
        if self.max_score is not None:
            lo, hi = self.min_score, self.max_score
            slack = 1e-9 * max(1.0, abs(hi), abs(lo)) * (1.0 + w)
            if not lo <= record.own_score <= hi:
                return f"own score {record.own_score} outside [{lo}, {hi}]"
            if not lo * w - slack <= record.offspring_score_sum <= hi * w + slack:
                return (f"offspring score sum {record.offspring_score_sum} impossible "
                        f"in {w} periods")
        return None

    def check_broadcast(self, genome: Genome, score: float, robot: Any,
                        tick: int | None = None) -> str | None:
        """Why a broadcast genome with ``score`` (its sender's score of one lifetime
        so far) may not reach ``robot`` at tick ``tick``, or None. An inactive
        robot has no member to measure against: only the ceiling ``max_genes``
        bounds it then."""
        why = self._size(genome, robot)
        if why is not None:
            return why
        hi = self.max_broadcast_score(tick)
        if hi is not None and not self.min_score <= score <= hi:
            return f"own score {score} outside [{self.min_score}, {hi}] by tick {tick}"
        return None

    def _size(self, genome: Genome, robot: Any) -> str | None:
        members = robot.population
        largest = max((len(g) for g in members), default=0)
        bound = self.max_genes if not members else min(
            self.max_genes, max(self.size_floor, math.ceil(self.max_growth * largest)))
        if len(genome) > bound:
            return (f"genome of {len(genome)} genes exceeds {bound} (our largest has {largest}, "
                    f"the ceiling is {self.max_genes})")
        return None

def robot_layout(robot: Any) -> NeuronLayout:
    """The neuron layout of an island or a baseline robot ((mu+1)-online has no
    parameter for it: its genomes use the default one)."""
    return getattr(getattr(robot, "params", None), "layout", None) or NeuronLayout()


_EARLY_MAX = 32  # offers (broadcasts) that arrive before the world told us of the encounter


@dataclass
class _Exchange:
    xid: int
    peer: str
    initiator: bool
    deadline: float
    ticket: Emigrant | None = None
    received: Message | None = None  # responder: the validated offer, held until commit
    outcome: Outcome | None = None
    key: str = ""  # the identity the transport must report for the peer
    broadcast: bool = False  # a broadcast encounter (mEDEA/MONEE), not a migration


class Endpoint:
    """One island's side of all its exchanges (see module docstring).

    ``timeout`` bounds each exchange (seconds from ``begin``). ``clock`` is
    injectable so tests can expire exchanges without sleeping.
    """

    def __init__(
        self,
        island: Island,
        transport: Transport,
        *,
        timeout: float = 2.0,
        limits: WireLimits | None = None,
        immigration: ImmigrationLimits | None = None,
        clock=time.monotonic,
    ) -> None:
        self.island = island
        self.transport = transport
        self.timeout = timeout
        self.limits = WireLimits() if limits is None else limits
        self.immigration = ImmigrationLimits() if immigration is None else immigration
        self.layout = robot_layout(island)
        self.clock = clock
        self._open: dict[int, _Exchange] = {}
        # xid -> (arrival, bytes, origin, kind)
        self._early: OrderedDict[int, tuple[float, bytes, str | None, str]] = OrderedDict()
        self.outcomes: dict[int, Outcome] = {}
        self.rejected = 0  # messages that failed validation (for logs and tests)
        self.refused = 0  # valid immigrants refused by the EA limits
        self.refusals: dict[str, int] = {}  # ... by kind ("size", "record")
        self.heard: dict[int, Message] = {}  # broadcasts received, until broadcast() returns
        #: swarm time now (the brain sets it each percept): records and scores
        #: are judged by what could have been earned by then
        self.tick: int | None = None
        self._warn = LogLimiter(log)

    @property
    def address(self) -> str:
        return self.transport.address

    # -- driving -------------------------------------------------------------
    def begin(self, xid: int, peer: str, initiator: bool, key: str | None = None) -> None:
        """Start exchange ``xid`` with ``peer`` (the world named both). ``key``:
        the peer's identity as the transport reports it (its public key); by
        default its address (what an in-process transport reports)."""
        if xid in self._open or xid in self.outcomes:
            self._warn.warning("exchange %d already known; ignored", xid)
            return
        ex = _Exchange(int(xid), peer, initiator, self.clock() + self.timeout, key=key or peer)
        self._open[ex.xid] = ex
        if initiator:
            ex.ticket = self.island.emigrant()
            self._send(ex, "offer", ex.ticket)
        else:
            early = self._early.pop(ex.xid, None)
            if early is not None and early[3] == "offer":
                self._on_message(early[1], early[2])

    def done(self, xid: int) -> bool:
        return xid in self.outcomes

    def pump(self, timeout: float = 0.0) -> bool:
        """Handle at most one incoming message (waiting up to ``timeout``) and
        expire overdue exchanges. Returns True if a message was handled."""
        got = self.transport.recv_from(timeout)
        if got is not None:
            self._on_message(*got)
        self._expire()
        return got is not None

    def exchange(self, xid: int, peer: str, initiator: bool, key: str | None = None) -> Outcome:
        """Blocking: ``begin`` and pump until this exchange has an outcome."""
        self.begin(xid, peer, initiator, key)
        return self.wait(xid)

    def begin_broadcast(self, xid: int, peer: str, sent: Any, key: str | None = None) -> None:
        """Start broadcast encounter ``xid`` with ``peer``: send ``sent`` (with
        ``genome``, ``score`` and ``serial``, as ``MedeaRobot.broadcast`` gives)
        or, for None (an inactive robot), an ``abort``; then listen for the peer's."""
        if xid in self._open or xid in self.outcomes:
            self._warn.warning("exchange %d already known; ignored", xid)
            return
        ex = _Exchange(int(xid), peer, False, self.clock() + self.timeout, key=key or peer,
                       broadcast=True)
        self._open[ex.xid] = ex
        if sent is None:
            self._send(ex, "abort")
        else:
            self._deliver(ex, Message("broadcast", ex.xid, self.address, sent.genome,
                                      score=float(sent.score), serial=int(sent.serial)))
        early = self._early.pop(ex.xid, None)
        if early is not None:
            self._on_message(early[1], early[2])

    def broadcast(self, xid: int, peer: str, sent: Any, key: str | None = None
                  ) -> tuple[Outcome, Message | None]:
        """Blocking: ``begin_broadcast`` and pump until the peer's message is in
        (or the encounter timed out); returns the outcome and, for ``"done"``,
        the validated ``broadcast`` message (genome, score, serial)."""
        self.begin_broadcast(xid, peer, sent, key)
        outcome = self.wait(xid)
        return outcome, self.heard.pop(xid, None)

    def wait(self, xid: int) -> Outcome:
        ex = self._open.get(xid)
        if ex is None and xid not in self.outcomes:
            return "timeout"  # never begun: nothing to wait for
        while xid not in self.outcomes:
            left = (ex.deadline if ex else self.clock()) - self.clock()
            self.pump(min(max(left, 0.0), 0.05))
        return self.outcomes[xid]

    def close(self) -> None:
        """Forget open exchanges (their peers time out) and free the transport."""
        for ex in list(self._open.values()):
            self._finish(ex, "aborted")
        self.transport.close()

    # -- internals -----------------------------------------------------------
    def _send(self, ex: _Exchange, kind: str, ticket: Emigrant | None = None) -> None:
        self._deliver(ex, Message(kind, ex.xid, self.address,  # type: ignore[arg-type]
                                  None if ticket is None else ticket.genome,
                                  None if ticket is None else ticket.record))

    def _deliver(self, ex: _Exchange, msg: Message) -> None:
        key = None if ex.key == ex.peer else ex.key
        if not self.transport.send(ex.peer, encode(msg, self.layout), key):
            log.info("exchange %d: %s to %s not delivered", ex.xid, msg.kind, ex.peer)

    def _finish(self, ex: _Exchange, outcome: Outcome) -> None:
        ex.outcome = outcome
        self._open.pop(ex.xid, None)
        self.outcomes[ex.xid] = outcome
        # Drop queued messages to a peer that failed us (ZeroMQ queues); a
        # broadcast only when the peer went silent: our own message may still
        # be on its way to a peer that answered, refused or not.
        if outcome == "timeout" if ex.broadcast else outcome not in ("done", "stale"):
            self.transport.forget(ex.peer)
        if len(self.outcomes) > 1024:  # bounded memory on a long-lived robot
            for old in list(self.outcomes)[:512]:
                del self.outcomes[old]
        while len(self.heard) > 64:  # heard by pump() but never collected by broadcast()
            del self.heard[next(iter(self.heard))]

    def _expire(self) -> None:
        now = self.clock()
        for ex in [e for e in self._open.values() if now >= e.deadline]:
            log.info("exchange %d with %s timed out", ex.xid, ex.peer)
            self._finish(ex, "timeout")
        for xid in [x for x, (t, *_) in self._early.items() if now - t > self.timeout]:
            del self._early[xid]

    def _immigrate(self, ex: _Exchange, msg: Message) -> None:
        assert ex.ticket is not None and msg.genome is not None
        took = self.island.immigrate(msg.genome, msg.record, ex.ticket)
        self._finish(ex, "done" if took else "stale")

    def _refuse(self, ex: _Exchange, msg: Message) -> bool:
        """Apply the EA limits; on refusal abort the exchange and count it."""
        why = self.immigration.check(msg.genome, msg.record, self.island, self.tick)
        if why is None:
            return False
        self._refused(ex, "immigrant", why)
        self._send(ex, "abort")
        self._finish(ex, "refused")
        return True

    def _refused(self, ex: _Exchange, what: str, why: str) -> None:
        self.refused += 1
        kind = "size" if why.startswith("genome") else "record"  # score and weight: record
        self.refusals[kind] = self.refusals.get(kind, 0) + 1
        self._warn.warning("exchange %d: refused the %s from %s: %s", ex.xid, what, ex.peer, why)

    def _reject(self, msg: str, *args: object) -> None:
        self.rejected += 1
        self._warn.warning(msg, *args)

    def _on_message(self, data: bytes, origin: str | None = None) -> None:
        try:
            msg = decode(data, self.layout, self.limits)
        except WireError as e:
            return self._reject("rejected a migration message: %s", e)
        ex = self._open.get(msg.xid)
        if ex is None:
            if msg.kind in ("offer", "broadcast", "abort") and msg.xid not in self.outcomes:
                # The peer heard of the encounter before we did: keep it briefly.
                self._early[msg.xid] = (self.clock(), data, origin, msg.kind)
                while len(self._early) > _EARLY_MAX:
                    self._early.popitem(last=False)
            return
        # Identity: what the transport vouches for; the "from" field only when
        # it vouches for nothing (insecure ZeroMQ on loopback).
        who = msg.sender if origin is None else origin
        expected = ex.peer if origin is None else ex.key
        if who != expected:
            return self._reject("exchange %d: message from %s, expected %s", msg.xid, who,
                                expected)
        if ex.broadcast:
            self._on_broadcast(ex, msg)
        elif msg.kind == "abort":
            self._finish(ex, "aborted")
        elif ex.initiator and msg.kind == "answer" and ex.outcome is None:
            if not self._refuse(ex, msg):
                self._immigrate(ex, msg)
                self._send(ex, "commit")
        elif not ex.initiator and msg.kind == "offer" and ex.received is None:
            if not self._refuse(ex, msg):
                ex.ticket = self.island.emigrant()
                ex.received = msg
                self._send(ex, "answer", ex.ticket)
        elif not ex.initiator and msg.kind == "commit" and ex.received is not None:
            self._immigrate(ex, ex.received)
        else:
            self._reject("exchange %d: unexpected %s", msg.xid, msg.kind)

    def _on_broadcast(self, ex: _Exchange, msg: Message) -> None:
        """The peer's one message of a broadcast encounter (identity checked)."""
        if msg.kind == "abort":
            self._finish(ex, "silent")
        elif msg.kind == "broadcast":
            why = self.immigration.check_broadcast(msg.genome, msg.score, self.island, self.tick)
            if why is None:
                self.heard[ex.xid] = msg
                self._finish(ex, "done")
                return
            self._refused(ex, "broadcast", why)
            self._finish(ex, "refused")
        else:
            self._reject("exchange %d: unexpected %s", msg.xid, msg.kind)


def exchange_in_process(a: Endpoint, b: Endpoint, xid: int, max_rounds: int = 8) -> tuple[
        Outcome | None, Outcome | None]:
    """Run one exchange between two endpoints in this thread (``a`` initiates).

    For islands in one process over :class:`InProcessTransport`: no waiting,
    each round lets each side handle what has arrived.
    """
    b.begin(xid, a.address, initiator=False)
    a.begin(xid, b.address, initiator=True)
    for _ in range(max_rounds):
        if a.done(xid) and b.done(xid):
            break
        b.pump(0.0)
        a.pump(0.0)
    return a.outcomes.get(xid), b.outcomes.get(xid)
