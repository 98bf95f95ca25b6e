"""The genome exchange protocol between two robots (SPEC 3, "Migration").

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
"""

from __future__ import annotations

import logging
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Literal

from swarmevo.distributed.transport import Transport
from swarmevo.distributed.wire import Message, WireError, WireLimits, decode, encode
from swarmevo.island import Emigrant, Island

__all__ = ["Endpoint", "Outcome", "exchange_in_process"]

log = logging.getLogger(__name__)

Outcome = Literal["done", "timeout", "rejected", "aborted", "stale"]
"""done: we immigrated the peer's genome; stale: it arrived but our sent member
had been replaced meanwhile, so the island dropped it (Island.immigrate)."""

_EARLY_MAX = 32  # offers that arrive before the world told us of the encounter


@dataclass
class _Exchange:
    xid: int
    peer: str
    initiator: bool
    deadline: float
    ticket: Emigrant | None = None
    received: Message | None = None  # responder: the validated offer, held until commit
    outcome: Outcome | None = None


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
        clock=time.monotonic,
    ) -> None:
        self.island = island
        self.transport = transport
        self.timeout = timeout
        self.limits = WireLimits() if limits is None else limits
        self.layout = island.params.layout
        self.clock = clock
        self._open: dict[int, _Exchange] = {}
        self._early: OrderedDict[int, tuple[float, bytes]] = OrderedDict()
        self.outcomes: dict[int, Outcome] = {}
        self.rejected = 0  # messages that failed validation (for logs and tests)

    @property
    def address(self) -> str:
        return self.transport.address

    # -- driving -------------------------------------------------------------
    def begin(self, xid: int, peer: str, initiator: bool) -> None:
        """Start exchange ``xid`` with ``peer`` (the world named both)."""
        if xid in self._open or xid in self.outcomes:
            log.warning("exchange %d already known; ignored", xid)
            return
        ex = _Exchange(int(xid), peer, initiator, self.clock() + self.timeout)
        self._open[ex.xid] = ex
        if initiator:
            ex.ticket = self.island.emigrant()
            self._send(ex, "offer", ex.ticket)
        else:
            early = self._early.pop(ex.xid, None)
            if early is not None:
                self._on_message(early[1])

    def done(self, xid: int) -> bool:
        return xid in self.outcomes

    def pump(self, timeout: float = 0.0) -> bool:
        """Handle at most one incoming message (waiting up to ``timeout``) and
        expire overdue exchanges. Returns True if a message was handled."""
        data = self.transport.recv(timeout)
        if data is not None:
            self._on_message(data)
        self._expire()
        return data is not None

    def exchange(self, xid: int, peer: str, initiator: bool) -> Outcome:
        """Blocking: ``begin`` and pump until this exchange has an outcome."""
        self.begin(xid, peer, initiator)
        return self.wait(xid)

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
        msg = Message(kind, ex.xid, self.address,  # type: ignore[arg-type]
                      None if ticket is None else ticket.genome,
                      None if ticket is None else ticket.record)
        if not self.transport.send(ex.peer, encode(msg, self.layout)):
            log.info("exchange %d: %s to %s not delivered", ex.xid, kind, ex.peer)

    def _finish(self, ex: _Exchange, outcome: Outcome) -> None:
        ex.outcome = outcome
        self._open.pop(ex.xid, None)
        self.outcomes[ex.xid] = outcome
        if outcome not in ("done", "stale"):
            # Drop queued messages to a peer that failed us (ZeroMQ queues).
            self.transport.forget(ex.peer)
        if len(self.outcomes) > 1024:  # bounded memory on a long-lived robot
            for old in list(self.outcomes)[:512]:
                del self.outcomes[old]

    def _expire(self) -> None:
        now = self.clock()
        for ex in [e for e in self._open.values() if now >= e.deadline]:
            log.info("exchange %d with %s timed out", ex.xid, ex.peer)
            self._finish(ex, "timeout")
        for xid in [x for x, (t, _) in self._early.items() if now - t > self.timeout]:
            del self._early[xid]

    def _immigrate(self, ex: _Exchange, msg: Message) -> None:
        assert ex.ticket is not None and msg.genome is not None
        took = self.island.immigrate(msg.genome, msg.record, ex.ticket)
        self._finish(ex, "done" if took else "stale")

    def _on_message(self, data: bytes) -> None:
        try:
            msg = decode(data, self.layout, self.limits)
        except WireError as e:
            self.rejected += 1
            log.warning("rejected a migration message: %s", e)
            return
        ex = self._open.get(msg.xid)
        if ex is None:
            if msg.kind == "offer" and msg.xid not in self.outcomes:
                # The peer heard of the encounter before we did: keep it briefly.
                self._early[msg.xid] = (self.clock(), data)
                while len(self._early) > _EARLY_MAX:
                    self._early.popitem(last=False)
            return
        if msg.sender != ex.peer:
            self.rejected += 1
            log.warning("exchange %d: message from %s, expected %s", msg.xid, msg.sender, ex.peer)
            return
        if msg.kind == "abort":
            self._finish(ex, "aborted")
        elif ex.initiator and msg.kind == "answer" and ex.outcome is None:
            self._immigrate(ex, msg)
            self._send(ex, "commit")
        elif not ex.initiator and msg.kind == "offer" and ex.received is None:
            ex.ticket = self.island.emigrant()
            ex.received = msg
            self._send(ex, "answer", ex.ticket)
        elif not ex.initiator and msg.kind == "commit" and ex.received is not None:
            self._immigrate(ex, ex.received)
        else:
            self.rejected += 1
            log.warning("exchange %d: unexpected %s", msg.xid, msg.kind)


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
