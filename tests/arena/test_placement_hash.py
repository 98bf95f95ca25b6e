"""Placement tests a candidate only against the centres near it (arena/layout.py):
the same centres as testing every centre, draw for draw (docs/spec.md §4.1)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.arena import layout
from swarmevo.arena.config import ArenaConfig


def _every_centre(rng, n, margin, config, box_gap, others, other_gap, self_gap):
    """The placement that tests every candidate against every centre (the reference)."""
    rects, _ = layout.box_arrays(config)
    lo_x, hi_x = margin, config.width - margin
    lo_y, hi_y = margin, config.height - margin
    if lo_x > hi_x or lo_y > hi_y:
        return None
    placed = np.empty((n, 2))
    for i in range(n):
        found = False
        tried = 0
        while tried < config.placement_attempts and not found:
            m = min(64, config.placement_attempts - tried)
            tried += m
            cx = rng.uniform(lo_x, hi_x, m)
            cy = rng.uniform(lo_y, hi_y, m)
            ok = layout._box_distance(cx, cy, rects) >= box_gap
            for pts, gap in ((others, other_gap), (placed[:i], self_gap)):
                if len(pts):
                    d2 = (cx[:, None] - pts[None, :, 0]) ** 2 + (cy[:, None] - pts[None, :, 1]) ** 2
                    ok &= (d2 >= gap * gap).all(axis=1)
            hits = np.flatnonzero(ok)
            if len(hits):
                placed[i] = (cx[hits[0]], cy[hits[0]])
                found = True
        if not found:
            return None
    return placed


@pytest.mark.parametrize("settings", [
    {}, {"n_stations": 30}, {"n_robots": 40, "n_stations": 20},
    {"start_outside_charge_range": False}, {"scale_to_robots": 64},
    {"n_robots": 60, "robot_start_clearance": 0.0, "station_min_spacing": 0.0},
    {"scale_to_robots": 400},  # 300 boxes: hashed by cells too
    {"scale_to_robots": 400, "station_clearance": 0.0, "robot_start_clearance": 0.0},
])
def test_hashed_placement_is_the_placement_against_every_centre(monkeypatch, settings):
    config = ArenaConfig(**settings)
    for seed in range(4):
        fast = layout.place_robots(config, np.random.default_rng(seed),
                                   layout.place_stations(config, np.random.default_rng(seed)))
        monkeypatch.setattr(layout, "_place_discs", _every_centre)
        slow = layout.place_robots(config, np.random.default_rng(seed),
                                   layout.place_stations(config, np.random.default_rng(seed)))
        monkeypatch.undo()
        assert fast.tobytes() == slow.tobytes()
