"""Power-station rules, compiled (SPEC 4 "Power stations").

Per station the state is: ``supply`` (int, starts at ``max_supply``),
``occupant`` (robot index or -1), ``since[s, r]`` (the tick robot r came within
range of station s, -1 while out of range), ``charge_count`` (ticks of the
current occupant's continuous charging with supply > 0) and ``recharge_count``
(ticks with nobody in range). All functions work on the arrays of one arena and
allocate nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Station colours for the kernel and the scene: black, red, blue.
BLACK, RED, BLUE = 0, 1, 2


@njit(cache=True)
def update_stations(
    pose, stations, charge_range, supply, occupant, since, charge_count,
    recharge_count, score, t, max_supply, charge_ticks, recharge_ticks,
):
    """Apply one tick of the station rules after motion; return points dispensed.

    Order within a station (SPEC 4): who is in range (arrival ticks), who
    occupies (the occupant keeps the station until it leaves range; a free
    station goes to the in-range robot that arrived earliest, ties to the lowest
    index), charging (1 point and 1 supply per ``charge_ticks`` continuous
    ticks while supply > 0), recharging (1 supply per ``recharge_ticks`` ticks
    with nobody in range, up to ``max_supply``). A counter restarts whenever
    its condition breaks.
    """
    n_robots = pose.shape[0]
    cr2 = charge_range * charge_range
    dispensed = 0
    for s in range(stations.shape[0]):
        anyone = False
        for r in range(n_robots):
            dx = pose[r, 0] - stations[s, 0]
            dy = pose[r, 1] - stations[s, 1]
            if dx * dx + dy * dy <= cr2:
                anyone = True
                if since[s, r] < 0:
                    since[s, r] = t
            else:
                since[s, r] = -1
        occ = occupant[s]
        if occ >= 0 and since[s, occ] < 0:
            occ = -1  # the occupant left range
        if occ < 0:
            best = -1
            for r in range(n_robots):
                if since[s, r] >= 0 and (best < 0 or since[s, r] < since[s, best]):
                    best = r
            occ = best
            charge_count[s] = 0  # a new occupant (or none) starts from zero
        occupant[s] = occ
        if occ >= 0 and supply[s] > 0:
            charge_count[s] += 1
            if charge_count[s] >= charge_ticks:
                charge_count[s] = 0
                supply[s] -= 1
                score[occ] += 1
                dispensed += 1
        else:
            charge_count[s] = 0
        if not anyone and supply[s] < max_supply:
            recharge_count[s] += 1
            if recharge_count[s] >= recharge_ticks:
                recharge_count[s] = 0
                supply[s] += 1
        else:
            recharge_count[s] = 0
    return dispensed


@njit(cache=True)
def station_color_code(mode, phase, supply, t, blink_period, blink_black):
    """BLACK, RED or BLUE for a station at tick ``t`` (SPEC 4 "Appearance").

    Supply 0: black. ``red_shining`` (0): red. Blinking modes (1 red, 2 blue):
    black while ``(t + phase) % blink_period < blink_black``, else the colour.
    """
    if supply <= 0:
        return BLACK
    if mode == 0:
        return RED
    if (t + phase) % blink_period < blink_black:
        return BLACK
    return RED if mode == 1 else BLUE


@njit(cache=True)
def fill_station_colors(modes, phases, supply, t, blink_period, blink_black, palette, out):
    """Write every station's RGB colour at tick ``t`` into ``out[n_stations, 3]``.

    ``palette[3, 3]`` holds the RGB of BLACK, RED and BLUE.
    """
    for s in range(modes.shape[0]):
        c = station_color_code(modes[s], phases[s], supply[s], t, blink_period, blink_black)
        out[s, 0] = palette[c, 0]
        out[s, 1] = palette[c, 1]
        out[s, 2] = palette[c, 2]


def palette(config) -> np.ndarray:
    """The BLACK, RED, BLUE rows of ``fill_station_colors`` from an ArenaConfig."""
    return np.array([config.black, config.red, config.blue], dtype=np.float64)
