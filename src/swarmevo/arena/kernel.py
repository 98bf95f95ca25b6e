"""The whole arena tick, compiled, many ticks per call, prange over arenas (SPEC 4).

Tick order (docs/design.md "Arena"): 1 sensors from the current state and the
station colours at tick t; 2 networks (5 updates) -> motor commands; 3 motion
and collision resolution; 4 stations; 5 migration encounters; 6 t += 1 and the
schedule events of the new tick. So the station modes in the state always are
the modes *during* the current tick, including right after construction.

Every arena is independent and runs its whole block of ticks inside one
``prange`` iteration: no synchronisation per tick, and an arena computes the
same bits alone or in a batch. Nothing is allocated per tick; the caller
(:class:`swarmevo.arena.batch.ArenaBatch`) owns every array.

Array arguments (leading axis = arena ``a``; R robots, S stations):

- ``geo``: walls/boxes, shared: ``wall_col[n_col, 3]``, ``boxes[n_b, 4]``,
  ``box_col[n_b, 3]``, ``palette[3, 3]`` (black, red, blue), ``prox_dirs[3, 2]``.
- ``fp`` float64 params, ``ip`` int64 params: see ``F_*`` / ``I_*`` below.
- ``st`` state: ``pose[A, R, 3]``, ``discs[A, S+R, 3]`` (stations then robots,
  x, y, r: the vision's disc list), ``disc_col[A, S+R, 3]``, ``supply``,
  ``occupant``, ``charge``, ``recharge``, ``mode``, ``phase`` ``[A, S]``,
  ``since[A, S, R]``, ``score[A, R]``, ``dispensed[A]``, ``last_mig[A, R]``,
  ``ev_ptr[A]``.
- ``ev``: ``ev_start[A+1]``, ``ev_tick``, ``ev_station``, ``ev_mode``: each
  arena's schedule events (sorted by tick) concatenated.
- ``net``: the packed-network arrays (network of robot r in arena a: a*R + r).
- ``buf``: ``inputs[A, R, 12]``, ``motors[A, R, 2]``, ``scratch[A, n]``
  (network scratch then vision scratch), encounter buffers ``enc[A, cap, 3]``
  (tick, i, j), ``enc_n[A]`` (recorded), ``enc_lost[A]`` (overflow count).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from swarmevo.arena.noise import add_sensor_noise
from swarmevo.arena.physics import move_robots
from swarmevo.arena.sensors import sensors
from swarmevo.arena.stations import fill_station_colors, update_stations
from swarmevo.network import net_step

# float parameters
F_WIDTH, F_HEIGHT, F_STRIPE, F_ROBOT_R, F_STATION_R, F_VMAX, F_AXLE, F_DT = range(8)
F_CHARGE_RANGE, F_FOV, F_PROX_RANGE, F_MIG_RANGE, F_ACT_NOISE, F_SENSOR_NOISE = range(8, 14)
N_FPARAMS = 14
# int parameters
I_SUBSTEPS, I_MAX_SUPPLY, I_CHARGE, I_RECHARGE, I_BLINK, I_BLACK, I_GRACE, I_NET_SCRATCH = range(8)
I_SINGLE_STATION, I_RECHARGE_RULE = range(8, 10)
N_IPARAMS = 10

NEVER = -(1 << 62)  # last migration tick of a robot that never migrated


@njit(cache=True)
def _apply_events(a, t, mode, ev_start, ev_tick, ev_station, ev_mode, ev_ptr):
    """Apply arena a's schedule events with tick <= t (in order: later wins)."""
    p = ev_ptr[a]
    end = ev_start[a + 1]
    while p < end and ev_tick[p] <= t:
        mode[a, ev_station[p]] = ev_mode[p]
        p += 1
    ev_ptr[a] = p


@njit(cache=True)
def _refresh_discs(a, t, fp, ip, palette, pose, discs, disc_col, supply, mode, phase):
    """Robot rows of the disc list from the poses; station colours at tick t."""
    n_st = supply.shape[1]
    fill_station_colors(mode[a], phase[a], supply[a], t, ip[I_BLINK], ip[I_BLACK], palette,
                        disc_col[a, :n_st])
    for r in range(pose.shape[1]):
        discs[a, n_st + r, 0] = pose[a, r, 0]
        discs[a, n_st + r, 1] = pose[a, r, 1]


@njit(cache=True)
def sense_arena(a, t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose, discs, disc_col,
                supply, mode, phase, inputs, scratch, noise_key):
    """Fill ``inputs[a]`` with the 12 sensor values of every robot at tick t
    (with sensor noise when its sd is positive, docs/spec.md §4.3)."""
    _refresh_discs(a, t, fp, ip, palette, pose, discs, disc_col, supply, mode, phase)
    n_st = supply.shape[1]
    vis_scratch = scratch[a, ip[I_NET_SCRATCH]:]
    for r in range(pose.shape[1]):
        sensors(pose[a, r, 0], pose[a, r, 1], pose[a, r, 2], fp[F_ROBOT_R], n_st + r,
                fp[F_WIDTH], fp[F_HEIGHT], fp[F_STRIPE], wall_col, boxes, box_col,
                discs[a], disc_col[a], fp[F_FOV], prox_dirs, fp[F_PROX_RANGE], inputs[a, r],
                vis_scratch)
        if fp[F_SENSOR_NOISE] > 0.0:
            add_sensor_noise(noise_key[a], t, r, pose.shape[1], fp[F_SENSOR_NOISE], inputs[a, r])


