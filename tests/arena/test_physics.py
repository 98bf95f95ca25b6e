"""Collision invariants over 100,000 ticks of random and adversarial controllers (docs/spec.md §4.2).

The driving loop and the checks are compiled (cheap per-tick checks), so every
tick of every run is checked: no overlap beyond 1 mm with walls, boxes,
stations or robots; never outside the arena; per-tick displacement bounded
by the wheel speed, which with no overlap at any tick rules out passing
through a robot or a wall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import box_arrays, place_robots, place_stations
from swarmevo.arena.physics import move_robots, substeps

NO_KEY = np.uint64(0)  # noise key; unused with noise sd 0

TOL = 1e-3  # docs/spec.md §4: no overlap by more than 1 mm


@njit(cache=True)
def _steer(px, py, h, tx, ty):
    err = math.atan2(ty - py, tx - px) - h
    err = (err + math.pi) % (2 * math.pi) - math.pi
    if err > 0.3:
        return -1.0, 1.0
    if err < -0.3:
        return 1.0, -1.0
    return 1.0, 1.0


@njit(cache=True)
def _run(pose, n_ticks, controller, rand, vmax, axle, dt, n_sub, r, w, h, rects, stations, sr,
         contacts=0):
    """Drive and check; returns (worst overlap, worst step, ticks outside, ticks in a box).
    ``contacts``: physics.CONTACTS code (0 "block")."""
    n = pose.shape[0]
    motors = np.zeros((n, 2))
    old = np.zeros((n, 2))
    worst = -1.0
    worst_step = 0.0
    outside = 0
    inbox = 0
    for t in range(n_ticks):
        for i in range(n):
            c = controller if controller >= 0 else i % 5
            if c == 0:  # random, new command every 50 ticks
                motors[i, 0] = rand[(t // 50) % rand.shape[0], i, 0]
                motors[i, 1] = rand[(t // 50) % rand.shape[0], i, 1]
            elif c == 1:  # full speed ahead: into walls, boxes, stations
                motors[i, 0] = 1.0
                motors[i, 1] = 1.0
            elif c == 2:  # chase the nearest robot at full speed
                best, bd = -1, 1e9
                for j in range(n):
                    d = (pose[j, 0] - pose[i, 0]) ** 2 + (pose[j, 1] - pose[i, 1]) ** 2
                    if j != i and d < bd:
                        best, bd = j, d
                motors[i, 0], motors[i, 1] = _steer(pose[i, 0], pose[i, 1], pose[i, 2],
                                                    pose[best, 0], pose[best, 1])
            elif c == 3:  # into the nearest corner
                tx = 0.0 if pose[i, 0] < w / 2 else w
                ty = 0.0 if pose[i, 1] < h / 2 else h
                motors[i, 0], motors[i, 1] = _steer(pose[i, 0], pose[i, 1], pose[i, 2], tx, ty)
            else:  # everyone to the arena centre: a scrum
                motors[i, 0], motors[i, 1] = _steer(pose[i, 0], pose[i, 1], pose[i, 2],
                                                    w / 2, h / 2)
            old[i, 0] = pose[i, 0]
            old[i, 1] = pose[i, 1]
        move_robots(pose, motors, vmax, axle, dt, n_sub, r, w, h, rects, stations, sr,
                    0.0, NO_KEY, 0, contacts)
        for i in range(n):
            x, y = pose[i, 0], pose[i, 1]
            step = math.sqrt((x - old[i, 0]) ** 2 + (y - old[i, 1]) ** 2)
            worst_step = max(worst_step, step)
            if x < 0 or x > w or y < 0 or y > h:
                outside += 1
            worst = max(worst, r - x, x - (w - r), r - y, y - (h - r))
            for b in range(rects.shape[0]):
                if rects[b, 0] < x < rects[b, 2] and rects[b, 1] < y < rects[b, 3]:
                    inbox += 1
                qx = min(max(x, rects[b, 0]), rects[b, 2])
                qy = min(max(y, rects[b, 1]), rects[b, 3])
                worst = max(worst, r - math.sqrt((x - qx) ** 2 + (y - qy) ** 2))
            for s in range(stations.shape[0]):
                d = math.sqrt((x - stations[s, 0]) ** 2 + (y - stations[s, 1]) ** 2)
                worst = max(worst, sr + r - d)
            for j in range(i + 1, n):
                d = math.sqrt((x - pose[j, 0]) ** 2 + (y - pose[j, 1]) ** 2)
                worst = max(worst, 2 * r - d)
    return worst, worst_step, outside, inbox


def _setup(cfg: ArenaConfig, seed: int):
    rng = np.random.default_rng(seed)
    stations = place_stations(cfg, rng)
    pose = place_robots(cfg, rng, stations)
    rects, _ = box_arrays(cfg)
    rand = rng.uniform(-1, 1, (97, cfg.n_robots, 2))
    n_sub = substeps(cfg.max_wheel_speed, cfg.dt, cfg.robot_radius)
    args = (cfg.max_wheel_speed, cfg.axle_length, cfg.dt, n_sub, cfg.robot_radius,
            cfg.width, cfg.height, rects, stations, cfg.station_radius)
    return pose, rand, args


CASES = {
    # default arena, more robots than the paper for more contacts
    "paper": ArenaConfig(n_robots=8),
    # a crowded small box: walls, one station and 6 robots always touching
    "crowded": ArenaConfig(width=0.6, height=0.6, boxes=(), n_stations=1, n_robots=6,
                           station_clearance=0.05),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("controller", [-1, 0, 1, 2, 3, 4])
def test_invariants_100k_ticks(case, controller):
    cfg = CASES[case]
    pose, rand, args = _setup(cfg, seed=controller + 10)
    worst, step, outside, inbox = _run(pose, 100_000, controller, rand, *args)
    assert outside == 0 and inbox == 0
    assert worst <= TOL, f"overlap of {worst * 1000:.3f} mm"
    assert worst > -1e-6  # the controllers did press robots into contact
    # displacement per tick at most the wheel speed (plus the push-out of a contact)
    assert step <= 2 * cfg.max_wheel_speed * cfg.dt + 1e-12


def test_fast_robots_do_not_tunnel():
    # 30x the paper's speed: one tick covers a robot diameter; sub-steps prevent tunnelling
    cfg = ArenaConfig(max_wheel_speed=3.0, n_robots=8)
    assert substeps(cfg.max_wheel_speed, cfg.dt, cfg.robot_radius) > 1
    pose, rand, args = _setup(cfg, seed=3)
    worst, _, outside, inbox = _run(pose, 20_000, -1, rand, *args)
    assert outside == 0 and inbox == 0 and worst <= TOL


def test_drive_kinematics():
    """Left motor = output 0 = left wheel; speeds = motor x 0.1 m/s (docs/spec.md §4 drive)."""
    cfg = ArenaConfig(boxes=(), n_stations=0)
    pose = np.array([[1.0, 1.0, 0.0]])
    none = np.zeros((0, 2))
    rects = np.zeros((0, 4))
    move_robots(pose, np.array([[1.0, 1.0]]), 0.1, 0.05, 0.02, 1, 0.03, 2.0, 2.0, rects,
                none, 0.05, 0.0, NO_KEY, 0)
    assert pose[0, 0] == pytest.approx(1.002) and pose[0, 1] == pytest.approx(1.0)
    # right wheel faster: turns left (counter-clockwise), omega = (vr - vl) / axle
    move_robots(pose, np.array([[0.0, 1.0]]), 0.1, 0.05, 0.02, 1, 0.03, 2.0, 2.0, rects,
                none, 0.05, 0.0, NO_KEY, 0)
    assert pose[0, 2] == pytest.approx(0.1 / 0.05 * 0.02)
    # out-of-range and NaN commands are clipped / ignored
    p2 = pose.copy()
    move_robots(pose, np.array([[5.0, 5.0]]), 0.1, 0.05, 0.02, 1, 0.03, 2.0, 2.0, rects,
                none, 0.05, 0.0, NO_KEY, 0)
    assert math.hypot(*(pose[0, :2] - p2[0, :2])) == pytest.approx(0.002)
    p2 = pose.copy()
    move_robots(pose, np.array([[np.nan, np.nan]]), 0.1, 0.05, 0.02, 1, 0.03, 2.0, 2.0, rects,
                none, 0.05, 0.0, NO_KEY, 0)
    assert np.array_equal(pose, p2)
    del cfg
