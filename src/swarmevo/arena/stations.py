"""Power-station rules, compiled (docs/spec.md §4.4).

Per station the state is: ``supply`` (int, starts at ``max_supply``),
``occupant`` (robot index or -1), ``since[s, r]`` (the tick robot r came within
range of station s, -1 while out of range), ``charge_count`` (ticks of the
current occupant's continuous charging with supply > 0) and ``recharge_count``
(ticks with nobody in range). All functions work on the arrays of one arena and
allocate nothing.
"""

from __future__ import annotations

import numpy as np

from swarmevo._jit import U as _U
from swarmevo._jit import kernel
from swarmevo.arena.grid import gather

# Station colours for the kernel and the scene: black, red, blue.
BLACK, RED, BLUE = 0, 1, 2


#: ``recharge_rule`` codes (docs/spec.md §4.4): the paper's rule, and the alternative.
RECHARGE_NOBODY_IN_RANGE, RECHARGE_NOBODY_CHARGING = 0, 1
RECHARGE_RULES = ("nobody_in_range", "nobody_charging")


@kernel(inline="always")
def _in_range(pose, stations, s, cr2, since, t):
    """Update the arrival ticks of station s; True when any robot is in range."""
    anyone = False
    for r in range(pose.shape[0]):
        dx = pose[_U(r), 0] - stations[_U(s), 0]
        dy = pose[_U(r), 1] - stations[_U(s), 1]
        if dx * dx + dy * dy <= cr2:
            anyone = True
            if since[_U(s), _U(r)] < 0:
                since[_U(s), _U(r)] = t
        else:
            since[_U(s), _U(r)] = -1
    return anyone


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
def _preferred(pose, stations, since, occupant, r):
    """The nearest free station that has robot r in range (ties: lowest index), or -1."""
    best, best_d2 = -1, 0.0
    for s in range(stations.shape[0]):
        if since[_U(s), _U(r)] >= 0 and occupant[_U(s)] < 0:
            dx = pose[_U(r), 0] - stations[_U(s), 0]
            dy = pose[_U(r), 1] - stations[_U(s), 1]
            d2 = dx * dx + dy * dy
            if best < 0 or d2 < best_d2:
                best, best_d2 = s, d2
    return best


