"""Each robot's slot table of the stations it is within charging range of
(swarmevo.arena.ranges, docs/spec.md §4.4): the bound on its size, the pair
search, and the arena against the rules on one arrival tick per station and
robot (the S x R layout), in NumPy and Python, every tick."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from swarmevo.arena import batch as batch_module
from swarmevo.arena import ranges
from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import station_gaps
from swarmevo.arena.schedule import Relocate
from swarmevo.arena.stations import RECHARGE_NOBODY_IN_RANGE, RECHARGE_RULES

# ------------------------------------------------------------------ the bound


def _in_disc_packing(rng, rho, delta, tries):
    """Centres within rho of the origin, pairwise at least delta apart (by the
    placement's test), added at random points where they fit."""
    pts = np.zeros((0, 2))
    for _ in range(tries):
        r = rho * math.sqrt(rng.uniform()) if rng.uniform() < 0.7 else rho
        a = rng.uniform(0, 2 * math.pi)
        p = np.array([r * math.cos(a), r * math.sin(a)])
        if p @ p > rho * rho:
            continue
        d = pts - p
        if (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] >= delta * delta).all():
            pts = np.vstack([pts, p])
    return pts


def _rings(rho, delta):
    """The tight layouts: a regular n-gon on the range's circle with a centre or
    without, where its side keeps the spacing."""
    out = []
    for n in range(1, 40):
        a = 2 * math.pi * np.arange(n) / n
        ring = rho * np.column_stack([np.cos(a), np.sin(a)])
        for pts in (ring, np.vstack([ring, [[0.0, 0.0]]])):
            d = pts[:, None] - pts[None]
            d2 = (d * d).sum(-1)
            if (d2[~np.eye(len(pts), dtype=bool)] >= delta * delta).all():
                out.append(pts)
    return out


@settings(max_examples=150)
@given(ratio=st.floats(0.3, 6.0), rho=st.floats(0.002, 12.0), seed=st.integers(0, 2**32 - 1))
def test_no_more_centres_within_range_of_a_point_than_the_bound(ratio, rho, seed):
    """charge_slots' proof, tried: greedy packings of the range's disc and the tight
    rings hold at most the bound (ratio = spacing / range)."""
    delta = rho * ratio
    k = ranges.charge_slots(rho, delta)
    rng = np.random.default_rng(seed)
    most = max(len(p) for p in [_in_disc_packing(rng, rho, delta, 400), *_rings(rho, delta)])
    assert most <= k
    if ratio > 1.0:  # where the proof's first part decides, a ring meets the bound
        assert most >= k - 1  # (less one: a ring exactly at the spacing, rounded)


def test_the_bound_at_its_thresholds_and_in_the_papers_arena():
    rho = 1.0
    for n, delta in ((2, 2.0), (3, math.sqrt(3)), (4, math.sqrt(2)),
                     (5, 2 * math.sin(math.pi / 5)), (6, 1.0)):
        assert ranges.charge_slots(rho, delta * 1.001) == n - 1
        assert ranges.charge_slots(rho, delta * 0.999) >= n
    assert ranges.charge_slots(1.0, 0.5) == 25  # (1 + 2 / 0.5)^2
    c = ArenaConfig()
    assert c.charge_range == pytest.approx(0.11) and station_gaps(c)[1] == 0.2
    assert ranges.slots(c) == 2 == ranges.slots(ArenaConfig(scale_to_robots=4096))
    assert ranges.slots(ArenaConfig(n_stations=1)) == 1
    assert ranges.slots(ArenaConfig(n_stations=0)) == 1


@settings(max_examples=60)
@given(n=st.integers(0, 40), m=st.integers(0, 40), dist=st.floats(0.0, 3.0),
       seed=st.integers(0, 2**32 - 1), odd=st.booleans())
