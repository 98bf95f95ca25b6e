"""Ticks, leases and fitness records bounded by what the protocol allows at that moment
(docs/spec.md §3.4, docs/wire-format.md "World protocol" and "Limits"), for every
algorithm's messages: no act ahead of the world, no record heavier than the
evaluations so far could make it, no broadcast score above what a period so far can give."""

from __future__ import annotations

import math
from types import SimpleNamespace

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmevo.algorithms.base import FitnessRecord
from swarmevo.algorithms.island import Island
from swarmevo.distributed import server as server_module
from swarmevo.distributed import world_protocol as wp
from swarmevo.distributed.api import _limits, robot_settings
from swarmevo.distributed.exchange import Endpoint, ImmigrationLimits, exchange_in_process
from swarmevo.distributed.server import ArenaServer
from swarmevo.distributed.transport import InProcessHub, InProcessTransport
from swarmevo.distributed.wire import Message, encode
from swarmevo.genome import Genome
from swarmevo.io import robot_state_to_dict
from tests.distributed.conftest import make_robot
from tests.distributed.test_server import HELLO, Frame

PERIOD = 100
HEAVY = 1e4  # the immortal record: fitness within the score range, weight of 10^4 periods


# -- the world: acts only for the current tick ---------------------------------------
@pytest.fixture
def world(monkeypatch):
    clock = SimpleNamespace(t=1000.0)
    monkeypatch.setattr(server_module, "time",
                        SimpleNamespace(monotonic=lambda: clock.t, sleep=lambda _: None))
    s = ArenaServer(server_module.ArenaConfig(n_robots=2), bind="tcp://127.0.0.1:0",
                    robot_timeout=2.0)
    s.clock = clock

    def pump(timeout: float) -> None:  # nothing arrives; time passes
        clock.t += max(timeout, 0.25)

    s._pump = pump
    yield s
    s._close()


def act(tick: int) -> Frame:
    return Frame(wp.encode("act", tick=tick, motors=[1.0, 1.0]))


def test_an_act_for_a_tick_to_come_is_garbage_and_holds_no_slot(world):
    squatter, honest = b"\x01" * 16, b"\x02" * 16
    world._handle([Frame(squatter), Frame(HELLO)])
    world._handle([Frame(honest), Frame(HELLO)])
    assert world.live == [0, 1]
    world._handle([Frame(squatter), act(2**62)])
    assert world.stats["garbage"] == 1 and world.slots[0].acted == -1
    assert world.slots[0].good == 0
    # the tick waits for the squatter's command of tick 0, which never comes: it is
    # dropped after robot_timeout and its slot is free for the next member
    world._handle([Frame(honest), act(0)])
    world._tick(0.0)
    assert world.live == [1] and world.batch.tick == 1
    assert world.slots[1].acted == 0 and world.slots[1].good == 1
    third = b"\x03" * 16
    world._handle([Frame(third), Frame(HELLO)])
    assert world.live == [0, 1] and world.slots[0].identity == third


def test_a_late_act_is_ignored_and_a_current_one_counts(world):
    rid = b"\x01" * 16
    world._handle([Frame(rid), Frame(HELLO)])
    world._handle([Frame(rid), act(0)])
    world._tick(0.0)
    world._handle([Frame(rid), act(0)])  # a duplicate of tick 0, now at tick 1
    assert world.slots[0].acted == 0 and world.stats["garbage"] == 0
    world._handle([Frame(rid), act(1)])
    assert world.slots[0].acted == 1 and world.slots[0].good == 2


def test_the_schema_refuses_negative_and_oversized_ticks():
    for tick in (-1, 2**63):
        with pytest.raises(wp.ProtocolError):
            wp.decode(wp.encode("act", tick=tick, motors=[0.0, 0.0]), "robot")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(0, 2), st.one_of(
    st.integers(-2**64, 2**64), st.floats(allow_nan=True), st.booleans(), st.text(max_size=3),
    st.none())), max_size=12))
def test_fuzzed_acts_never_run_ahead_of_the_world(world, acts):
    """Whatever members send, none has acted for a tick the world has not reached."""
    ids = [bytes([k + 1]) * 16 for k in range(3)]
    for rid in ids:
        world._handle([Frame(rid), Frame(HELLO)])
    for who, tick in acts:
        try:
            data = msgpack.packb({"t": "act", "v": wp.VERSION, "tick": tick,
                                  "motors": [0.5, -0.5]})
        except (OverflowError, TypeError):
            continue
        world._handle([Frame(ids[who]), Frame(data)])
        assert all(s.acted <= world.batch.tick for s in world.slots)


# -- migration records: no heavier than the evaluations so far -------------------------
def island(seed: int, weight: float = 0.0) -> Island:
    robot = make_robot("paper", seed, mu=4)
    records = [FitnessRecord(1.0, weight, weight * 1.0) for _ in robot.records]
    return Island(list(robot.population), robot.params, np.random.default_rng(seed), records)


def limits(robot) -> ImmigrationLimits:
    return _limits(robot, robot_settings(mu=4, evaluation_ticks=PERIOD), 0.2, 4.0, None)


