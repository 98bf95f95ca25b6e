"""The whole arena tick, compiled, many ticks per call, prange over arenas (docs/spec.md §4).

Tick order (docs/spec.md §4.8): 1 sensors from the current state and the
station colours at tick t; 2 networks (5 updates) -> motor commands; 3 motion
(with actuator noise) and collision resolution; 4 stations; 5 migration
encounters (and, for broadcasting algorithms, the contacts of every pair in
range); 6 t += 1 and the schedule events of the new tick. So the station
modes in the state always are the modes *during* the current tick, including
right after construction.

Every arena is independent and runs its whole block of ticks inside one
``prange`` iteration: no synchronisation per tick, and an arena computes the
same bits alone or in a batch. Nothing is allocated per tick; the caller
(:class:`swarmevo.arena.batch.ArenaBatch`) owns every array.

The kernel receives six named tuples (Numba compiles their fields as plain
arguments), leading axis of every state array = arena ``a``; R robots, S
stations:

- :class:`Params`: the scalar settings of :class:`~swarmevo.arena.config.ArenaConfig`
  the tick needs (the same for every arena);
- :class:`Geometry`: walls, boxes and colours, shared by all arenas;
- :class:`State`: everything that changes (poses, station centres (moved by
  relocation events), supplies, scores, the schedule pointer, the noise keys);
- :class:`Events`: each arena's schedule events, sorted by tick, concatenated;
- :class:`Nets`: the packed networks (robot r of arena a drives network a*R + r);
- :class:`Buffers`: work arrays and the encounter records.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import prange

from swarmevo._jit import kernel
from swarmevo.arena.grid import build_disc_grid, gather
from swarmevo.arena.noise import add_sensor_noise
from swarmevo.arena.physics import move_robots, move_robots_grid
from swarmevo.arena.sensors import sensors, sensors_grid
from swarmevo.arena.stations import (
    apply_station_rules,
    fill_station_colors,
    update_stations_grid,
)
from swarmevo.network.packed import group_step

#: Scalar settings. Lengths in m, times in ticks (``dt`` in s), ``fov`` in rad;
#: ``net_scratch``: the network part of each arena's scratch row; ``net_group``: the
#: networks stepped together (a divisor of the robots per arena: the arena's
#: ``n_robots // net_group`` groups, network.packed.group_step);
#: ``single_station``: bool; ``recharge_rule``: a code of stations.RECHARGE_RULES;
#: ``contacts``: a code of physics.CONTACTS.
Params = namedtuple("Params", [
    "width", "height", "stripe", "robot_r", "station_r", "vmax", "axle", "dt",
    "charge_range", "fov", "prox_range", "mig_range", "act_noise", "sensor_noise",
    "substeps", "max_supply", "charge_ticks", "recharge_ticks", "blink_period",
    "blink_black", "grace", "net_scratch", "net_group", "single_station", "recharge_rule", "contacts",
    "grid", "grid_h", "grid_nx", "grid_ny", "r_max"])
#: ``wall_col[n_col, 3]``, ``boxes[n_b, 4]`` (x0, y0, x1, y1), ``box_col[n_b, 3]``,
#: ``palette[3, 3]`` (black, red, blue), ``prox_dirs[3, 2]``.
Geometry = namedtuple("Geometry", ["wall_col", "boxes", "box_col", "palette", "prox_dirs",
                                   "box_start", "box_item"])
#: ``stations[A, S, 2]``, ``pose[A, R, 3]`` (x, y, heading), ``discs[A, S+R, 3]``
#: (stations then robots, x, y, r: the vision's disc list), ``disc_col[A, S+R, 3]``,
#: ``supply``, ``occupant``, ``charge``, ``recharge``, ``mode``, ``phase`` ``[A, S]``,
#: ``in_range``, ``since`` ``[A, R, K]`` (each robot's slot table: the stations it
#: is within charging range of and its arrival ticks, swarmevo.arena.ranges),
#: ``score[A, R]``, ``dispensed[A]``, ``last_mig[A, R]``,
#: ``ev_ptr[A]``, ``noise_key[A]`` (uint64).
State = namedtuple("State", [
    "stations", "pose", "discs", "disc_col", "supply", "occupant", "in_range", "since", "charge",
    "recharge", "mode", "phase", "score", "dispensed", "last_mig", "ev_ptr", "noise_key"])
#: ``start[A + 1]`` (arena a's events are ``start[a]:start[a + 1]``), ``tick``,
#: ``station``, ``mode`` (a code of schedule.MODES, or schedule.RELOCATE: move the
#: station to ``x``, ``y``; float64, NaN for mode events).
Events = namedtuple("Events", ["start", "tick", "station", "mode", "x", "y"])
#: The arrays of :class:`swarmevo.network.PackedNetworks`: the networks' definition
#: (the first eight, what a snapshot keeps) and the lanes derived from it that the
#: sparse networks of each arena share (the last six,
#: ``swarmevo.network.packed.group_lanes`` with one group per arena).
Nets = namedtuple("Nets", [
    "node_start", "bias", "act", "w_start", "w", "row_start", "link_src", "link_w",
    "blk_start", "blk_ptr", "lane_row", "lane_bias", "lane_src", "lane_w"])
#: ``inputs[A, R, 12]``, ``motors[A, R, 2]``, ``scratch[A, n]`` (network scratch,
#: then vision scratch), ``enc[A, cap, 3]`` (tick, i, j), ``enc_n[A]`` (recorded),
#: ``enc_lost[A]`` (overflow count); the broadcast contacts (docs/spec.md §3.8):
#: ``heard[A, R, ceil(R / 64)]`` (uint64; bit ``j % 64`` of word ``j // 64`` of row
#: ``i``: robots i and j were within ``contact_range[a]`` at some tick, ungated),
#: ``contact_range[A]`` (m; 0: arena a records none); ``anyone[A, S]`` (bool work: a
#: robot within range of the station); ``range_lost[A]``: arrivals a full slot table
#: had no slot for (the batch stops with an error).
Buffers = namedtuple("Buffers", ["inputs", "motors", "scratch", "enc", "enc_n", "enc_lost",
                                 "cell_start", "cell_item", "near", "moved", "held",
                                 "anyone", "range_lost", "heard", "contact_range"])

NEVER = -(1 << 62)  # last migration tick of a robot that never migrated


@kernel(inline="always")
def _apply_events(a, t, st, ev):
    """Apply arena a's schedule events with tick <= t (in order: later wins).

    A relocation (mode < 0) moves the station's centre in the state and in the
    vision's disc list; the ranges follow at the next station update."""
    p = st.ev_ptr[a]
    end = ev.start[a + 1]
    while p < end and ev.tick[p] <= t:
        s = ev.station[p]
        if ev.mode[p] >= 0:
            st.mode[a, s] = ev.mode[p]
        else:
            st.stations[a, s, 0] = ev.x[p]
            st.stations[a, s, 1] = ev.y[p]
            st.discs[a, s, 0] = ev.x[p]
            st.discs[a, s, 1] = ev.y[p]
        p += 1
    st.ev_ptr[a] = p


