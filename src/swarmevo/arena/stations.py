"""Power-station rules, compiled (docs/spec.md §4.4).

Per station the state is: ``supply`` (int, starts at ``max_supply``),
``occupant`` (robot index or -1), ``charge_count`` (ticks of the current
occupant's continuous charging with supply > 0) and ``recharge_count`` (ticks
with nobody in range). Per robot, the stations it is within range of and the
tick it came within range of each: its slot table ``in_range[r, k]``,
``since[r, k]`` (:mod:`swarmevo.arena.ranges`; a robot absent from a station's
slots is out of its range). All compiled functions work on the arrays of one
arena and allocate nothing.
"""

from __future__ import annotations

import numpy as np

from swarmevo._jit import U as _U
from swarmevo._jit import kernel
from swarmevo.arena.grid import gather
from swarmevo.arena.ranges import from_dense, to_dense

# Station colours for the kernel and the scene: black, red, blue.
BLACK, RED, BLUE = 0, 1, 2


#: ``recharge_rule`` codes (docs/spec.md §4.4): the paper's rule, and the alternative.
RECHARGE_NOBODY_IN_RANGE, RECHARGE_NOBODY_CHARGING = 0, 1
RECHARGE_RULES = ("nobody_in_range", "nobody_charging")


@kernel(inline="always")
def arrival(in_range, since, r, s):
    """The tick robot r came within range of station s, or -1 (out of range)."""
    for k in range(in_range.shape[1]):
        v = in_range[_U(r), _U(k)]
        if v == s:
            return since[_U(r), _U(k)]
        if v < 0 or v > s:
            break
    return -1


@kernel(inline="always")
def _enter(in_range, since, r, s, t, lost):
    """Robot r is within range of station s: it keeps its arrival tick, or arrives
    at t in the slot that keeps its stations ascending. A full table drops nothing
    unnoticed: ``lost[0]`` counts the arrival."""
    n = in_range.shape[1]
    k = 0
    while k < n and in_range[_U(r), _U(k)] >= 0 and in_range[_U(r), _U(k)] < s:
        k += 1
    if k < n and in_range[_U(r), _U(k)] == s:
        return
    if in_range[_U(r), _U(n - 1)] >= 0:
        lost[0] += 1
        return
    for j in range(n - 1, k, -1):
        in_range[_U(r), _U(j)] = in_range[_U(r), _U(j - 1)]
        since[_U(r), _U(j)] = since[_U(r), _U(j - 1)]
    in_range[_U(r), _U(k)] = s
    since[_U(r), _U(k)] = t


@kernel(inline="always")
def _leave(in_range, since, r, s):
    """Robot r is out of range of station s: its slot (if any) is emptied, the
    later ones move up."""
    n = in_range.shape[1]
    k = 0
    while k < n and in_range[_U(r), _U(k)] >= 0 and in_range[_U(r), _U(k)] < s:
        k += 1
    if k >= n or in_range[_U(r), _U(k)] != s:
        return
    while k + 1 < n and in_range[_U(r), _U(k + 1)] >= 0:
        in_range[_U(r), _U(k)] = in_range[_U(r), _U(k + 1)]
        since[_U(r), _U(k)] = since[_U(r), _U(k + 1)]
        k += 1
    in_range[_U(r), _U(k)] = -1
    since[_U(r), _U(k)] = -1


@kernel(inline="always")
def _arrivals(pose, stations, cr2, in_range, since, t, anyone, lost):
    """Update every robot's slot table from where the robots stand now, robot by
    robot: first the slots of stations now out of range are emptied (the later ones
    move up), then the stations, ascending, are merged with what is left, a station
    in range that has no slot arriving at t. Each pair of a robot and a station is
    tested once, as the station by station loop tests it; ``anyone[s]``: a robot is
    within range of station s."""
    n_st = stations.shape[0]
    n = in_range.shape[1]
    for s in range(n_st):
        anyone[_U(s)] = False
    for r in range(pose.shape[0]):
        x = pose[_U(r), 0]
        y = pose[_U(r), 1]
        w = 0
        for k in range(n):
            s = in_range[_U(r), _U(k)]
            if s < 0:
                break
            dx = x - stations[_U(s), 0]
            dy = y - stations[_U(s), 1]
            if dx * dx + dy * dy <= cr2:
                in_range[_U(r), _U(w)] = s
                since[_U(r), _U(w)] = since[_U(r), _U(k)]
                w += 1
        for k in range(w, n):
            if in_range[_U(r), _U(k)] < 0:
                break
            in_range[_U(r), _U(k)] = -1
            since[_U(r), _U(k)] = -1
        k = 0  # the next kept slot
        for s in range(n_st):
            if k < w and in_range[_U(r), _U(k)] == s:
                anyone[_U(s)] = True
                k += 1
                continue
            dx = x - stations[_U(s), 0]
            dy = y - stations[_U(s), 1]
            if dx * dx + dy * dy > cr2:
                continue
            anyone[_U(s)] = True
            if w == n:
                lost[0] += 1
                continue
            for j in range(w, k, -1):
                in_range[_U(r), _U(j)] = in_range[_U(r), _U(j - 1)]
                since[_U(r), _U(j)] = since[_U(r), _U(j - 1)]
            in_range[_U(r), _U(k)] = s
            since[_U(r), _U(k)] = t
            k += 1
            w += 1