def test_robot_processes_bound_records_by_periods_and_the_largest_offspring_weight():
    lim = limits(island(1))
    assert (lim.eval_ticks, lim.offspring_weight, lim.max_rate) == (PERIOD, 1.0, 0.2)
    assert lim.max_score == 0.2 * PERIOD + 1.0 and lim.start_weight == 0.0
    assert lim.max_weight(650) == 7.0  # 6 whole periods and the current one
    heavy_start = limits(island(1, weight=30.0))
    assert heavy_start.start_weight == 30.0 and heavy_start.max_weight(0) == 31.0


@pytest.mark.parametrize("initiator", [True, False])
def test_an_immortal_record_is_refused_either_way(initiator):
    ours, theirs = island(1), island(2, weight=HEAVY)
    hub = InProcessHub()
    a = Endpoint(ours, InProcessTransport(hub, "a"), immigration=limits(ours))
    b = Endpoint(theirs, InProcessTransport(hub, "b"))
    a.tick = b.tick = 650
    before = robot_state_to_dict(ours)
    oa, _ = exchange_in_process(a, b, 1) if initiator else exchange_in_process(b, a, 1)[::-1]
    assert oa == "refused" and a.refusals == {"record": 1}
    state = robot_state_to_dict(ours)
    assert state["members"] == before["members"] and ours.migrations == 0


def test_a_record_the_periods_so_far_allow_is_taken():
    ours, theirs = island(1), island(2, weight=7.0)
    hub = InProcessHub()
    a = Endpoint(ours, InProcessTransport(hub, "a"), immigration=limits(ours))
    b = Endpoint(theirs, InProcessTransport(hub, "b"))
    a.tick = 650
    assert exchange_in_process(a, b, 1)[0] == "done" and ours.migrations == 1
    a.tick = 599  # the same weight one period earlier is one too many
    theirs2 = island(3, weight=7.0)
    c = Endpoint(theirs2, InProcessTransport(hub, "c"))
    assert exchange_in_process(a, c, 2)[0] == "refused"


@given(w=st.floats(0.0, 1e6), tick=st.integers(0, 10**7))
def test_the_weight_bound_is_the_periods_so_far(w, tick):
    lim = ImmigrationLimits(max_score=21.0, eval_ticks=PERIOD, offspring_weight=1.0)
    g = Genome.random(np.random.default_rng(0))
    why = lim.check(g, FitnessRecord(1.0, w, w), island(1), tick)
    assert (why is None) == (w <= (tick // PERIOD + 1) * (1 + 1e-9))


# -- broadcasts: a score no higher than the period so far can give -----------------------
def broadcast_pair(algorithm: str):
    a, b = make_robot(algorithm, 1, mu=4), make_robot(algorithm, 2, mu=4)
    hub = InProcessHub()
    ea = Endpoint(a, InProcessTransport(hub, "a"), immigration=limits(a))
    eb = Endpoint(b, InProcessTransport(hub, "b"))
    return a, b, ea, eb


@pytest.mark.parametrize("algorithm", ["medea", "monee"])
@pytest.mark.parametrize(("score", "taken"), [(HEAVY, False), (12.0, False), (11.0, True),
                                              (-1.0, False), (0.0, True)])
def test_broadcast_scores_are_bounded_by_the_period_so_far(algorithm, score, taken):
    a, b, ea, eb = broadcast_pair(algorithm)
    ea.tick = eb.tick = 650  # 50 ticks into the period at 0.2 points a tick: at most 11
    ea.begin_broadcast(3, eb.address, a.broadcast(1.0))
    eb.begin_broadcast(3, ea.address, b.broadcast(score))
    for _ in range(4):
        ea.pump(0.0)
        eb.pump(0.0)
    assert (ea.outcomes[3] == "done") == taken
    assert (3 in ea.heard) == taken and ea.refusals == ({} if taken else {"record": 1})


def test_a_boundary_tick_allows_a_whole_period():
    lim = limits(make_robot("monee", 1, mu=4))
    assert lim.max_broadcast_score(700) == 0.2 * PERIOD + 1.0
    assert lim.max_broadcast_score(701) == 0.2 + 1.0
    assert math.isclose(lim.max_broadcast_score(799), 0.2 * 99 + 1.0)


def test_mu1_online_takes_nothing_however_heavy():
    robot = make_robot("mu1-online", 1, mu=4)
    hub = InProcessHub()
    end = Endpoint(robot, InProcessTransport(hub, "r"), immigration=limits(robot))
    mallory = InProcessTransport(hub, "m")
    before = robot_state_to_dict(robot)
    g = Genome.random(np.random.default_rng(0))
    for kind in ("offer", "answer"):
        mallory.send(end.address, encode(Message(kind, 1, mallory.address, g,
                                                 FitnessRecord(20.0, HEAVY, 20.0 * HEAVY))))
    mallory.send(end.address, encode(Message("broadcast", 2, mallory.address, g,
                                             score=HEAVY, serial=0)))
    for _ in range(4):
        end.pump(0.0)
    assert robot_state_to_dict(robot) == before