@kernel(inline="always")
def _refresh_discs(a, t, p, geo, st):
    """Robot rows of the disc list from the poses; station colours at tick t."""
    n_st = st.supply.shape[1]
    fill_station_colors(st.mode[a], st.phase[a], st.supply[a], t, p.blink_period,
                        p.blink_black, geo.palette, st.disc_col[a, :n_st])
    for r in range(st.pose.shape[1]):
        st.discs[a, n_st + r, 0] = st.pose[a, r, 0]
        st.discs[a, n_st + r, 1] = st.pose[a, r, 1]


@kernel(inline="always")
def _build_grid(a, p, st, buf):
    """The grid of arena a's discs as they stand (robots moved: none yet)."""
    build_disc_grid(st.discs[a], p.grid_h, p.grid_nx, p.grid_ny, buf.cell_start[a],
                    buf.cell_item[a])
    buf.moved[a, 0] = 0.0


@kernel()
def sense_arena(a, t, p, geo, st, buf):
    """Fill ``buf.inputs[a]`` with the 12 sensor values of every robot at tick t
    (with sensor noise when its sd is positive, docs/spec.md §4.3)."""
    _refresh_discs(a, t, p, geo, st)
    n_st = st.supply.shape[1]
    vis_scratch = buf.scratch[a, p.net_scratch:]
    pose, inputs = st.pose, buf.inputs
    if p.grid:
        _build_grid(a, p, st, buf)
        for r in range(pose.shape[1]):
            sensors_grid(pose[a, r, 0], pose[a, r, 1], pose[a, r, 2], p.robot_r, n_st + r,
                         p.width, p.height, p.stripe, geo.wall_col, geo.boxes, geo.box_col,
                         st.discs[a], st.disc_col[a], p.fov, geo.prox_dirs, p.prox_range,
                         inputs[a, r], vis_scratch, p.grid_h, p.grid_nx, p.grid_ny, p.r_max,
                         buf.cell_start[a], buf.cell_item[a], geo.box_start, geo.box_item)
            if p.sensor_noise > 0.0:
                add_sensor_noise(st.noise_key[a], t, r, pose.shape[1], p.sensor_noise,
                                 inputs[a, r])
        return
    for r in range(pose.shape[1]):
        sensors(pose[a, r, 0], pose[a, r, 1], pose[a, r, 2], p.robot_r, n_st + r,
                p.width, p.height, p.stripe, geo.wall_col, geo.boxes, geo.box_col,
                st.discs[a], st.disc_col[a], p.fov, geo.prox_dirs, p.prox_range, inputs[a, r],
                vis_scratch)
        if p.sensor_noise > 0.0:
            add_sensor_noise(st.noise_key[a], t, r, pose.shape[1], p.sensor_noise, inputs[a, r])