@kernel(inline="always")
def _charge(s, occ, anyone, supply, charge_count, recharge_count, score, max_supply,
            charge_ticks, recharge_ticks, recharge_rule):
    """Charging by the occupant ``occ`` and recharging of station s; points dispensed."""
    dispensed = 0
    charging = occ >= 0 and supply[_U(s)] > 0
    if charging:
        charge_count[_U(s)] += 1
        if charge_count[_U(s)] >= charge_ticks:
            charge_count[_U(s)] = 0
            supply[_U(s)] -= 1
            score[_U(occ)] += 1
            dispensed = 1
    else:
        charge_count[_U(s)] = 0
    busy = anyone if recharge_rule == RECHARGE_NOBODY_IN_RANGE else charging
    if not busy and supply[_U(s)] < max_supply:
        recharge_count[_U(s)] += 1
        if recharge_count[_U(s)] >= recharge_ticks:
            recharge_count[_U(s)] = 0
            supply[_U(s)] += 1
    else:
        recharge_count[_U(s)] = 0
    return dispensed


@kernel(inline="always")
def _occupies_any(occupant, r):
    for s in range(occupant.shape[0]):
        if occupant[_U(s)] == r:
            return True
    return False


@kernel(inline="always")
def _preferred(pose, stations, in_range, occupant, r):
    """The nearest free station that has robot r in range (ties: lowest index), or -1:
    robot r's slots hold exactly those stations, ascending."""
    best, best_d2 = -1, 0.0
    for k in range(in_range.shape[1]):
        s = in_range[_U(r), _U(k)]
        if s < 0:
            break
        if occupant[_U(s)] < 0:
            dx = pose[_U(r), 0] - stations[_U(s), 0]
            dy = pose[_U(r), 1] - stations[_U(s), 1]
            d2 = dx * dx + dy * dy
            if best < 0 or d2 < best_d2:
                best, best_d2 = s, d2
    return best


@kernel()
def apply_station_rules(
    pose, stations, charge_range, supply, occupant, in_range, since, charge_count,
    recharge_count, score, t, max_supply, charge_ticks, recharge_ticks, single_station,
    recharge_rule, anyone, lost,
):
    """Apply one tick of the station rules after motion; return points dispensed.

    Order within a station (docs/spec.md §4.4): who is in range (arrival ticks),
    who occupies (the occupant keeps the station until it leaves range; a free
    station goes to the in-range robot that arrived earliest, ties to the lowest
    index), charging (1 point and 1 supply per ``charge_ticks`` continuous
    ticks while supply > 0), recharging (1 supply per ``recharge_ticks`` ticks
    with nobody in range, or with ``recharge_rule`` 1 with nobody charging, up
    to ``max_supply``). A counter restarts whenever its condition breaks.

    ``single_station``: a robot occupies at most one station. Then every
    station first updates its ranges and releases an occupant that left; a
    free station goes to the earliest arrival among the in-range robots that
    occupy no station and for which it is the nearest free station in range
    (a robot that loses its nearest one to an earlier arrival tries again the
    next tick). Without it (the v1 rule) a robot can occupy several stations.

    The arrival ticks are the robots' slot tables ``in_range``, ``since``
    ``[n_robots, K]`` (:mod:`swarmevo.arena.ranges`); ``anyone[n_stations]``
    (bool) is work; ``lost[0]`` counts arrivals a full table had no slot for.
    """
    cr2 = charge_range * charge_range
    dispensed = 0
    if not single_station:
        _arrivals(pose, stations, cr2, in_range, since, t, anyone, lost)
        for s in range(stations.shape[0]):
            here = anyone[_U(s)]
            occ = occupant[_U(s)]
            if occ >= 0 and arrival(in_range, since, occ, s) < 0:
                occ = -1  # the occupant left range
            if occ < 0:
                occ = _earliest(in_range, since, s, occupant, pose, stations, False) \
                    if here else -1
                charge_count[_U(s)] = 0  # a new occupant (or none) starts from zero
            occupant[_U(s)] = occ
            dispensed += _charge(s, occ, here, supply, charge_count, recharge_count, score,
                                 max_supply, charge_ticks, recharge_ticks, recharge_rule)
        return dispensed
    _arrivals(pose, stations, cr2, in_range, since, t, anyone, lost)
    for s in range(stations.shape[0]):
        occ = occupant[_U(s)]
        if occ >= 0 and arrival(in_range, since, occ, s) < 0:
            occupant[_U(s)] = -1
    for s in range(stations.shape[0]):
        if occupant[_U(s)] < 0:
            occupant[_U(s)] = _earliest(in_range, since, s, occupant, pose, stations, True) \
                if anyone[_U(s)] else -1
            charge_count[_U(s)] = 0
    for s in range(stations.shape[0]):
        dispensed += _charge(s, occupant[_U(s)], anyone[_U(s)], supply, charge_count,
                             recharge_count, score, max_supply, charge_ticks, recharge_ticks,
                             recharge_rule)
    return dispensed


