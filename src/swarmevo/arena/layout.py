"""Static arena geometry and random placement (docs/spec.md §4 table and "start").

The walls are the four sides of the arena, cut into stripe segments; boxes are
axis-aligned rectangles. Stations and robots are placed by rejection sampling
from a NumPy Generator (one per arena, from its SeedSequence), with a bounded
number of attempts so that an impossible setup fails with a clear message
instead of looping.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from swarmevo.errors import UsageError

if TYPE_CHECKING:
    from swarmevo.arena.config import ArenaConfig

# Restarts of the whole sequential placement before giving up; each restart
# draws up to ``config.placement_attempts`` candidates per item.
_RESTARTS = 20
_CANDIDATES_PER_DRAW = 64
# above this many boxes placement hashes them by cells (:class:`_Boxes`)
_HASHED_BOXES = 16


class LayoutError(UsageError):
    """An arena setup that cannot be realised."""


class StationPlacementError(LayoutError):
    """The stations do not fit with the required spacing and clearance."""


class RobotPlacementError(LayoutError):
    """The robots do not fit with the required start clearance."""


def wall_segments(config: ArenaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Stripe segments of the walls: ``(segs[n, 4] = x0, y0, x1, y1, colors[n, 3])``.

    docs/spec.md §4: stripes of ``stripe_length`` measured along the perimeter
    counter-clockwise from the lower-left corner, the first black. A stripe
    that runs round a corner becomes one segment on each side.
    """
    w, h, L = config.width, config.height, config.stripe_length
    corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h), (0.0, 0.0)]
    segs, cols = [], []
    s0 = 0.0  # perimeter position of the start of the current side
    for k in range(4):
        (ax, ay), (bx, by) = corners[k], corners[k + 1]
        side = abs(bx - ax) + abs(by - ay)
        ux, uy = (bx - ax) / side, (by - ay) / side
        # stripe boundaries inside this side, in perimeter coordinates
        first = int(np.floor(s0 / L + 1e-9))
        pos = s0
        stripe = first
        while pos < s0 + side - 1e-12:
            nxt = min((stripe + 1) * L, s0 + side)
            if nxt - pos > 1e-12:
                t0, t1 = pos - s0, nxt - s0
                segs.append((ax + ux * t0, ay + uy * t0, ax + ux * t1, ay + uy * t1))
                cols.append(config.stripe_colors[stripe % 2])
            pos = nxt
            stripe += 1
        s0 += side
    return np.array(segs, dtype=np.float64), np.array(cols, dtype=np.float64)