@kernel(inline="always")
def _encounters(a, t, p, st, buf):
    """Record migration encounters of arena a at tick t (docs/spec.md §3.4; pairs i < j)."""
    pose, last_mig = st.pose, st.last_mig
    n = pose.shape[1]
    r2 = p.mig_range * p.mig_range
    grace = p.grace
    for i in range(n):
        for j in range(i + 1, n):
            if t - last_mig[a, i] < grace or t - last_mig[a, j] < grace:
                continue
            dx = pose[a, i, 0] - pose[a, j, 0]
            dy = pose[a, i, 1] - pose[a, j, 1]
            if dx * dx + dy * dy <= r2:
                last_mig[a, i] = t
                last_mig[a, j] = t
                k = buf.enc_n[a]
                if k < buf.enc.shape[1]:
                    buf.enc[a, k, 0] = t
                    buf.enc[a, k, 1] = i
                    buf.enc[a, k, 2] = j
                    buf.enc_n[a] = k + 1
                else:
                    buf.enc_lost[a] += 1


@kernel(inline="always")
def _measure_moved(a, st, buf):
    """The largest distance a robot of arena a has moved since the grid was built."""
    n_st = st.supply.shape[1]
    best = 0.0
    for r in range(st.pose.shape[1]):
        dx = st.pose[a, r, 0] - st.discs[a, n_st + r, 0]
        dy = st.pose[a, r, 1] - st.discs[a, n_st + r, 1]
        best = max(best, math.sqrt(dx * dx + dy * dy))
    buf.moved[a, 0] = best


