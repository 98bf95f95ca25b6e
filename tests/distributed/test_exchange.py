"""Genome exchange protocol over both transports, and peers that vanish (docs/spec.md §3 migration)."""

from __future__ import annotations

import threading

import numpy as np

from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.distributed.exchange import Endpoint, exchange_in_process
from swarmevo.distributed.transport import InProcessHub, InProcessTransport, ZmqTransport
from swarmevo.distributed.wire import Message, decode, encode

PARAMS = IslandParams(mu=4)


def island(seed: int) -> Island:
    return Island.random(PARAMS, np.random.default_rng(seed))


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def whole(isl: Island) -> None:
    assert len(isl.population) == PARAMS.mu
    assert all(np.isfinite(g.link_weight).all() for g in isl.population)


def pair(hub=None, clock=None):
    hub = hub or InProcessHub()
    kw = {} if clock is None else {"clock": clock}
    a = Endpoint(island(1), InProcessTransport(hub, "a"), **kw)
    b = Endpoint(island(2), InProcessTransport(hub, "b"), **kw)
    return a, b


def test_in_process_exchange_swaps_one_member_each():
    a, b = pair()
    pa, pb = set(a.island.population), set(b.island.population)
    assert exchange_in_process(a, b, xid=1) == ("done", "done")
    got_a = set(a.island.population) - pa
    got_b = set(b.island.population) - pb
    assert len(got_a) == len(got_b) == 1
    assert got_a <= pb and got_b <= pa  # each holds what the other sent
    assert a.island.migrations == b.island.migrations == 1


def test_matches_direct_island_migration():
    """Same draws as the simulator's direct emigrant/immigrate (lockstep equality)."""
    a, b = pair()
    ia, ib = island(1), island(2)
    ta, tb = ia.emigrant(), ib.emigrant()
    ia.immigrate(tb.genome, tb.record, ta)
    ib.immigrate(ta.genome, ta.record, tb)
    exchange_in_process(a, b, xid=5)
    assert a.island.population == ia.population and b.island.population == ib.population
    assert a.island.records == ia.records and b.island.records == ib.records


def test_zmq_exchange_between_threads():
    a = Endpoint(island(1), ZmqTransport(), timeout=5.0)
    b = Endpoint(island(2), ZmqTransport(), timeout=5.0)
    try:
        out = {}
        t = threading.Thread(target=lambda: out.setdefault("b", b.exchange(3, a.address, False)))
        t.start()
        out["a"] = a.exchange(3, b.address, True)
        t.join(10)
        assert out == {"a": "done", "b": "done"}
    finally:
        a.close()
        b.close()


def test_offer_arriving_before_the_encounter_event_is_kept():
    a, b = pair()
    a.begin(4, b.address, initiator=True)
    b.pump()  # offer arrives: b does not know xid 4 yet, keeps it
    b.begin(4, a.address, initiator=False)
    for _ in range(4):
        a.pump()
        b.pump()
    assert a.outcomes[4] == b.outcomes[4] == "done"


def drain(endpoint: Endpoint) -> None:
    """What a vanished robot had in its inbox is lost with it."""
    while endpoint.transport.recv(0) is not None:
        pass


def test_responder_vanishes_before_reading_the_offer():
    clock = FakeClock()
    a, b = pair(clock=clock)
    pa = a.island.population
    b.begin(9, a.address, initiator=False)
    a.begin(9, b.address, initiator=True)
    drain(b)
    clock.t += 10.0
    a.pump()
    assert a.outcomes[9] == "timeout" and a.island.population == pa
    whole(a.island)


def test_initiator_vanishes_after_its_offer():
    clock = FakeClock()
    a, b = pair(clock=clock)
    pa, pb = a.island.population, b.island.population
    b.begin(9, a.address, initiator=False)
    a.begin(9, b.address, initiator=True)
    b.pump()  # b answers and holds a's genome, waiting for the commit
    drain(a)
    clock.t += 10.0
    b.pump()
    assert b.outcomes[9] == "timeout" and b.island.population == pb
    assert a.island.population == pa  # a never read the answer
    whole(b.island)


def test_responder_vanishes_after_its_answer():
    clock = FakeClock()
    a, b = pair(clock=clock)
    pa, pb = a.island.population, b.island.population
    b.begin(9, a.address, initiator=False)
    a.begin(9, b.address, initiator=True)
    b.pump()
    a.pump()  # a immigrates and commits; b is gone
    drain(b)
    assert a.outcomes[9] == "done" and len(set(a.island.population) - set(pa)) == 1
    assert b.island.population == pb  # b never saw the commit: unchanged, whole
    whole(a.island)
    whole(b.island)


def test_abort_ends_the_exchange_at_once():
    hub = InProcessHub()
    a = Endpoint(island(1), InProcessTransport(hub, "a"))
    raw = InProcessTransport(hub, "x")
    pa = a.island.population
    a.begin(2, raw.address, initiator=True)
    assert decode(raw.recv(0)).kind == "offer"
    raw.send(a.address, encode(Message("abort", 2, raw.address)))
    a.pump()
    assert a.outcomes[2] == "aborted" and a.island.population == pa


def test_hostile_answers_never_touch_the_island():
    clock = FakeClock()
    hub = InProcessHub()
    a = Endpoint(island(1), InProcessTransport(hub, "a"), clock=clock)
    raw = InProcessTransport(hub, "x")
    third = InProcessTransport(hub, "third")
    pa, ra = a.island.population, a.island.records
    a.begin(2, raw.address, initiator=True)
    good = encode(Message("answer", 2, raw.address, island(5).population[0], FitnessRecord(1.0)))
    for sender, data in [(raw, b""), (raw, b"\xff" * 100), (raw, good[:-3]),
                         (raw, b"\x00" * 400_000),
                         (third, good),  # right xid, forged "from": a third party
                         (raw, encode(Message("commit", 2, raw.address)))]:  # initiators take no commits
        sender.send(a.address, data)
        a.pump()
    assert a.rejected == 6 and 2 not in a.outcomes
    assert a.island.population == pa and a.island.records == ra
    clock.t += 10
    a.pump()
    assert a.outcomes[2] == "timeout" and a.island.population == pa


def test_unexpected_offer_is_not_answered():
    hub = InProcessHub()
    b = Endpoint(island(2), InProcessTransport(hub, "b"))
    raw = InProcessTransport(hub, "x")
    pb = b.island.population
    raw.send(b.address, encode(Message("offer", 8, raw.address, island(5).population[0],
                                       FitnessRecord(1.0))))
    b.pump()
    assert raw.recv(0) is None and b.island.population == pb


def test_stale_ticket_drops_the_immigrant():
    a, b = pair()
    b.begin(6, a.address, initiator=False)
    a.begin(6, b.address, initiator=True)
    b.pump()
    # a's sent member is replaced (survivor selection) before the answer arrives
    slot = a._open[6].ticket.slot
    a.island._put(slot, island(7).population[0], FitnessRecord(9.0))
    before = a.island.population
    a.pump()
    assert a.outcomes[6] == "stale" and a.island.population == before