def box_arrays(config: ArenaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Boxes as ``(rects[n, 4] = x0, y0, x1, y1, colors[n, 3])``."""
    rects = np.array(
        [(b.x, b.y, b.x + b.width, b.y + b.height) for b in config.boxes], dtype=np.float64
    ).reshape(-1, 4)
    cols = np.array([b.color for b in config.boxes], dtype=np.float64).reshape(-1, 3)
    return rects, cols


def _box_distance(px: np.ndarray, py: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest box (0 inside), shape (n_points,)."""
    if len(rects) == 0:
        return np.full(px.shape, np.inf)
    dx = np.maximum(np.maximum(rects[None, :, 0] - px[:, None], 0.0), px[:, None] - rects[None, :, 2])
    dy = np.maximum(np.maximum(rects[None, :, 1] - py[:, None], 0.0), py[:, None] - rects[None, :, 3])
    return np.sqrt(dx * dx + dy * dy).min(axis=1)


def _place_discs(
    rng: np.random.Generator,
    n: int,
    margin: float,
    config: ArenaConfig,
    box_gap: float,
    others: np.ndarray,
    other_gap: float,
    self_gap: float,
) -> np.ndarray | None:
    """Sequentially place ``n`` centres; None when some item found no spot.

    ``margin``: least distance of a centre from the walls; ``box_gap``: from
    any box; ``other_gap``: from the fixed centres ``others``; ``self_gap``:
    between the new centres.
    """
    rects, _ = box_arrays(config)
    lo_x, hi_x = margin, config.width - margin
    lo_y, hi_y = margin, config.height - margin
    if lo_x > hi_x or lo_y > hi_y:
        return None
    # The candidates are drawn as always (64 at a time) and the first that keeps its
    # gaps is taken; they are tested one by one against the centres near them (a
    # hash of cells of the largest gap), which decides exactly what testing every
    # centre would: a centre farther than a cell away keeps any gap.
    near = _Near(max(other_gap, self_gap))
    # Many boxes (a large arena) are hashed too: the distance to every box per
    # candidate made placement O(N x boxes), 44 s at 2,933 robots.
    boxes = _Boxes(rects, box_gap) if len(rects) > _HASHED_BOXES else None
    for x, y in np.asarray(others, dtype=np.float64).reshape(-1, 2):
        near.add(float(x), float(y), other_gap)
    placed = np.empty((n, 2))
    for i in range(n):
        found = False
        tried = 0
        while tried < config.placement_attempts and not found:
            m = min(_CANDIDATES_PER_DRAW, config.placement_attempts - tried)
            tried += m
            cx = rng.uniform(lo_x, hi_x, m)
            cy = rng.uniform(lo_y, hi_y, m)
            if boxes is None:
                candidates = np.flatnonzero(_box_distance(cx, cy, rects) >= box_gap)
            else:  # tested lazily, in the same order: the first that keeps every gap
                candidates = range(m)
            for k in candidates:
                x, y = float(cx[k]), float(cy[k])
                if (boxes is None or boxes.clear(x, y)) and near.keeps_gaps(x, y):
                    placed[i] = (cx[k], cy[k])
                    near.add(x, y, self_gap)
                    found = True
                    break
        if not found:
            return None
    return placed


class _Boxes:
    """Boxes hashed by cells: each box is listed in every cell that its rectangle
    grown by ``gap`` overlaps. A point closer than ``gap`` to a box lies in that
    grown rectangle, so testing the boxes of the point's cell decides exactly what
    :func:`_box_distance` over every box does, with the same arithmetic per box."""

    def __init__(self, rects: np.ndarray, gap: float) -> None:
        self.gap = gap
        self.rects = [tuple(float(v) for v in r) for r in rects]
        side = float(np.median(np.maximum(rects[:, 2] - rects[:, 0], rects[:, 3] - rects[:, 1])))
        self.cell = max(side + 2.0 * gap, 1e-3)
        self.cells: dict[tuple[int, int], list[int]] = {}
        for b, (x0, y0, x1, y1) in enumerate(self.rects):
            for i in range(int((x0 - gap) // self.cell), int((x1 + gap) // self.cell) + 1):
                for j in range(int((y0 - gap) // self.cell), int((y1 + gap) // self.cell) + 1):
                    self.cells.setdefault((i, j), []).append(b)

    def clear(self, x: float, y: float) -> bool:
        """The point is at least ``gap`` from every box."""
        for b in self.cells.get((int(x // self.cell), int(y // self.cell)), ()):
            x0, y0, x1, y1 = self.rects[b]
            dx = max(max(x0 - x, 0.0), x - x1)
            dy = max(max(y0 - y, 0.0), y - y1)
            if not math.sqrt(dx * dx + dy * dy) >= self.gap:
                return False
        return True


class _Near:
    """Centres with the gap each must keep from a new one, hashed by cells of side
    ``cell`` (the largest gap)."""

    def __init__(self, cell: float) -> None:
        self.cell = cell if cell > 0.0 else 1.0
        self.cells: dict[tuple[int, int], list[tuple[float, float, float]]] = {}

    def add(self, x: float, y: float, gap: float) -> None:
        key = (int(x // self.cell), int(y // self.cell))
        self.cells.setdefault(key, []).append((x, y, gap))

    def keeps_gaps(self, x: float, y: float) -> bool:
        i, j = int(x // self.cell), int(y // self.cell)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for px, py, gap in self.cells.get((i + di, j + dj), ()):
                    dx = x - px
                    dy = y - py
                    if not dx * dx + dy * dy >= gap * gap:
                        return False
        return True


def station_gaps(config: ArenaConfig) -> tuple[float, float]:
    """``(margin, spacing)`` of a station centre (docs/spec.md §4.1): its least
    distance from the walls and from any box (radius + ``station_clearance``),
    and from another station's centre (``station_min_spacing``, never overlapping)."""
    r = config.station_radius
    return r + config.station_clearance, max(config.station_min_spacing, 2 * r)


def station_spot_problem(config: ArenaConfig, x: float, y: float,
                         others: dict[int, tuple[float, float]]) -> str | None:
    """Why a station centred at ``(x, y)`` breaks the placement rules of
    :func:`place_stations` (walls, boxes, the stations ``others``: index -> centre),
    or None when it may stand there."""
    margin, spacing = station_gaps(config)
    if not (margin <= x <= config.width - margin and margin <= y <= config.height - margin):
        return (f"a centre must lie {margin:g} m clear of the walls, x in [{margin:g}, "
                f"{config.width - margin:g}] and y in [{margin:g}, {config.height - margin:g}]")
    rects, _ = box_arrays(config)
    for b, rect in enumerate(rects):
        d = float(_box_distance(np.array([x]), np.array([y]), rect[None])[0])
        if d < margin:
            return f"it would be {d:.3g} m from box {b}, at least {margin:g} m needed"
    for o, (ox, oy) in sorted(others.items()):
        d2 = (x - ox) ** 2 + (y - oy) ** 2
        if d2 < spacing * spacing:
            return (f"it would be {d2 ** 0.5:.3g} m from station {o} at ({ox:g}, {oy:g}), "
                    f"centres at least {spacing:g} m apart")
    return None


def place_stations(config: ArenaConfig, rng: np.random.Generator) -> np.ndarray:
    """Random station centres ``(n_stations, 2)`` (docs/spec.md §4.1).

    Centres at least ``station_min_spacing`` apart (and never overlapping),
    every station at least ``station_clearance`` clear of walls and boxes.
    """
    r = config.station_radius
    gap = config.station_clearance
    margin, spacing = station_gaps(config)
    for _ in range(_RESTARTS):
        out = _place_discs(rng, config.n_stations, margin, config, margin,
                           np.empty((0, 2)), 0.0, spacing)
        if out is not None:
            return out
    raise StationPlacementError(
        f"could not place {config.n_stations} stations of radius {r} m, centres "
        f"{spacing} m apart and {gap} m clear of walls and boxes, in a "
        f"{config.width} x {config.height} m arena with {len(config.boxes)} boxes "
        f"({_RESTARTS} restarts x {config.placement_attempts} attempts per station); "
        "use fewer or smaller stations, less spacing or clearance, or a larger arena"
    )


def place_robots(
    config: ArenaConfig, rng: np.random.Generator, stations: np.ndarray
) -> np.ndarray:
    """Random robot poses ``(n_robots, 3) = x, y, heading`` (docs/spec.md §4.1).

    Every robot at least ``robot_start_clearance`` clear of walls, boxes,
    stations and the other robots and, with ``start_outside_charge_range``,
    outside every station's charging range (docs/spec.md §4.1); headings
    uniform in [-pi, pi).
    """
    r = config.robot_radius
    c = config.robot_start_clearance
    station_gap = config.station_radius + r + c
    if config.start_outside_charge_range:
        # charging needs distance <= charge_range: start strictly beyond it
        station_gap = max(station_gap, config.charge_range * (1.0 + 1e-9))
    for _ in range(_RESTARTS):
        out = _place_discs(rng, config.n_robots, r + c, config, r + c, stations,
                           station_gap, 2 * r + c)
        if out is not None:
            heading = rng.uniform(-np.pi, np.pi, config.n_robots)
            return np.column_stack([out, heading])
    raise RobotPlacementError(
        f"could not place {config.n_robots} robots of radius {r} m, {c} m clear of "
        f"everything, in a {config.width} x {config.height} m arena with "
        f"{config.n_stations} stations and {len(config.boxes)} boxes "
        f"({_RESTARTS} restarts x {config.placement_attempts} attempts per robot)"
    )


def check_feasible(config: ArenaConfig) -> None:
    """Raise a :class:`LayoutError` when stations or robots cannot be placed.

    Tries a placement with a fixed seed; a setup that passes here can still
    fail for some unlucky replicate seed only when it is barely feasible.
    """
    rng = np.random.default_rng(np.random.SeedSequence(0))
    stations = place_stations(config, rng)
    place_robots(config, rng, stations)