@kernel(inline="always")
def _encounters_grid(a, t, p, st, buf, geo):
    """:func:`_encounters` over the robots the grid puts within range of each robot:
    pairs (i, j) in the same order, so the same records (docs/design.md "Arena")."""
    pose, last_mig = st.pose, st.last_mig
    n = pose.shape[1]
    n_st = st.supply.shape[1]
    r2 = p.mig_range * p.mig_range
    grace = p.grace
    near = buf.near[a]
    d = p.mig_range + buf.moved[a, 0]
    for i in range(n):
        if t - last_mig[a, i] < grace:
            continue
        m = gather(pose[a, i, 0], pose[a, i, 1], d, p.grid_h, p.grid_nx, p.grid_ny,
                   buf.cell_start[a], buf.cell_item[a], near, near.shape[0])
        for k in range(m):
            j = near[k] - n_st
            if j <= i:
                continue
            if t - last_mig[a, i] < grace or t - last_mig[a, j] < grace:
                continue
            dx = pose[a, i, 0] - pose[a, j, 0]
            dy = pose[a, i, 1] - pose[a, j, 1]
            if dx * dx + dy * dy <= r2:
                last_mig[a, i] = t
                last_mig[a, j] = t
                kk = buf.enc_n[a]
                if kk < buf.enc.shape[1]:
                    buf.enc[a, kk, 0] = t
                    buf.enc[a, kk, 1] = i
                    buf.enc[a, kk, 2] = j
                    buf.enc_n[a] = kk + 1
                else:
                    buf.enc_lost[a] += 1


@kernel(inline="always")
def _hear(heard, a, i, j):
    """Robots i and j of arena a heard each other: both bits of the contact matrix."""
    heard[a, i, j >> 6] |= np.uint64(1) << np.uint64(j & 63)
    heard[a, j, i >> 6] |= np.uint64(1) << np.uint64(i & 63)


@kernel(inline="always")
def _contacts(a, p, st, buf):
    """Every pair of arena a within ``contact_range[a]`` at this tick into the contact
    matrix: no grace, no cap (the broadcasts of mEDEA/MONEE, docs/spec.md §3.8)."""
    pose = st.pose
    n = pose.shape[1]
    d = buf.contact_range[a]
    r2 = d * d
    for i in range(n):
        for j in range(i + 1, n):
            dx = pose[a, i, 0] - pose[a, j, 0]
            dy = pose[a, i, 1] - pose[a, j, 1]
            if dx * dx + dy * dy <= r2:
                _hear(buf.heard, a, i, j)


@kernel(inline="always")
def _contacts_grid(a, p, st, buf):
    """:func:`_contacts` over the robots the grid puts near each robot: the same
    pairs (a contact is a bit, so the order of the pairs does not matter)."""
    pose = st.pose
    n = pose.shape[1]
    n_st = st.supply.shape[1]
    d = buf.contact_range[a]
    r2 = d * d
    near = buf.near[a]
    reach = d + buf.moved[a, 0]
    for i in range(n):
        m = gather(pose[a, i, 0], pose[a, i, 1], reach, p.grid_h, p.grid_nx, p.grid_ny,
                   buf.cell_start[a], buf.cell_item[a], near, near.shape[0])
        for k in range(m):
            j = near[k] - n_st
            if j <= i:
                continue
            dx = pose[a, i, 0] - pose[a, j, 0]
            dy = pose[a, i, 1] - pose[a, j, 1]
            if dx * dx + dy * dy <= r2:
                _hear(buf.heard, a, i, j)


