"""Station rules against a slow pure-Python reference (docs/spec.md §4.4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.stations import (
    BLACK,
    BLUE,
    RED,
    fill_station_colors,
    station_color_code,
    update_stations,
)

MAX, CHARGE, RECHARGE = 20, 25, 125
RANGE = 0.11


class RefStation:
    """docs/spec.md §4 read literally: a queue of in-range robots in arrival order."""

    def __init__(self) -> None:
        self.supply = MAX
        self.queue: list[int] = []
        self.holder: int | None = None
        self.charging = 0
        self.idle = 0

    def tick(self, in_range: list[int]) -> int | None:
        """One tick; returns the robot that gained a point, if any."""
        self.queue = [r for r in self.queue if r in in_range]
        self.queue += [r for r in sorted(in_range) if r not in self.queue]
        holder = self.queue[0] if self.queue else None
        if holder != self.holder:
            self.charging = 0
        self.holder = holder
        gained = None
        if holder is not None and self.supply > 0:
            self.charging += 1
            if self.charging == CHARGE:
                self.charging = 0
                self.supply -= 1
                gained = holder
        else:
            self.charging = 0
        if not in_range and self.supply < MAX:
            self.idle += 1
            if self.idle == RECHARGE:
                self.idle = 0
                self.supply += 1
        else:
            self.idle = 0
        return gained


def _script(rng, n_ticks, n_robots, stations):
    """Robot positions per tick: dwell near a random station or away, switching on
    multiples of 25 ticks so that same-tick arrivals happen often."""
    pos = np.empty((n_ticks, n_robots, 2))
    for r in range(n_robots):
        t = 0
        while t < n_ticks:
            dwell = 25 * int(rng.integers(1, 40))
            target = int(rng.integers(-1, len(stations)))
            for k in range(t, min(n_ticks, t + dwell)):
                if target < 0:
                    pos[k, r] = (1.9, 1.9)
                else:
                    ang = rng.uniform(0, 2 * np.pi)
                    d = rng.uniform(0.0, RANGE * 1.05) if rng.random() < 0.97 else 0.5
                    pos[k, r] = stations[target] + d * np.array([np.cos(ang), np.sin(ang)])
            t += dwell
    return pos


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_reference(seed):
    rng = np.random.default_rng(seed)
    stations = np.array([[0.5, 0.5], [0.9, 0.5], [0.5, 1.2]])
    n_robots, n_ticks = 5, 30_000
    script = _script(rng, n_ticks, n_robots, stations)
    S = len(stations)
    supply = np.full(S, MAX, np.int64)
    occupant = np.full(S, -1, np.int64)
    since = np.full((S, n_robots), -1, np.int64)
    charge = np.zeros(S, np.int64)
    recharge = np.zeros(S, np.int64)
    score = np.zeros(n_robots, np.int64)
    ref = [RefStation() for _ in range(S)]
    ref_score = np.zeros(n_robots, np.int64)
    pose = np.zeros((n_robots, 3))
    dispensed = 0
    takeovers = 0
    for t in range(n_ticks):
        pose[:, :2] = script[t]
        prev = occupant.copy()
        dispensed += update_stations(pose, stations, RANGE, supply, occupant, since, charge,
                                     recharge, score, t, MAX, CHARGE, RECHARGE)
        for s in range(S):
            d = np.hypot(*(script[t] - stations[s]).T)
            in_range = [r for r in range(n_robots) if d[r] <= RANGE]
            got = ref[s].tick(in_range)
            if got is not None:
                ref_score[got] += 1
            assert supply[s] == ref[s].supply, (t, s)
            assert (occupant[s] if occupant[s] >= 0 else None) == ref[s].holder, (t, s)
            assert 0 <= supply[s] <= MAX
            if not in_range:
                assert occupant[s] == -1
            elif prev[s] >= 0 and prev[s] != occupant[s] and len(in_range) > 1:
                takeovers += 1
        assert np.array_equal(score, ref_score), t
    assert dispensed == score.sum() > 50
    assert takeovers > 5  # the scripts exercise hand-overs between waiting robots


def test_one_point_per_25_ticks_and_recharge():
    stations = np.array([[1.0, 1.0]])
    pose = np.array([[1.0, 1.05, 0.0], [1.0, 1.08, 0.0]])
    supply = np.array([MAX])
    occupant = np.array([-1])
    since = np.full((1, 2), -1)
    charge, recharge = np.zeros(1, np.int64), np.zeros(1, np.int64)
    score = np.zeros(2, np.int64)
    args = (stations, RANGE, supply, occupant, since, charge, recharge, score)
    gained_at = []
    for t in range(600):
        if update_stations(pose, *args, t, MAX, CHARGE, RECHARGE):
            gained_at.append(t)
    # both arrive at tick 0: robot 0 (lowest index) charges, 1 point per 25 ticks
    assert gained_at == [24 + 25 * k for k in range(20)]
    assert list(score) == [20, 0] and supply[0] == 0 and occupant[0] == 0
    pose[0, :2] = (0.2, 0.2)  # the occupant leaves; robot 1 takes over, but supply is 0
    update_stations(pose, *args, 600, MAX, CHARGE, RECHARGE)
    assert occupant[0] == 1 and supply[0] == 0
    pose[1, :2] = (0.3, 0.2)  # nobody near: +1 supply every 125 ticks
    for t in range(601, 601 + 125 * 3):
        update_stations(pose, *args, t, MAX, CHARGE, RECHARGE)
    assert supply[0] == 3 and occupant[0] == -1


def test_colours():
    # docs/spec.md §4.5
    assert station_color_code(0, 3, 5, 0, 10, 5) == RED
    assert station_color_code(1, 0, 5, 4, 10, 5) == BLACK
    assert station_color_code(1, 0, 5, 5, 10, 5) == RED
    assert station_color_code(2, 7, 5, 0, 10, 5) == BLUE  # (0 + 7) % 10 >= 5
    assert station_color_code(2, 7, 5, 3, 10, 5) == BLACK
    assert station_color_code(0, 0, 0, 0, 10, 5) == BLACK  # empty


def test_accounting_in_full_runs():
    """Total points == total supply drawn; supply within [0, 20]."""
    from swarmevo.genome import Genome

    cfg = ArenaConfig()
    b = ArenaBatch(cfg, [1, 2, 3], [{"tick": 0, "mode": "red_shining"}])
    rng = np.random.default_rng(4)
    b.set_genomes([[Genome.random(rng) for _ in range(4)] for _ in range(3)])
    prev_supply = b.array("supply")
    drawn = np.zeros(3, np.int64)
    restored = np.zeros(3, np.int64)
    for _ in range(400):
        before = b.scores
        b.run(25)
        gained = b.scores - before
        sup = b.array("supply")
        assert sup.min() >= 0 and sup.max() <= cfg.max_supply
        diff = sup - prev_supply
        # within 25 ticks a station gives at most one point and recharges at most once
        assert diff.min() >= -1 and diff.max() <= 1
        drawn += -np.minimum(diff, 0).sum(axis=1)
        restored += np.maximum(diff, 0).sum(axis=1)
        # each station gives at most one point per 25 ticks, so a robot at most S
        assert gained.max() <= cfg.n_stations
        prev_supply = sup
    total = b.dispensed
    assert total.min() > 0
    assert np.array_equal(total, b.scores.sum(axis=1))
    # within 25 ticks a station cannot both give a point and recharge (that needs
    # 125 ticks with nobody near), so the supply changes count both exactly
    assert np.array_equal(total, drawn)
    assert np.array_equal(b.array("supply").sum(axis=1), cfg.max_supply * 10 - drawn + restored)


@settings(max_examples=300, deadline=None)
@given(t=st.integers(0, 10**9), period=st.integers(1, 25), data=st.data())
def test_station_colours_of_a_tick_are_each_stations_code(t, period, data):
    # fill_station_colors reduces t once per tick; every station must still get the
    # colour station_color_code gives it, phases outside [0, period) included
    black = data.draw(st.integers(0, period))
    n = data.draw(st.integers(1, 12))
    modes = np.array(data.draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)), np.int64)
    phases = np.array(data.draw(st.lists(st.integers(-3 * period, 3 * period), min_size=n,
                                         max_size=n)), np.int64)
    supply = np.array(data.draw(st.lists(st.integers(-1, 3), min_size=n, max_size=n)), np.int64)
    palette = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = np.full((n, 3), np.nan)
    fill_station_colors(modes, phases, supply, t, period, black, palette, out)
    want = [palette[station_color_code(m, p, s, t, period, black)]
            for m, p, s in zip(modes, phases, supply, strict=True)]
    np.testing.assert_array_equal(out, np.array(want))
