"""Scene description of one arena: plain, JSON-serialisable data (docs/design.md).

For rendering (``swarmevo.viz``) and for checks. Besides the keys fixed in
docs/design.md the scene carries ``scores`` (points per robot since the last
reset) and ``dispensed`` (points of the arena since tick 0).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from swarmevo.arena.layout import wall_segments
from swarmevo.arena.schedule import MODES
from swarmevo.arena.stations import station_color_code


class Arenas(Protocol):
    """What a scene reads of a batch of arenas (:class:`~swarmevo.arena.batch.ArenaBatch`
    has it): the scene depends on these names only, not on the batch's module."""

    n_arenas: int
    n_robots: int
    n_stations: int
    config: Any

    @property
    def tick(self) -> int: ...
    def array(self, name: str) -> np.ndarray: ...
    def observations(self) -> np.ndarray: ...
    @property
    def dispensed(self) -> np.ndarray: ...


def _rgb(row) -> list[float]:
    return [float(v) for v in row]


def scene(batch: Arenas, a: int) -> dict:
    """The scene of arena ``a`` of ``batch`` at its current tick (docs/spec.md §4)."""
    if not 0 <= a < batch.n_arenas:
        raise IndexError(f"arena {a} out of range [0, {batch.n_arenas})")
    c = batch.config
    t = batch.tick
    segs, seg_cols = wall_segments(c)
    pose = batch.array("pose")[a]
    stations = batch.array("stations")[a]
    supply = batch.array("supply")[a]
    occupant = batch.array("occupant")[a]
    mode = batch.array("mode")[a]
    phase = batch.array("phase")[a]
    scores = batch.array("score")[a]
    sensors = batch.observations()[a]
    palette = (c.black, c.red, c.blue)
    return {
        "width": float(c.width),
        "height": float(c.height),
        "tick": int(t),
        "walls": [{"x0": float(s[0]), "y0": float(s[1]), "x1": float(s[2]), "y1": float(s[3]),
                   "color": _rgb(col)} for s, col in zip(segs, seg_cols, strict=True)],
        "boxes": [{"x0": b.x, "y0": b.y, "x1": b.x + b.width, "y1": b.y + b.height,
                   "color": _rgb(b.color)} for b in c.boxes],
        "stations": [{
            "x": float(stations[s, 0]), "y": float(stations[s, 1]),
            "radius": float(c.station_radius), "supply": int(supply[s]),
            "max_supply": int(c.max_supply), "mode": MODES[int(mode[s])],
            "color": _rgb(palette[station_color_code(
                int(mode[s]), int(phase[s]), int(supply[s]), t, c.blink_period,
                c.blink_black_ticks)]),
            "occupant": None if occupant[s] < 0 else int(occupant[s]),
        } for s in range(batch.n_stations)],
        "robots": [{
            "x": float(pose[r, 0]), "y": float(pose[r, 1]), "heading": float(pose[r, 2]),
            "radius": float(c.robot_radius), "color": _rgb(c.robot_color),
            "fov": float(c.vision_fov), "proximity_angles": list(c.proximity_angles),
            "proximity_range": float(c.proximity_range), "sensors": _rgb(sensors[r]),
        } for r in range(batch.n_robots)],
        "scores": [int(v) for v in scores],
        "dispensed": int(batch.dispensed[a]),
    }