@kernel(inline="always")
def _after_sensing(a, t, m, p, geo, st, ev, buf):
    """Steps 3-6 of a tick of arena a (docs/spec.md §4.8) with motor commands m."""
    if p.grid and p.contacts == 0:
        move_robots_grid(st.pose[a], m, p.vmax, p.axle, p.dt, p.substeps, p.robot_r,
                         p.width, p.height, geo.boxes, st.stations[a], p.station_r,
                         p.act_noise, st.noise_key[a], t, p.grid_h, p.grid_nx, p.grid_ny,
                         buf.cell_start[a], buf.cell_item[a], geo.box_start, geo.box_item,
                         st.discs[a], st.supply.shape[1], buf.near[a], buf.moved[a])
    else:
        move_robots(st.pose[a], m, p.vmax, p.axle, p.dt, p.substeps, p.robot_r, p.width,
                    p.height, geo.boxes, st.stations[a], p.station_r, p.act_noise,
                    st.noise_key[a], t, p.contacts)
        if p.grid:
            _measure_moved(a, st, buf)
    if p.grid and buf.moved[a, 1] == 0.0:
        st.dispensed[a] += update_stations_grid(
            st.pose[a], st.stations[a], p.charge_range, st.supply[a], st.occupant[a],
            st.in_range[a], st.since[a], st.charge[a], st.recharge[a], st.score[a], t,
            p.max_supply, p.charge_ticks, p.recharge_ticks, p.single_station, p.recharge_rule,
            buf.anyone[a], buf.range_lost[a:a + 1], p.grid_h, p.grid_nx, p.grid_ny,
            buf.cell_start[a], buf.cell_item[a], buf.moved[a, 0], buf.near[a], buf.held[a])
    else:
        st.dispensed[a] += apply_station_rules(
            st.pose[a], st.stations[a], p.charge_range, st.supply[a], st.occupant[a],
            st.in_range[a], st.since[a], st.charge[a], st.recharge[a], st.score[a], t,
            p.max_supply, p.charge_ticks, p.recharge_ticks, p.single_station, p.recharge_rule,
            buf.anyone[a], buf.range_lost[a:a + 1])
        buf.moved[a, 1] = 0.0
    if p.grid:
        _encounters_grid(a, t, p, st, buf, geo)
    else:
        _encounters(a, t, p, st, buf)
    if buf.contact_range[a] > 0.0:
        if p.grid:
            _contacts_grid(a, p, st, buf)
        else:
            _contacts(a, p, st, buf)
    first = st.ev_ptr[a]
    _apply_events(a, t + 1, st, ev)
    for q in range(first, st.ev_ptr[a]):
        if ev.mode[q] < 0:
            # a station moved: the robots in range at the last update stood near
            # where it stood, so the next update runs in full
            buf.moved[a, 1] = 1.0


@kernel(inline="always")
def _networks(a, p, net, buf, scratch):
    """One tick of arena a's networks (steps 1-2), group by group: a group's live
    rows share vector blocks; the bits are those of each network alone."""
    n = buf.inputs.shape[1]
    if p.net_group == n:
        group_step(a, buf.inputs[a], buf.motors[a], net.node_start, net.bias, net.act,
                   net.w_start, net.w, net.blk_start, net.blk_ptr, net.lane_row,
                   net.lane_bias, net.lane_src, net.lane_w, scratch)
        return
    m = n // p.net_group
    for j in range(m):
        r0 = j * p.net_group
        group_step(a * m + j, buf.inputs[a, r0:r0 + p.net_group],
                   buf.motors[a, r0:r0 + p.net_group], net.node_start, net.bias, net.act,
                   net.w_start, net.w, net.blk_start, net.blk_ptr, net.lane_row,
                   net.lane_bias, net.lane_src, net.lane_w, scratch)


