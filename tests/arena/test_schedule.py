"""Schedules: the right mode for every station at every tick (docs/spec.md §4.5, docs/spec.md §5)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.schedule import (
    MODE_CODE,
    Change,
    Cycle,
    Gradual,
    ScheduleError,
    blink_phases,
    expand,
    parse_entries,
)
from swarmevo.experiment.registry import paper_schedule

RS, RB, BB = MODE_CODE["red_shining"], MODE_CODE["red_blinking"], MODE_CODE["blue_blinking"]
N = 10


def _modes_every_tick(sched, n_ticks):
    """(n_ticks, N) mode table computed from the events by a running overwrite."""
    table = np.empty((n_ticks, N), np.int8)
    cur = np.zeros(N, np.int8)
    k = 0
    starts = np.concatenate([[0], np.flatnonzero(np.diff(sched.tick)) + 1, [len(sched.tick)]])
    bounds = list(sched.tick[starts[:-1]]) + [n_ticks]
    t = 0
    for g in range(len(starts) - 1):
        t_next = min(int(bounds[g]), n_ticks)
        table[t:t_next] = cur
        t = t_next
        for k in range(starts[g], starts[g + 1]):
            cur[sched.station[k]] = sched.mode[k]
    table[t:] = cur
    return table


def _expected(name, order_rank, n_ticks):
    """Mode of each station per tick, written from the docs/spec.md §5 text."""
    t = np.arange(n_ticks)[:, None]
    k = order_rank[None, :]  # position of the station in the random order
    if name == "structural":
        return np.where(t >= 100_000 * (k + 1), BB, RB)
    if name == "B":
        return np.broadcast_to(np.where(t >= 3_500_000, BB, np.where(t >= 1_500_000, RB, RS)),
                               (n_ticks, N))
    if name == "C":
        return np.broadcast_to(np.where(t >= 3_500_000, BB, RB), (n_ticks, N))
    return np.full((n_ticks, N), BB)


@pytest.mark.slow
@pytest.mark.parametrize("name,n_ticks", [("structural", 2_000_000), ("A", 5_000_000),
                                          ("B", 5_000_000), ("C", 5_000_000),
                                          ("D", 5_000_000)])
def test_paper_schedules_every_tick(name, n_ticks):
    sched = expand(paper_schedule(name), N, np.random.default_rng(1))
    table = _modes_every_tick(sched, n_ticks)
    # the random order of a gradual change: rank of each station by its change tick
    changes = [sched.station_changes(s)[0] for s in range(N)]
    rank = np.argsort(np.argsort([c[-1] for c in changes]))
    if name == "A":
        rank_rb = np.argsort(np.argsort([c[1] for c in changes]))
        assert not np.array_equal(rank, rank_rb)  # one order per gradual change
        t = np.arange(n_ticks)[:, None]
        exp = np.where(t >= 3_100_000 + 100_000 * rank[None], BB,
                       np.where(t >= 1_100_000 + 100_000 * rank_rb[None], RB, RS))
    else:
        exp = _expected(name, rank, n_ticks)
    assert np.array_equal(table, exp)
    for t in (0, 99_999, 100_000, 1_000_000, 1_500_000, 3_499_999, 3_500_000, 4_999_999):
        if t >= n_ticks:
            continue
        assert np.array_equal(sched.mode_at(t), table[t])


def test_gradual_order_fixed_per_replicate_and_random_across():
    e1 = expand(paper_schedule("structural"), N, np.random.default_rng(5))
    e2 = expand(paper_schedule("structural"), N, np.random.default_rng(5))
    e3 = expand(paper_schedule("structural"), N, np.random.default_rng(6))
    assert np.array_equal(e1.station, e2.station)
    assert not np.array_equal(e1.station, e3.station)
    # times: start + k*(end-start)/(n-1)
    g = e1.tick[e1.mode == BB]
    assert list(g) == [100_000 * (k + 1) for k in range(N)]


def test_single_station_change_and_override_order():
    s = expand([Change(tick=0, mode="red_blinking"), Change(tick=5, mode="blue_blinking",
                station=3), Change(tick=5, mode="red_shining")], 4, np.random.default_rng())
    assert list(s.mode_at(4)) == [RB] * 4
    assert list(s.mode_at(5)) == [RS] * 4  # later entry at the same tick wins
    s = expand([{"kind": "change", "tick": 10, "mode": "blue_blinking", "station": 1}], 3,
               np.random.default_rng())
    assert list(s.mode_at(9)) == [RS] * 3 and list(s.mode_at(10)) == [RS, BB, RS]
    with pytest.raises(ScheduleError, match="station 7"):
        expand([Change(tick=0, mode="red_shining", station=7)], 4, np.random.default_rng())
    with pytest.raises(ScheduleError, match="unknown"):
        paper_schedule("E")
    with pytest.raises(ValueError, match="before it starts"):
        Gradual(start=10, end=5, mode="red_blinking")


def test_kernel_applies_schedule_each_tick():
    """The compiled tick shows the schedule's mode at every tick (compressed A)."""
    sched = [Change(tick=0, mode="red_shining"),
             Gradual(start=11, end=20, mode="red_blinking"),
             Gradual(start=31, end=40, mode="blue_blinking")]
    b = ArenaBatch(ArenaConfig(), [4, 5], sched)
    ref = [expand(sched, N, _rng_of(b, a)) for a in range(2)]
    for t in range(50):
        assert b.tick == t
        for a in range(2):
            assert np.array_equal(b.array("mode")[a], ref[a].mode_at(t)), (t, a)
            names = [st["mode"] for st in b.scene(a)["stations"]]
            assert names == ref[a].mode_names_at(t)
        b.step_actions(np.zeros((2, 4, 2)))