@kernel(inline="always")
def _earliest(in_range, since, s, occupant, pose, stations, single_station):
    """The in-range robot that arrived first at station s (ties: lowest index), or -1;
    with ``single_station`` only robots free to take s (see apply_station_rules)."""
    best, best_t = -1, 0
    for r in range(pose.shape[0]):
        tr = arrival(in_range, since, r, s)
        if tr < 0 or (best >= 0 and tr >= best_t):
            continue
        if single_station and (_occupies_any(occupant, r)
                               or _preferred(pose, stations, in_range, occupant, r) != s):
            continue
        best, best_t = r, tr
    return best


def update_stations(
    pose, stations, charge_range, supply, occupant, since, charge_count, recharge_count,
    score, t, max_supply, charge_ticks, recharge_ticks, single_station=False,
    recharge_rule=RECHARGE_NOBODY_IN_RANGE,
):
    """:func:`apply_station_rules` on arrival ticks ``since[n_stations, n_robots]``
    (-1 while out of range), updated in place: the layout of one arrival tick per
    station and robot, for a few stations and robots (tests, small studies). Not
    compiled: it converts to the slot tables and back on every call."""
    n_st = since.shape[0]
    in_range, arrived = from_dense(since[None], since[None] >= 0, max(1, n_st))
    lost = np.zeros(1, np.int64)
    dispensed = apply_station_rules(
        pose, stations, charge_range, supply, occupant, in_range[0], arrived[0], charge_count,
        recharge_count, score, t, max_supply, charge_ticks, recharge_ticks,
        bool(single_station), recharge_rule, np.zeros(n_st, np.bool_), lost)
    since[...] = to_dense(in_range, arrived, n_st)[0]
    return dispensed


@kernel(inline="always")
def station_color_code(mode, phase, supply, t, blink_period, blink_black):
    """BLACK, RED or BLUE for a station at tick ``t`` (docs/spec.md §4.5).

    Supply 0: black. ``red_shining`` (0): red. Blinking modes (1 red, 2 blue):
    black while ``(t + phase) % blink_period < blink_black``, else the colour.
    """
    if supply <= 0:
        return BLACK
    if mode == 0:
        return RED
    return _blink_color(mode, (t + phase) % blink_period, supply, blink_black)


@kernel(inline="always")
def _blink_color(mode, tp, supply, blink_black):
    """:func:`station_color_code` with ``tp = (t + phase) % blink_period`` given."""
    if supply <= 0:
        return BLACK
    if mode == 0:
        return RED
    if tp < blink_black:
        return BLACK
    return RED if mode == 1 else BLUE


@kernel()
def fill_station_colors(modes, phases, supply, t, blink_period, blink_black, palette, out):
    """Write every station's RGB colour at tick ``t`` into ``out[n_stations, 3]``.

    ``palette[3, 3]`` holds the RGB of BLACK, RED and BLUE.
    """
    # (t + phase) % blink_period from t's remainder, taken once: an integer division
    # per station per tick was a tenth of the sensing. The same value for a phase in
    # [0, blink_period) (as drawn); any other phase takes the general path.
    t_mod = t % blink_period if blink_period > 0 else 0
    for s in range(modes.shape[0]):
        us = _U(s)
        phase = phases[us]
        if 0 <= phase < blink_period:
            v = t_mod + phase
            if v >= blink_period:
                v -= blink_period
            c = _blink_color(modes[us], v, supply[us], blink_black)
        else:
            c = station_color_code(modes[us], phase, supply[us], t, blink_period, blink_black)
        out[_U(s), 0] = palette[_U(c), 0]
        out[_U(s), 1] = palette[_U(c), 1]
        out[_U(s), 2] = palette[_U(c), 2]