@kernel(parallel=True)
def _networks_wide(a, p, net, buf, wide):
    """:func:`_networks` with arena a's groups split over the threads (``wide[c]``:
    the scratch of chunk c); each network reads only its own inputs and state, so
    the values are those of one thread."""
    n = buf.inputs.shape[1]
    m = n // p.net_group
    n_chunks = min(wide.shape[0], m)
    for c in prange(n_chunks):
        scratch = wide[c, :p.net_scratch]
        for j in range(m * c // n_chunks, m * (c + 1) // n_chunks):
            r0 = j * p.net_group
            group_step(a * m + j, buf.inputs[a, r0:r0 + p.net_group],
                       buf.motors[a, r0:r0 + p.net_group], net.node_start, net.bias, net.act,
                       net.w_start, net.w, net.blk_start, net.blk_ptr, net.lane_row,
                       net.lane_bias, net.lane_src, net.lane_w, scratch)


@kernel()
def arena_ticks(a, n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf):
    """Advance arena ``a`` by ``n_ticks`` ticks starting at tick ``t0``.

    ``use_networks``: motors from the packed networks (steps 1-2); otherwise
    from ``actions[A, R, 2]`` and the sensors are skipped (they would change
    nothing: observations are computed on demand).
    """
    net_scratch = buf.scratch[a, :p.net_scratch]
    for k in range(n_ticks):
        t = t0 + k
        if use_networks:
            sense_arena(a, t, p, geo, st, buf)
            _networks(a, p, net, buf, net_scratch)
            m = buf.motors[a]
        else:
            m = actions[a]
            if p.grid:
                _refresh_discs(a, t, p, geo, st)
                _build_grid(a, p, st, buf)
        _after_sensing(a, t, m, p, geo, st, ev, buf)


@kernel(parallel=True)
def run_ticks(n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf):
    """:func:`arena_ticks` for every arena, one ``prange`` iteration per arena."""
    for a in prange(st.pose.shape[0]):
        arena_ticks(a, n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf)


@kernel()
def run_ticks_serial(n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf):
    """Same as :func:`run_ticks` on the calling thread: no thread start-up cost
    per call, for one arena or one tick at a time (env, benchmarks)."""
    for a in range(st.pose.shape[0]):
        arena_ticks(a, n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf)


@kernel(parallel=True)
def sense_all(t, p, geo, st, buf):
    """Sensors of every robot of every arena at tick t (no state change but buffers)."""
    for a in prange(st.pose.shape[0]):
        sense_arena(a, t, p, geo, st, buf)


@kernel()
def sense_all_serial(t, p, geo, st, buf):
    """:func:`sense_all` on the calling thread."""
    for a in range(st.pose.shape[0]):
        sense_arena(a, t, p, geo, st, buf)


def init_events(st: State, ev: Events, t: int) -> None:
    """Apply the events up to tick t for every arena (construction, Python side)."""
    for a in range(st.mode.shape[0]):
        _apply_events(a, t, st, ev)


@kernel(parallel=True)
def _sense_wide(a, t, p, geo, st, buf, wide):
    """:func:`sense_arena` of a grid arena with its robots split over the threads
    (``wide[c]``: the vision scratch of chunk c); each view depends only on the
    state, so the values are those of one thread."""
    _refresh_discs(a, t, p, geo, st)
    _build_grid(a, p, st, buf)
    n_st = st.supply.shape[1]
    pose, inputs = st.pose, buf.inputs
    n = pose.shape[1]
    n_chunks = wide.shape[0]
    for c in prange(n_chunks):
        for r in range(n * c // n_chunks, n * (c + 1) // n_chunks):
            sensors_grid(pose[a, r, 0], pose[a, r, 1], pose[a, r, 2], p.robot_r, n_st + r,
                         p.width, p.height, p.stripe, geo.wall_col, geo.boxes, geo.box_col,
                         st.discs[a], st.disc_col[a], p.fov, geo.prox_dirs, p.prox_range,
                         inputs[a, r], wide[c], p.grid_h, p.grid_nx, p.grid_ny, p.r_max,
                         buf.cell_start[a], buf.cell_item[a], geo.box_start, geo.box_item)
            if p.sensor_noise > 0.0:
                add_sensor_noise(st.noise_key[a], t, r, n, p.sensor_noise, inputs[a, r])


@kernel()
def run_ticks_wide(n_ticks, t0, use_networks, actions, p, geo, st, ev, net, buf, wide):
    """:func:`run_ticks_serial` for grid arenas, each arena's sensing split over the
    threads (:func:`_sense_wide`): for fewer arenas than threads, a large swarm
    being one arena. The same bits as one thread. Not itself parallel: the ticks
    follow each other, and only the parallel loop inside each tick's sensing starts
    the threads."""
    for a in range(st.pose.shape[0]):
        for k in range(n_ticks):
            t = t0 + k
            if use_networks:
                _sense_wide(a, t, p, geo, st, buf, wide)
                _networks_wide(a, p, net, buf, wide)
                m = buf.motors[a]
            else:
                m = actions[a]
                _refresh_discs(a, t, p, geo, st)
                _build_grid(a, p, st, buf)
            _after_sensing(a, t, m, p, geo, st, ev, buf)