@kernel()
def update_stations(
    pose, stations, charge_range, supply, occupant, since, charge_count,
    recharge_count, score, t, max_supply, charge_ticks, recharge_ticks,
    single_station=False, recharge_rule=RECHARGE_NOBODY_IN_RANGE,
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
    """
    cr2 = charge_range * charge_range
    dispensed = 0
    if not single_station:
        for s in range(stations.shape[0]):
            anyone = _in_range(pose, stations, s, cr2, since, t)
            occ = occupant[_U(s)]
            if occ >= 0 and since[_U(s), _U(occ)] < 0:
                occ = -1  # the occupant left range
            if occ < 0:
                occ = _earliest(since, s, occupant, pose, stations, False)
                charge_count[_U(s)] = 0  # a new occupant (or none) starts from zero
            occupant[_U(s)] = occ
            dispensed += _charge(s, occ, anyone, supply, charge_count, recharge_count, score,
                                 max_supply, charge_ticks, recharge_ticks, recharge_rule)
        return dispensed
    for s in range(stations.shape[0]):
        _in_range(pose, stations, s, cr2, since, t)
        occ = occupant[_U(s)]
        if occ >= 0 and since[_U(s), _U(occ)] < 0:
            occupant[_U(s)] = -1
    for s in range(stations.shape[0]):
        if occupant[_U(s)] < 0:
            occupant[_U(s)] = _earliest(since, s, occupant, pose, stations, True)
            charge_count[_U(s)] = 0
    for s in range(stations.shape[0]):
        anyone = False
        for r in range(pose.shape[0]):
            anyone |= since[_U(s), _U(r)] >= 0
        dispensed += _charge(s, occupant[_U(s)], anyone, supply, charge_count, recharge_count,
                             score, max_supply, charge_ticks, recharge_ticks, recharge_rule)
    return dispensed


@kernel(inline="always")
def _earliest(since, s, occupant, pose, stations, single_station):
    """The in-range robot that arrived first at station s (ties: lowest index), or -1;
    with ``single_station`` only robots free to take s (see update_stations)."""
    best = -1
    for r in range(since.shape[1]):
        if since[_U(s), _U(r)] < 0 or (best >= 0 and since[_U(s), _U(r)] >= since[_U(s), _U(best)]):
            continue
        if single_station and (_occupies_any(occupant, r)
                               or _preferred(pose, stations, since, occupant, r) != s):
            continue
        best = r
    return best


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
# they moved since), so its arrival tick is -1 and stays -1: the full rules would
# change nothing for it. Robots and stations are visited in ascending order, as
# the full rules visit them: the same bits.


@kernel(inline="always")
def _in_range_near(pose, stations, s, cr2, since, t, near, m, n_st):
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
            if since[_U(s), _U(r)] < 0:
                since[_U(s), _U(r)] = t
        else:
            since[_U(s), _U(r)] = -1
    return anyone


@kernel(inline="always")
def _preferred_near(pose, stations, since, occupant, r, cr, h, nx, ny, cell_start, cell_item,
                    near2):
    """:func:`_preferred` over the stations within charging range of robot r."""
    m = gather(pose[_U(r), 0], pose[_U(r), 1], cr, h, nx, ny, cell_start, cell_item, near2,
               near2.shape[0])
    best, best_d2 = -1, 0.0
    n_st = stations.shape[0]
    for k in range(m):
        s = near2[_U(k)]
        if s >= n_st:
            break  # robots follow the stations
        if since[_U(s), _U(r)] >= 0 and occupant[_U(s)] < 0:
            dx = pose[_U(r), 0] - stations[_U(s), 0]
            dy = pose[_U(r), 1] - stations[_U(s), 1]
            d2 = dx * dx + dy * dy
            if best < 0 or d2 < best_d2:
                best, best_d2 = s, d2
    return best


@kernel(inline="always")
def _earliest_near(since, s, occupant, pose, stations, single_station, near, m, n_st, held, cr,
                   h, nx, ny, cell_start, cell_item, near2):
    best = -1
    for k in range(m):
        row = near[_U(k)]
        if row < n_st:
            continue
        r = row - n_st
        if since[_U(s), _U(r)] < 0 or (best >= 0 and since[_U(s), _U(r)] >= since[_U(s), _U(best)]):
            continue
        if single_station and (held[_U(r)] > 0 or _preferred_near(
                pose, stations, since, occupant, r, cr, h, nx, ny, cell_start, cell_item,
                near2) != s):
            continue
        best = r
    return best


@kernel()
def update_stations_grid(
    pose, stations, charge_range, supply, occupant, since, charge_count, recharge_count, score,
    t, max_supply, charge_ticks, recharge_ticks, single_station, recharge_rule, h, nx, ny,
    cell_start, cell_item, moved, near, held,
):
    """:func:`update_stations` from a grid of the disc list (stations, then robots)
    built where the robots stood at the last update (see above); ``moved``: how far
    any robot has moved since; ``near``: int64 work, at least twice the discs;
    ``held[n_robots]``: int64 work."""
    cr2 = charge_range * charge_range
    n_st = stations.shape[0]
    half = near.shape[0] // 2
    near1 = near[:half]
    near2 = near[half:]
    d = charge_range + moved
    dispensed = 0
    if not single_station:
        for s in range(n_st):
            m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start,
                       cell_item, near1, half)
            anyone = _in_range_near(pose, stations, s, cr2, since, t, near1, m, n_st)
            occ = occupant[_U(s)]
            if occ >= 0 and since[_U(s), _U(occ)] < 0:
                occ = -1
            if occ < 0:
                occ = _earliest_near(since, s, occupant, pose, stations, False, near1, m, n_st,
                                     held, charge_range, h, nx, ny, cell_start, cell_item, near2)
                charge_count[_U(s)] = 0
            occupant[_U(s)] = occ
            dispensed += _charge(s, occ, anyone, supply, charge_count, recharge_count, score,
                                 max_supply, charge_ticks, recharge_ticks, recharge_rule)
        return dispensed
    for r in range(pose.shape[0]):
        held[_U(r)] = 0
    for s in range(n_st):
        m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start, cell_item,
                   near1, half)
        _in_range_near(pose, stations, s, cr2, since, t, near1, m, n_st)
        occ = occupant[_U(s)]
        if occ >= 0 and since[_U(s), _U(occ)] < 0:
            occupant[_U(s)] = -1
        elif occ >= 0:
            held[_U(occ)] += 1
    for s in range(n_st):
        if occupant[_U(s)] < 0:
            m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start,
                       cell_item, near1, half)
            occ = _earliest_near(since, s, occupant, pose, stations, True, near1, m, n_st, held,
                                 charge_range, h, nx, ny, cell_start, cell_item, near2)
            occupant[_U(s)] = occ
            if occ >= 0:
                held[_U(occ)] += 1
            charge_count[_U(s)] = 0
    for s in range(n_st):
        m = gather(stations[_U(s), 0], stations[_U(s), 1], d, h, nx, ny, cell_start, cell_item,
                   near1, half)
        anyone = False
        for k in range(m):
            row = near1[_U(k)]
            if row >= n_st:
                anyone |= since[_U(s), _U(row - n_st)] >= 0
        dispensed += _charge(s, occupant[_U(s)], anyone, supply, charge_count, recharge_count,
                             score, max_supply, charge_ticks, recharge_ticks, recharge_rule)
    return dispensed