def palette(config) -> np.ndarray:
    """The BLACK, RED, BLUE rows of ``fill_station_colors`` from an ArenaConfig."""
    return np.array([config.black, config.red, config.blue], dtype=np.float64)


# ------------------------------------------------------------------ with a grid
# In a large arena a station's rules look only at the robots the grid puts near
# it. A robot not gathered is out of range now and was at the last update (the
# grid holds the robots where they stood then; ``moved`` widens the query by what
# they moved since), so it has no slot for the station and gets none: the full
# rules would change nothing for it. Robots and stations are visited in
# ascending order, as the full rules visit them: the same bits.


@kernel(inline="always")
def _in_range_near(pose, stations, s, cr2, in_range, since, t, near, m, n_st, lost):
    anyone = False
    for k in range(m):
        row = near[_U(k)]
        if row < n_st:
            continue
        r = row - n_st
        dx = pose[_U(r), 0] - stations[_U(s), 0]
        dy = pose[_U(r), 1] - stations[_U(s), 1]
        if dx * dx + dy * dy <= cr2:
            anyone = True
            _enter(in_range, since, r, s, t, lost)
        else:
            _leave(in_range, since, r, s)
    return anyone


@kernel(inline="always")
def _earliest_near(in_range, since, s, occupant, pose, stations, single_station, near, m,
                   n_st, held):
    best, best_t = -1, 0
    for k in range(m):
        row = near[_U(k)]
        if row < n_st:
            continue
        r = row - n_st
        tr = arrival(in_range, since, r, s)
        if tr < 0 or (best >= 0 and tr >= best_t):
            continue
        if single_station and (held[_U(r)] > 0
                               or _preferred(pose, stations, in_range, occupant, r) != s):
            continue
        best, best_t = r, tr
    return best


@kernel()
def update_stations_grid(
    pose, stations, charge_range, supply, occupant, in_range, since, charge_count,
    recharge_count, score, t, max_supply, charge_ticks, recharge_ticks, single_station,
    recharge_rule, anyone, lost, h, nx, ny, cell_start, cell_item, moved, near, held,
):
    """:func:`apply_station_rules` from a grid of the disc list (stations, then
    robots) built where the robots stood at the last update (see above); ``moved``:
    how far any robot has moved since; ``near``: int64 work, at least the discs;
    ``held[n_robots]``: int64 work."""
    cr2 = charge_range * charge_range
    n_st = stations.shape[0]
    n_near = near.shape[0]
    d = charge_range + moved
    dispensed = 0
    if not single_station:
        for s in range(n_st):
            m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start,
                       cell_item, near, n_near)
            here = _in_range_near(pose, stations, s, cr2, in_range, since, t, near, m, n_st,
                                  lost)
            occ = occupant[_U(s)]
            if occ >= 0 and arrival(in_range, since, occ, s) < 0:
                occ = -1
            if occ < 0:
                occ = -1
                if here:
                    occ = _earliest_near(in_range, since, s, occupant, pose, stations, False,
                                         near, m, n_st, held)
                charge_count[_U(s)] = 0
            occupant[_U(s)] = occ
            dispensed += _charge(s, occ, here, supply, charge_count, recharge_count, score,
                                 max_supply, charge_ticks, recharge_ticks, recharge_rule)
        return dispensed
    for r in range(pose.shape[0]):
        held[_U(r)] = 0
    for s in range(n_st):
        m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start, cell_item,
                   near, n_near)
        anyone[_U(s)] = _in_range_near(pose, stations, s, cr2, in_range, since, t, near, m,
                                       n_st, lost)
        occ = occupant[_U(s)]
        if occ >= 0 and arrival(in_range, since, occ, s) < 0:
            occupant[_U(s)] = -1
        elif occ >= 0:
            held[_U(occ)] += 1
    for s in range(n_st):
        if occupant[_U(s)] < 0:
            occ = -1
            if anyone[_U(s)]:  # with nobody in range nobody takes it
                m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start,
                           cell_item, near, n_near)
                occ = _earliest_near(in_range, since, s, occupant, pose, stations, True, near,
                                     m, n_st, held)
            occupant[_U(s)] = occ
            if occ >= 0:
                held[_U(occ)] += 1
            charge_count[_U(s)] = 0
    for s in range(n_st):
        dispensed += _charge(s, occupant[_U(s)], anyone[_U(s)], supply, charge_count,
                             recharge_count, score, max_supply, charge_ticks, recharge_ticks,
                             recharge_rule)
    return dispensed
