"""Robot contacts ``"block"`` and ``"push"`` (docs/spec.md §4.2; physics.py docstring).

With "push" a robot driving into another pushes it by half the overlap along
the line of centres (the other half pushes the driver back), when the pushed
robot has room; otherwise the driver is blocked as with "block".
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.physics import CONTACTS, SLACK, move_robots, substeps
from tests.arena.test_physics import CASES, TOL, _run, _setup

BLOCK, PUSH = CONTACTS.index("block"), CONTACTS.index("push")
NO_KEY = np.uint64(0)
R = 0.03  # robot radius
VMAX, AXLE, DT = 0.1, 0.05, 0.02  # one tick at full speed: 2 mm, one sub-step
NONE = np.zeros((0, 2))
NO_BOXES = np.zeros((0, 4))


def _move(pose, motors, contacts, rects=NO_BOXES, stations=NONE, w=2.0, h=2.0):
    move_robots(pose, np.asarray(motors, dtype=np.float64), VMAX, AXLE, DT, 1, R, w, h, rects,
                stations, 0.05, 0.0, NO_KEY, 0, contacts)


def ref_push(pose, i, px, py, r):
    """The push rule in plain Python, for robot i moving to (px, py) in open space
    (no walls, boxes or stations within reach): the new poses."""
    pose = pose.copy()
    old = pose[i, :2].copy()
    for j in range(len(pose)):
        if j == i:
            continue
        d = math.hypot(pose[j, 0] - px, pose[j, 1] - py)
        if d >= 2 * r:
            continue
        ux, uy = (pose[j, 0] - px) / d, (pose[j, 1] - py) / d
        half = (2 * r - d) / 2
        q = pose[j, :2] + half * np.array([ux, uy])
        b = np.array([px - half * ux, py - half * uy])
        others = [k for k in range(len(pose)) if k not in (i, j)]
        if all(math.dist(q, pose[k, :2]) >= 2 * r - SLACK for k in others) and (
                math.dist(q, b) >= 2 * r - SLACK and math.dist(q, old) >= 2 * r - SLACK):
            pose[j, :2] = q
            px, py = b
    pose[i, :2] = px, py
    return pose


def test_head_on_push_moves_the_resting_robot_along_the_line_of_centres():
    gap = 0.001
    start = np.array([[1.0, 1.0, 0.0], [1.0 + 2 * R + gap, 1.0, 0.7]])
    pose = start.copy()
    _move(pose, [[1.0, 1.0], [0.0, 0.0]], PUSH)
    # robot 0 moves 2 mm: 1 mm into robot 1; each takes half of that overlap
    assert pose[0, :2] == pytest.approx([1.0015, 1.0], abs=1e-12)
    assert pose[1, :2] == pytest.approx([1.0615, 1.0], abs=1e-12)
    assert pose[1, 2] == start[1, 2]  # a pushed robot's heading does not change
    assert math.dist(pose[0, :2], pose[1, :2]) == pytest.approx(2 * R, abs=1e-12)
    # "block": robot 0 stops at contact, robot 1 stays
    pose = start.copy()
    _move(pose, [[1.0, 1.0], [0.0, 0.0]], BLOCK)
    assert pose[0, :2] == pytest.approx([1.0 + gap, 1.0], abs=1e-12)
    assert np.array_equal(pose[1], start[1])


@pytest.mark.parametrize("seed", range(40))
def test_push_matches_the_python_reference(seed):
    """Random contacts in open space, one sub-step of robot 0 (the others rest)."""
    rng = np.random.default_rng(seed)
    h = rng.uniform(-math.pi, math.pi)
    pose = np.array([[1.0, 1.0, h]] + [[0.0, 0.0, 0.0]] * 2)
    step = VMAX * DT
    for j in (1, 2):  # resting robots 2r to 2r + step from robot 0, within +-1.5 rad
        for _ in range(10_000):
            a = h + rng.uniform(-1.5, 1.5)
            d = 2 * R + rng.uniform(0.0, step)
            p = np.array([1.0 + d * math.cos(a), 1.0 + d * math.sin(a), rng.uniform(-3, 3)])
            if all(math.dist(p[:2], pose[k, :2]) >= 2 * R for k in range(j)):
                pose[j] = p
                break
        else:
            pytest.fail("no room for a resting robot")
    px, py = 1.0 + step * math.cos(h), 1.0 + step * math.sin(h)
    want = ref_push(pose, 0, px, py, R)
    got = pose.copy()
    motors = np.zeros((3, 2))
    motors[0] = 1.0
    _move(got, motors, PUSH)
    if all(math.dist(want[0, :2], want[k, :2]) >= 2 * R - SLACK for k in (1, 2)):
        # robot 0's pushed-back position is free: accepted as it is
        assert np.allclose(got[:, :2], want[:, :2], atol=1e-12, rtol=0)
    else:  # robot 0 still overlaps: resolved as with "block" (to within SLACK, which the
        # resting robots' own resolution then repairs); the pushes stand
        assert np.allclose(got[1:, :2], want[1:, :2], atol=10 * SLACK, rtol=0)
    assert np.array_equal(got[1:, 2], pose[1:, 2])


def test_a_robot_against_a_wall_is_not_pushed_into_it():
    w = 2.0
    start = np.array([[w - 3 * R - 0.001, 1.0, 0.0], [w - R, 1.0, 0.0]])
    pose = start.copy()
    _move(pose, [[1.0, 1.0], [0.0, 0.0]], PUSH)
    assert np.array_equal(pose[1], start[1])  # robot 1 stays at the wall
    assert pose[0, :2] == pytest.approx([w - 3 * R, 1.0], abs=1e-12)  # robot 0 is blocked
    # the same against a box and a station
    box = np.array([[1.0 + 3 * R, 0.5, 1.5, 1.5]])
    start = np.array([[1.0 - 0.001, 1.0, 0.0], [1.0 + 2 * R, 1.0, 0.0]])
    for rects, stations in ((box, NONE), (NO_BOXES, np.array([[1.0 + 3 * R + 0.05, 1.0]]))):
        pose = start.copy()
        _move(pose, [[1.0, 1.0], [0.0, 0.0]], PUSH, rects, stations)
        assert np.array_equal(pose[1], start[1])
        assert pose[0, :2] == pytest.approx([1.0, 1.0], abs=1e-12)


def test_one_level_only_a_pushed_robot_pushes_nobody():
    # robot 1 touches robot 2: pushing 1 would push 2, so 1 stays and 0 is blocked
    start = np.array([[1.0 - 0.001, 1.0, 0.0], [1.0 + 2 * R, 1.0, 0.0],
                      [1.0 + 4 * R, 1.0, 0.0]])
    pose = start.copy()
    _move(pose, [[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]], PUSH)
    assert np.array_equal(pose[1:], start[1:])
    assert pose[0, :2] == pytest.approx([1.0, 1.0], abs=1e-12)


def test_block_is_the_default_and_unchanged():
    assert ArenaConfig().robot_contacts == "block"
    cfg = CASES["crowded"]
    a, rand, args = _setup(cfg, seed=5)
    b = a.copy()
    for _ in range(2000):
        motors = rand[_ % rand.shape[0]]
        move_robots(a, motors, *args, 0.0, NO_KEY, 0)  # the old call, no contacts argument
        move_robots(b, motors, *args, 0.0, NO_KEY, 0, BLOCK)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("controller", [-1, 0, 1, 2, 3, 4])
def test_push_keeps_the_invariants(case, controller):
    """No overlap beyond 1 mm after any tick, nobody outside the arena or in a box,
    with "push" in crowded and paper arenas under adversarial controllers."""
    cfg = CASES[case]
    pose, rand, args = _setup(cfg, seed=controller + 20)
    worst, step, outside, inbox = _run(pose, 20_000, controller, rand, *args, PUSH)
    assert outside == 0 and inbox == 0
    assert worst <= TOL, f"overlap of {worst * 1000:.3f} mm"
    assert worst > -1e-6  # contacts happened
    # own move, its push-out, and at most half a sub-step's move per push by each other robot
    n = cfg.n_robots
    assert step <= (2 + (n - 1) / 2) * cfg.max_wheel_speed * cfg.dt + 1e-12


def test_push_fast_robots_do_not_tunnel():
    cfg = ArenaConfig(max_wheel_speed=3.0, n_robots=8)
    assert substeps(cfg.max_wheel_speed, cfg.dt, cfg.robot_radius) > 1
    pose, rand, args = _setup(cfg, seed=4)
    worst, _, outside, inbox = _run(pose, 10_000, -1, rand, *args, PUSH)
    assert outside == 0 and inbox == 0 and worst <= TOL


def test_robot_contacts_is_validated():
    assert ArenaConfig(robot_contacts="push").robot_contacts == "push"
    with pytest.raises(ValueError, match="robot_contacts"):
        ArenaConfig(robot_contacts="bounce")