def test_pairs_within_is_the_brute_force_test(n, m, dist, seed, odd):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-2, 5, (n, 2))
    b = np.vstack([rng.uniform(-2, 5, (m, 2)), a[: m // 3]])  # some at the same place
    if odd and n:
        a[0, 0] = np.nan
        b[-1:, 1] = np.inf
    i, j = ranges.pairs_within(a, b, dist)
    dx = a[:, None, 0] - b[None, :, 0]
    dy = a[:, None, 1] - b[None, :, 1]
    ei, ej = np.nonzero(dx * dx + dy * dy <= dist * dist)
    assert i.tolist() == ei.tolist() and j.tolist() == ej.tolist()


def test_tables_and_the_dense_layout_convert_both_ways():
    rng = np.random.default_rng(3)
    dense = np.where(rng.uniform(size=(2, 7, 5)) < 0.3, rng.integers(0, 50, (2, 7, 5)), -1)
    in_range, since = ranges.from_dense(dense, dense >= 0, 7)
    assert np.array_equal(ranges.to_dense(in_range, since, 7), dense)
    for a in range(2):
        for r in range(5):
            used = in_range[a, r][in_range[a, r] >= 0]
            assert used.tolist() == np.flatnonzero(dense[a, :, r] >= 0).tolist()
            assert (in_range[a, r, len(used):] == -1).all()
            assert (since[a, r, len(used):] == -1).all()
    most = int((dense >= 0).sum(axis=1).max())
    with pytest.raises(ranges.SlotError, match="holds"):
        ranges.from_dense(dense, dense >= 0, most - 1)


# ------------------------------------------------- the S x R rules as a reference


class DenseStations:
    """docs/spec.md §4.4 on ``since[s, r]`` (one arrival tick per station and robot,
    -1 out of range), as the arena kept it before the slot tables."""

    def __init__(self, config: ArenaConfig) -> None:
        c = config
        S, R = c.n_stations, c.n_robots
        self.c = c
        self.since = np.full((S, R), -1, np.int64)
        self.supply = np.full(S, c.max_supply, np.int64)
        self.occupant = np.full(S, -1, np.int64)
        self.charge = np.zeros(S, np.int64)
        self.recharge = np.zeros(S, np.int64)
        self.score = np.zeros(R, np.int64)

    def _charge(self, s, occ, anyone):
        c = self.c
        charging = occ >= 0 and self.supply[s] > 0
        if charging:
            self.charge[s] += 1
            if self.charge[s] >= c.charge_ticks:
                self.charge[s] = 0
                self.supply[s] -= 1
                self.score[occ] += 1
        else:
            self.charge[s] = 0
        rule = RECHARGE_RULES.index(c.recharge_rule)
        busy = anyone if rule == RECHARGE_NOBODY_IN_RANGE else charging
        if not busy and self.supply[s] < c.max_supply:
            self.recharge[s] += 1
            if self.recharge[s] >= c.recharge_ticks:
                self.recharge[s] = 0
                self.supply[s] += 1
        else:
            self.recharge[s] = 0

    def tick(self, pose, stations, t):
        cr = self.c.charge_range
        dx = pose[None, :, 0] - stations[:, None, 0]
        dy = pose[None, :, 1] - stations[:, None, 1]
        d2 = dx * dx + dy * dy
        inr = d2 <= cr * cr
        self.since = np.where(inr, np.where(self.since < 0, t, self.since), -1)
        anyone = inr.any(axis=1)
        since, occupant = self.since, self.occupant

        def by_arrival(s):
            r = np.flatnonzero(inr[s])
            return r[np.lexsort((r, since[s, r]))]

        if not self.c.single_station:
            for s in range(len(stations)):
                occ = occupant[s]
                if occ >= 0 and since[s, occ] < 0:
                    occ = -1
                if occ < 0:
                    first = by_arrival(s)
                    occ = int(first[0]) if first.size else -1
                    self.charge[s] = 0
                occupant[s] = occ
                self._charge(s, occ, anyone[s])
            return
        for s in range(len(stations)):
            if occupant[s] >= 0 and since[s, occupant[s]] < 0:
                occupant[s] = -1
        held = set(occupant[occupant >= 0].tolist())
        for s in range(len(stations)):
            if occupant[s] >= 0:
                continue
            occ = -1
            for r in by_arrival(s):
                if int(r) in held:
                    continue
                free = np.flatnonzero(inr[:, r] & (occupant < 0))
                if free[np.argmin(d2[free, r])] == s:  # argmin: the lowest index of ties
                    occ = int(r)
                    break
            occupant[s] = occ
            if occ >= 0:
                held.add(occ)
            self.charge[s] = 0
        for s in range(len(stations)):
            self._charge(s, occupant[s], anyone[s])


def _against_reference(b: ArenaBatch, ticks: int, seed: int, forward: float = 0.6) -> dict:
    """Step arena 0 of ``b`` with random, mostly forward motor commands; after every
    tick its scores, supplies, occupants, counters and arrival ticks are the
    reference's. Returns what happened, to show the run exercised the rules."""
    ref = DenseStations(b.config)
    rng = np.random.default_rng(seed)
    seen = {"points": 0, "occupied": 0, "most_in_range": 0, "handovers": 0}
    for _ in range(ticks):
        stations = b.array("stations")[0]  # where they stand during this tick
        t = b.tick
        act = np.clip(rng.normal(forward, 0.6, (b.n_arenas, b.n_robots, 2)), -1, 1)
        b.step_actions(act)
        before = ref.occupant.copy()
        ref.tick(b.array("pose")[0], stations, t)
        assert np.array_equal(b.array("score")[0], ref.score), t
        assert np.array_equal(b.array("supply")[0], ref.supply), t
        assert np.array_equal(b.array("occupant")[0], ref.occupant), t
        assert np.array_equal(b.array("charge")[0], ref.charge), t
        assert np.array_equal(b.array("recharge")[0], ref.recharge), t
        dense = ranges.to_dense(b.array("in_range"), b.array("since"), b.n_stations)
        assert np.array_equal(dense[0], ref.since), t
        seen["occupied"] += int((ref.occupant >= 0).sum())
        seen["most_in_range"] = max(seen["most_in_range"], int((ref.since >= 0).sum(0).max()))
        seen["handovers"] += int(((before >= 0) & (ref.occupant >= 0)
                                  & (before != ref.occupant)).sum())
    seen["points"] = int(ref.score.sum())
    return seen


@pytest.mark.parametrize("single_station", [True, False])
@pytest.mark.parametrize("recharge_rule", RECHARGE_RULES)
def test_paper_arena_with_relocations_is_the_dense_rules(single_station, recharge_rule):
    """The paper's arena (the full rules), pairs of stations swapping places while
    robots charge at them; short charging so that points, hand-overs and
    recharges happen."""
    c = ArenaConfig(single_station=single_station, recharge_rule=recharge_rule,
                    charge_ticks=3, recharge_ticks=7, n_robots=8)
    at = ArenaBatch(c, [4]).array("stations")[0]
    swaps = [Relocate(tick=t, station=s, x=float(at[o, 0]), y=float(at[o, 1]))
             for t, pair in ((150, (0, 1)), (400, (2, 3)), (650, (4, 5)), (900, (6, 7)))
             for s, o in (pair, pair[::-1])]
    b = ArenaBatch(c, [4], swaps)
    seen = _against_reference(b, 1200, seed=1)
    assert seen["points"] > 5 and seen["occupied"] > 100 and b.n_slots == 2


def test_crowded_stations_fill_many_slots_as_the_dense_rules():
    """Stations so close for their range that a robot is within range of several:
    slots taken and emptied in the middle of a table."""
    c = ArenaConfig(boxes=(), n_stations=60, n_robots=8, station_radius=0.02,
                    station_min_spacing=0.1, charge_range_extra=0.1, charge_ticks=2,
                    recharge_ticks=3, single_station=True, start_outside_charge_range=False)
    b = ArenaBatch(c, [2])
    assert b.n_slots == ranges.charge_slots(0.15, 0.1) == 16
    seen = _against_reference(b, 1500, seed=3)
    assert seen["most_in_range"] >= 3 and seen["points"] > 0


@settings(max_examples=12)
@given(station_radius=st.floats(0.01, 0.08), spacing=st.floats(0.0, 0.3),
       extra=st.floats(0.0, 0.15), n_stations=st.integers(1, 30), n_robots=st.integers(1, 8),
       single=st.booleans(), seed=st.integers(0, 1000))
def test_any_geometry_keeps_every_arrival_as_the_dense_rules(station_radius, spacing, extra,
                                                               n_stations, n_robots, single,
                                                               seed):
    """Configs of any spacing and range: the bound holds (no arrival is lost, which
    would stop the batch) and the tables are the dense rules'."""
    from swarmevo.arena.layout import LayoutError

    c = ArenaConfig(boxes=(), n_stations=n_stations, n_robots=n_robots,
                    station_radius=station_radius, station_min_spacing=spacing,
                    charge_range_extra=extra, station_clearance=0.02, charge_ticks=2,
                    recharge_ticks=3, single_station=single, placement_attempts=2000,
                    start_outside_charge_range=False)
    try:
        b = ArenaBatch(c, [seed])
    except LayoutError:
        reject()  # too many stations for their spacing: no arena
    _against_reference(b, 200, seed=seed, forward=0.3)


@pytest.mark.slow
@pytest.mark.parametrize("single_station", [True, False])
def test_large_arena_on_the_grid_is_the_dense_rules(single_station):
    c = ArenaConfig(scale_to_robots=1024, single_station=single_station, charge_ticks=3,
                    recharge_ticks=7)
    b = ArenaBatch(c, [7])
    assert b._grid and b.n_slots == 2
    seen = _against_reference(b, 120, seed=2)
    assert seen["points"] > 20 and seen["occupied"] > 500


# ------------------------------------------------------------ snapshots


def _cfg(**kw):
    return ArenaConfig(boxes=(), n_stations=3, n_robots=1, actuator_noise=0.0, **kw)


def test_stations_put_closer_by_hand_get_the_slots_their_layout_needs():
    c = _cfg()
    d = ArenaBatch(c, [1]).state_dict()
    d["state"]["pose"][0] = [[1.0, 1.0, 0.0]]
    # 0.085-0.095 m from the robot, 0.15-0.16 m apart (the spacing is 0.2 m)
    at = [(0.09, 0.0), (0.085, 2 * math.pi / 3), (0.095, 4 * math.pi / 3)]
    d["state"]["stations"][0] = [[1.0 + r * math.cos(a), 1.0 + r * math.sin(a)] for r, a in at]
    b = ArenaBatch.from_state_dict(d)
    assert ranges.slots(c) == 2 and b.n_slots == 3
    b.step_actions(np.zeros((1, 1, 2)))
    assert b.array("in_range")[0, 0].tolist() == [0, 1, 2]
    assert b.array("occupant")[0].tolist() == [-1, 0, -1]  # the nearest, 0.05 m: the lowest


def test_a_station_moved_closer_than_the_slots_allow_stops_the_batch():
    """A snapshot with a relocation event past the spacing (written by hand): the
    arrival that has no slot stops the batch with one clear error, never dropped."""
    from swarmevo.arena.schedule import RELOCATE

    c = _cfg()
    d = ArenaBatch(c, [1]).state_dict()
    d["state"]["pose"][0] = [[1.0, 1.0, 0.0]]
    # two within range, 0.201 m apart: the spacing kept
    d["state"]["stations"][0] = [[1.1, 1.0], [0.899, 1.0], [1.5, 1.5]]
    # at tick 3 station 2 moves within range too, 0.13 m from the others
    d["events"] = {"ev_start": np.array([0, 1]), "ev_tick": np.array([3]),
                   "ev_station": np.array([2]), "ev_mode": np.array([RELOCATE]),
                   "ev_x": np.array([1.0]), "ev_y": np.array([1.09])}
    b = ArenaBatch.from_state_dict(d)
    assert b.n_slots == 2
    b.step_actions(np.zeros((1, 1, 2)))
    b.step_actions(np.zeros((1, 1, 2)))
    b.step_actions(np.zeros((1, 1, 2)))
    assert b.array("in_range")[0, 0].tolist() == [0, 1]
    with pytest.raises(RuntimeError, match="more stations than its 2 slots hold") as err:
        b.step_actions(np.zeros((1, 1, 2)))
    assert "\n" not in str(err.value)


def _as_version_2(d: dict) -> dict:
    """A snapshot of this state in version 2's layout: an arrival tick per station
    and robot."""
    state = dict(d["state"])
    state["since"] = ranges.to_dense(state.pop("in_range"), state["since"],
                                     state["supply"].shape[1])
    return {**d, "version": 2, "state": state}


@pytest.mark.parametrize("grid", [False, True])
def test_a_version_2_snapshot_continues_bit_identically(monkeypatch, grid):
    import json

    from swarmevo.genome import Genome

    monkeypatch.setattr(batch_module, "GRID_MIN_OBJECTS", 0 if grid else 10**9)
    c = ArenaConfig(n_robots=8, charge_ticks=5, recharge_ticks=9)
    b = ArenaBatch(c, [5, 6])
    rng = np.random.default_rng(0)
    b.set_genomes([[Genome.random(rng, "H", hidden=3) for _ in range(8)] for _ in range(2)])
    while not (b.array("in_range") >= 0).any():  # a snapshot with robots in range
        b.run(50)
        assert b.tick < 20_000
    old = _as_version_2(b.state_dict())
    assert old["state"]["since"].shape == (2, c.n_stations, 8)
    b.run(800)
    for snap in (old, json.loads(json.dumps(old, default=lambda x: x.tolist()))):
        again = ArenaBatch.from_state_dict(snap)
        again.run(800)
        for k, v in b.state_dict()["state"].items():
            assert np.array_equal(again.array(k), v), k
    bad = _as_version_2(b.state_dict())
    bad["state"]["since"] = bad["state"]["since"][:, :-1]
    with pytest.raises(ValueError, match="version 2 snapshot's since must have shape"):
        ArenaBatch.from_state_dict(bad)


def test_a_snapshots_slot_tables_are_checked_and_repacked():
    c = _cfg()
    b = ArenaBatch(c, [1])
    d = b.state_dict()
    d["state"]["in_range"][0, 0] = [2, 0]
    d["state"]["since"][0, 0] = [5, 4]
    d["tick"] = 10
    again = ArenaBatch.from_state_dict(d)
    assert again.array("in_range")[0, 0].tolist() == [0, 2]
    assert again.array("since")[0, 0].tolist() == [4, 5]
    for stations, match in (([7, -1], "beyond the 3 stations"), ([1, 1], "twice")):
        d["state"]["in_range"][0, 0] = stations
        with pytest.raises(ValueError, match=match):
            ArenaBatch.from_state_dict(d)