def _rng_of(batch, a):
    # the schedule stream of arena a: child 2 of its SeedSequence (see batch.py)
    from swarmevo.arena.batch import _child

    return _child(np.random.SeedSequence([4, 5][a]), 2)


def test_blink_phases():
    p = blink_phases(1000, 10, np.random.default_rng(0))
    assert p.min() == 0 and p.max() == 9 and p.dtype == np.int64


# -- docs/spec.md §4.5: the cyclic change --------------------------------------------

def test_cycle_switches_every_station_round_the_modes():
    c = Cycle(start=10, end=45, period=10, modes=("red_blinking", "blue_blinking"))
    assert c.switches == 4  # 10, 20, 30, 40 (50 is after end)
    assert c.ticks_and_modes() == [(10, "red_blinking"), (20, "blue_blinking"),
                                   (30, "red_blinking"), (40, "blue_blinking")]
    ex = expand([Change(tick=0, mode="red_shining"), c], 3, np.random.default_rng(0))
    for t, want in ((0, "red_shining"), (9, "red_shining"), (10, "red_blinking"),
                    (19, "red_blinking"), (20, "blue_blinking"), (35, "red_blinking"),
                    (49, "blue_blinking"), (10**6, "blue_blinking")):
        assert ex.mode_names_at(t) == [want] * 3, t
    # a later entry wins over the cycle at the same tick (stable order)
    ex = expand([c, Change(tick=20, mode="red_shining", station=1)], 3, np.random.default_rng(0))
    assert ex.mode_names_at(25) == ["blue_blinking", "red_shining", "blue_blinking"]


def test_cycle_from_toml_data_and_its_errors():
    (c,) = parse_entries([{"kind": "cycle", "start": 0, "end": 100, "period": 50,
                           "modes": ["red_shining", "blue_blinking"]}])
    assert isinstance(c, Cycle) and c.switches == 3
    bad = [({"period": 0}, "greater than or equal to 1"),
           ({"end": -1}, "greater than or equal to 0"),
           ({"start": 200}, "ends before it starts"),
           ({"modes": []}, "at least 1"),
           ({"modes": ["green"]}, "red_shining"),
           ({"period": 1, "end": 10**9}, "at most 1,000,000"),
           ({"every": 3}, "Extra inputs")]
    base = {"kind": "cycle", "start": 0, "end": 100, "period": 50, "modes": ["red_shining"]}
    for change, message in bad:
        with pytest.raises(ValueError, match=message):
            parse_entries([{**base, **change}])


def test_kernel_applies_a_cycle_each_tick():
    sched = [Change(tick=0, mode="red_shining"),
             Cycle(start=5, end=40, period=7, modes=("blue_blinking", "red_blinking",
                                                      "red_shining"))]
    b = ArenaBatch(ArenaConfig(), [4, 5], sched)
    ref = expand(sched, b.n_stations, np.random.default_rng(0))  # no gradual: no draws
    for t in range(45):
        for a in range(2):
            assert np.array_equal(b.array("mode")[a], ref.mode_at(t)), (t, a)
        b.step_actions(np.zeros((2, 4, 2)))