@njit(cache=True)
def _encounters(a, t, pose, last_mig, mig_range, grace, enc, enc_n, enc_lost):
    """Record migration encounters of arena a at tick t (SPEC 3; pairs i < j in order)."""
    n = pose.shape[1]
    r2 = mig_range * mig_range
    for i in range(n):
        for j in range(i + 1, n):
            if t - last_mig[a, i] < grace or t - last_mig[a, j] < grace:
                continue
            dx = pose[a, i, 0] - pose[a, j, 0]
            dy = pose[a, i, 1] - pose[a, j, 1]
            if dx * dx + dy * dy <= r2:
                last_mig[a, i] = t
                last_mig[a, j] = t
                k = enc_n[a]
                if k < enc.shape[1]:
                    enc[a, k, 0] = t
                    enc[a, k, 1] = i
                    enc[a, k, 2] = j
                    enc_n[a] = k + 1
                else:
                    enc_lost[a] += 1


@njit(cache=True)
def arena_ticks(a, n_ticks, t0, use_networks, actions, fp, ip, wall_col, boxes, box_col,
                palette, prox_dirs, stations, pose, discs, disc_col, supply, occupant, since,
                charge, recharge, mode, phase, score, dispensed, last_mig, ev_ptr, ev_start,
                ev_tick, ev_station, ev_mode, node_start, bias, act, row_start, link_src,
                link_w, inputs, motors, scratch, enc, enc_n, enc_lost, noise_key):
    """Advance arena ``a`` by ``n_ticks`` ticks starting at tick ``t0``.

    ``use_networks``: motors from the packed networks (steps 1-2); otherwise
    from ``actions[A, R, 2]`` and the sensors are skipped (they would change
    nothing: observations are computed on demand).
    """
    n_robots = pose.shape[1]
    net_scratch = scratch[a, :ip[I_NET_SCRATCH]]
    for k in range(n_ticks):
        t = t0 + k
        if use_networks:
            sense_arena(a, t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose,
                        discs, disc_col, supply, mode, phase, inputs, scratch, noise_key)
            for r in range(n_robots):
                net_step(a * n_robots + r, inputs[a, r], motors[a, r], node_start, bias,
                         act, row_start, link_src, link_w, net_scratch)
            m = motors[a]
        else:
            m = actions[a]
        move_robots(pose[a], m, fp[F_VMAX], fp[F_AXLE], fp[F_DT], ip[I_SUBSTEPS],
                    fp[F_ROBOT_R], fp[F_WIDTH], fp[F_HEIGHT], boxes, stations[a],
                    fp[F_STATION_R], fp[F_ACT_NOISE], noise_key[a], t)
        dispensed[a] += update_stations(
            pose[a], stations[a], fp[F_CHARGE_RANGE], supply[a], occupant[a], since[a],
            charge[a], recharge[a], score[a], t, ip[I_MAX_SUPPLY], ip[I_CHARGE],
            ip[I_RECHARGE], ip[I_SINGLE_STATION] != 0, ip[I_RECHARGE_RULE])
        _encounters(a, t, pose, last_mig, fp[F_MIG_RANGE], ip[I_GRACE], enc, enc_n, enc_lost)
        _apply_events(a, t + 1, mode, ev_start, ev_tick, ev_station, ev_mode, ev_ptr)


@njit(cache=True, parallel=True)
def run_ticks(n_ticks, t0, use_networks, actions, fp, ip, wall_col, boxes, box_col, palette,
              prox_dirs, stations, pose, *rest):
    """:func:`arena_ticks` for every arena, one ``prange`` iteration per arena."""
    for a in prange(pose.shape[0]):
        arena_ticks(a, n_ticks, t0, use_networks, actions, fp, ip, wall_col, boxes, box_col,
                    palette, prox_dirs, stations, pose, *rest)


@njit(cache=True)
def run_ticks_serial(n_ticks, t0, use_networks, actions, fp, ip, wall_col, boxes, box_col,
                     palette, prox_dirs, stations, pose, *rest):
    """Same as :func:`run_ticks` on the calling thread: no thread start-up cost
    per call, for one arena or one tick at a time (env, benchmarks)."""
    for a in range(pose.shape[0]):
        arena_ticks(a, n_ticks, t0, use_networks, actions, fp, ip, wall_col, boxes, box_col,
                    palette, prox_dirs, stations, pose, *rest)


@njit(cache=True, parallel=True)
def sense_all(t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose, discs, disc_col,
              supply, mode, phase, inputs, scratch, noise_key):
    """Sensors of every robot of every arena at tick t (no state change but buffers)."""
    for a in prange(pose.shape[0]):
        sense_arena(a, t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose, discs,
                    disc_col, supply, mode, phase, inputs, scratch, noise_key)


@njit(cache=True)
def sense_all_serial(t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose, discs,
                     disc_col, supply, mode, phase, inputs, scratch, noise_key):
    """:func:`sense_all` on the calling thread."""
    for a in range(pose.shape[0]):
        sense_arena(a, t, fp, ip, wall_col, boxes, box_col, palette, prox_dirs, pose, discs,
                    disc_col, supply, mode, phase, inputs, scratch, noise_key)


def init_events(mode: np.ndarray, ev_start, ev_tick, ev_station, ev_mode, ev_ptr, t: int) -> None:
    """Apply the events up to tick t for every arena (construction, Python side)."""
    for a in range(mode.shape[0]):
        _apply_events(a, t, mode, ev_start, ev_tick, ev_station, ev_mode, ev_ptr)
