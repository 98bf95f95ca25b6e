"""Proximity rays and the 12-input sensors function (docs/spec.md §4.6)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarmevo.arena.proximity import proximity, proximity_dirs
from swarmevo.arena.sensors import sensor_scratch_size, sensors
from swarmevo.arena.vision import vision
from tests.arena.reference import random_scene, ref_proximity, scene_args

DIRS = proximity_dirs(np.radians([24.0, 0.0, -24.0]))
R = 0.1
RR = 0.03


def _prox(scene, x, y, h, i, radius=RR):
    out = np.full(3, -7.0)
    proximity(x, y, h, radius, i, scene["width"], scene["height"], scene["boxes"],
              scene["discs"], DIRS, R, out)
    return out


def _scene(discs=(), boxes=()):
    d = np.array(discs, float).reshape(-1, 3)
    b = np.array(boxes, float).reshape(-1, 4)
    return {"width": 2.0, "height": 2.0, "stripe_len": 0.25,
            "wall_col": np.array([[0.0, 0, 0], [0, 1, 0]]),
            "boxes": b, "box_col": np.zeros((len(b), 3)),
            "discs": d, "disc_col": np.zeros((len(d), 3))}


def test_matches_reference_on_random_scenes():
    n = 0
    for seed in range(150):
        scene, robots, headings = random_scene(np.random.default_rng(seed))
        for i, h in zip(robots, headings, strict=True):
            x, y, r = scene["discs"][i]
            np.testing.assert_allclose(_prox(scene, x, y, h, i, r),
                                       ref_proximity(scene, x, y, h, r, i), atol=1e-9)
            n += 1
    assert n > 400


def test_facing_wall_square_on():
    """Facing the bottom wall from height D: front d = D - r, sides d = (D - r cos24)/cos24."""
    c = math.cos(math.radians(24.0))
    for dist in (0.05, 0.08, 0.1, 0.12):
        got = _prox(_scene(), 1.0, dist, -math.pi / 2, -1)
        side = (dist - RR * c) / c
        expect = [max(0.0, 1 - side / R), max(0.0, 1 - (dist - RR) / R), max(0.0, 1 - side / R)]
        np.testing.assert_allclose(got, expect, atol=1e-12)


def test_wall_at_24_degrees_hits_only_the_left_ray():
    """Heading 90 - 24 deg towards the left wall (x = 0): the left ray hits it square-on."""
    h = math.pi - math.radians(24.0)  # left ray points along pi: straight at x = 0
    x = 0.07
    got = _prox(_scene(), x, 1.0, h, -1)
    assert got[0] == 1 - (x - RR) / R
    # the front ray meets x = 0 after (x - r cos24) / cos24 from its rim origin
    front = (x - RR * math.cos(math.radians(24.0))) / math.cos(math.radians(24.0))
    assert abs(got[1] - max(0.0, 1 - front / R)) < 1e-12
    # the right ray is 48 deg off the wall's normal
    right = (x - RR * math.cos(math.radians(48.0))) / math.cos(math.radians(48.0))
    assert abs(got[2] - (1 - right / R)) < 1e-12


def test_disc_straight_ahead_and_nothing_in_range():
    # radius 0.03 at 0.12: the side rays pass 0.049 from its centre
    scene = _scene(discs=[(1.0, 1.0, RR), (1.12, 1.0, 0.03)])
    got = _prox(scene, 1.0, 1.0, 0.0, 0)
    assert abs(got[1] - (1 - (0.12 - RR - 0.03) / R)) < 1e-12
    assert got[0] == 0.0 and got[2] == 0.0
    np.testing.assert_array_equal(_prox(_scene(), 1.0, 1.0, 0.3, -1), 0.0)


def test_box_edge_and_range_limit():
    scene = _scene(boxes=[(1.1, 0.5, 1.4, 1.5)])
    got = _prox(scene, 1.0, 1.0, 0.0, -1)
    assert abs(got[1] - (1 - (0.1 - RR) / R)) < 1e-12
    far = _prox(scene, 0.9, 1.0, 0.0, -1)  # front ray needs 0.17 > 0.1
    assert far[1] == 0.0


def test_origin_inside_or_touching_another_object_reads_one():
    # a robot 1 mm into a station, facing it
    scene = _scene(discs=[(1.0, 1.0, RR), (1.0 + RR + 0.05 - 0.001, 1.0, 0.05)])
    assert _prox(scene, 1.0, 1.0, 0.0, 0)[1] == 1.0
    # rim touching the wall exactly, and 1 mm beyond it
    assert _prox(_scene(), 1.0, RR, -math.pi / 2, -1)[1] == 1.0
    assert _prox(_scene(), 1.0, RR - 0.001, -math.pi / 2, -1)[1] == 1.0
    # rim inside a box
    boxed = _scene(boxes=[(1.029, 0.5, 1.5, 1.5)])
    assert _prox(boxed, 1.0, 1.0, 0.0, -1)[1] == 1.0


def test_own_disc_is_not_seen():
    scene = _scene(discs=[(1.0, 1.0, RR)])
    np.testing.assert_array_equal(_prox(scene, 1.0, 1.0, 0.7, 0), 0.0)


@given(seed=st.integers(0, 2**32 - 1))
def test_values_in_unit_interval_and_mirror_swaps_left_right(seed):
    scene, robots, headings = random_scene(np.random.default_rng(seed))
    i, h = robots[0], headings[0]
    x, y, r = scene["discs"][i]
    got = _prox(scene, x, y, h, i, r)
    assert np.all((got >= 0.0) & (got <= 1.0))
    w = scene["width"]
    m = dict(scene, boxes=scene["boxes"].copy(), discs=scene["discs"].copy())
    m["boxes"][:, [0, 2]] = w - scene["boxes"][:, [2, 0]]
    m["discs"][:, 0] = w - scene["discs"][:, 0]
    np.testing.assert_allclose(_prox(m, w - x, y, math.pi - h, i, r)[::-1], got, atol=1e-9)


def test_sensors_is_vision_then_proximity():
    for seed in range(5):
        scene, robots, headings = random_scene(np.random.default_rng(300 + seed))
        scratch = np.zeros(sensor_scratch_size(len(scene["discs"]), len(scene["boxes"])))
        for i, h in zip(robots, headings, strict=True):
            x, y, r = scene["discs"][i]
            out = np.full(12, -7.0)
            sensors(x, y, h, r, i, *scene_args(scene), math.radians(72.0), DIRS, R, out,
                    scratch)
            vis = np.zeros(9)
            vision(x, y, h, i, *scene_args(scene), math.radians(72.0), vis, scratch)
            np.testing.assert_allclose(out[:9], vis, atol=1e-15)
            np.testing.assert_allclose(out[9:], _prox(scene, x, y, h, i, r), atol=1e-15)
