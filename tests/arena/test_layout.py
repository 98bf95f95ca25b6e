"""Wall stripes and random placement (docs/spec.md §4 table, "start")."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import (
    RobotPlacementError,
    StationPlacementError,
    box_arrays,
    place_robots,
    place_stations,
    wall_segments,
)


def test_stripes_ccw_from_lower_left_first_black():
    segs, cols = wall_segments(ArenaConfig())
    assert len(segs) == 32
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    assert np.allclose(length, 0.25)
    assert np.array_equal(segs[0], [0, 0, 0.25, 0]) and np.array_equal(cols[0], [0, 0, 0])
    assert np.array_equal(cols[1], [0, 1, 0])
    assert np.allclose(segs[8], [2, 0, 2, 0.25])  # right wall, going up
    assert np.array_equal(cols[::2], np.zeros((16, 3)))


def test_stripe_round_a_corner_is_split():
    segs, cols = wall_segments(ArenaConfig(width=1.1, height=1.0, boxes=(), n_stations=2))
    # the stripe 1.0..1.25 along the perimeter: 0.1 on the bottom, 0.15 up the right side
    assert np.allclose(segs[4], [1.0, 0, 1.1, 0]) and np.allclose(segs[5], [1.1, 0, 1.1, 0.15])
    assert np.array_equal(cols[4], cols[5])
    total = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]).sum()
    assert total == pytest.approx(4.2)


@pytest.mark.parametrize("seed", range(20))
def test_placement_clearances(seed):
    c = ArenaConfig()
    rng = np.random.default_rng(seed)
    st = place_stations(c, rng)
    pose = place_robots(c, rng, st)
    rects, _ = box_arrays(c)

    def box_gap(p):
        dx = np.maximum(np.maximum(rects[:, 0] - p[0], 0), p[0] - rects[:, 2])
        dy = np.maximum(np.maximum(rects[:, 1] - p[1], 0), p[1] - rects[:, 3])
        return np.hypot(dx, dy).min()

    for i, p in enumerate(st):
        assert min(p[0], p[1], 2 - p[0], 2 - p[1]) >= 0.05 + 0.1
        assert box_gap(p) >= 0.05 + 0.1
        for q in st[i + 1:]:
            assert np.hypot(*(p - q)) >= 0.2
    for i, p in enumerate(pose):
        assert min(p[0], p[1], 2 - p[0], 2 - p[1]) >= 0.03 + 0.02
        assert box_gap(p[:2]) >= 0.05
        assert np.hypot(*(st - p[:2]).T).min() >= 0.05 + 0.03 + 0.02
        for q in pose[i + 1:]:
            assert np.hypot(*(p[:2] - q[:2])) >= 0.08
        assert -np.pi <= p[2] < np.pi


def test_placement_errors_are_value_errors_with_reasons():
    c = ArenaConfig()
    big = c.model_copy(update={"n_stations": 60})  # skips validation on purpose
    with pytest.raises(StationPlacementError, match="could not place 60 stations") as e:
        place_stations(big, np.random.default_rng(0))
    assert isinstance(e.value, ValueError)
    crowd = c.model_copy(update={"n_robots": 3000})
    st = place_stations(crowd, np.random.default_rng(0))
    with pytest.raises(RobotPlacementError, match="could not place 3000 robots"):
        place_robots(crowd, np.random.default_rng(0), st)
