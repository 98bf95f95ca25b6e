"""Arena snapshots like the paper's Fig. 6, drawn from a scene description.

The only input is the plain scene dict of ``ArenaBatch.scene(a)`` (docs/design.md,
"Scene description"), so this module needs no arena code and works on saved
JSON scenes as well. What is drawn (docs/spec.md §4):

- walls as their stripe segments (black / green), extruded outwards so they
  never hide the floor the robots move on;
- the obstacle boxes in their shades of green;
- power stations in their *current* colour (red, blue or black: docs/spec.md §4
  "Appearance"), with a ring showing supply / max_supply and the number;
- robots as blue discs with a heading tick, the 72-degree view cone (docs/spec.md §4
  "Vision") and the three proximity rays drawn to their hit distance
  (``d = (1 - value) * range``, docs/spec.md §4 "Proximity");
- a scale bar, the tick counter and (when the scene carries them) the scores.

Pixel mapping. With ``ax=None`` a figure is made whose single axes fills it
exactly, so scene coordinates map to image pixels by a fixed affine map:
``col = (x + margin) * px_per_m``, ``row = (height + margin - y) * px_per_m``.
:func:`scene_pixel` computes it and :func:`figure_rgb` reads the rendered
image, which is what the tests use to check colours at known places.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle, Wedge

PX_PER_M = 200.0
"""Default resolution: 200 pixels per metre (a 2 m arena is 400 pixels wide)."""

MARGIN = 0.15
"""Default margin (m) around the arena: room for the walls, counters and scale bar."""

WALL_THICKNESS = 0.04
"""Drawn wall thickness (m); walls in the model are lines (docs/spec.md §4)."""

CONE_LENGTH = 0.35
"""Drawn length (m) of the view cone; the sensor itself sees to the first surface."""

FLOOR = (0.93, 0.93, 0.90)
SUPPLY_COLOR = (1.0, 0.70, 0.0)
SUPPLY_TRACK = (0.75, 0.75, 0.75)
TRAIL_COLOR = (0.25, 0.35, 0.85)

# Drawing order: cone < walls/boxes < trails < rays < stations < robots < text.
# Stations and robots sit above everything translucent so their centres keep
# their true colour (tests read those pixels).
Z_CONE, Z_SOLID, Z_TRAIL, Z_RAY, Z_STATION, Z_ROBOT, Z_TEXT = 1, 2, 2.5, 3, 4, 5, 6


def scene_pixel(
    scene: Mapping[str, Any], x: float, y: float, *, px_per_m: float = PX_PER_M,
    margin: float = MARGIN,
) -> tuple[int, int]:
    """(row, col) of the image pixel that contains scene point (x, y).

    Valid for figures made by :func:`draw_scene` with ``ax=None`` and the same
    ``px_per_m`` and ``margin``; y grows upwards in the scene (docs/spec.md, units) and
    downwards in the image.
    """
    col = (x + margin) * px_per_m
    row = (float(scene["height"]) + margin - y) * px_per_m
    return int(math.floor(row)), int(math.floor(col))


def figure_rgb(fig: Figure) -> np.ndarray:
    """The rendered figure as a uint8 (rows, cols, 3) array (Agg canvas)."""
    if not hasattr(fig.canvas, "buffer_rgba"):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def new_scene_figure(
    width: float, height: float, *, px_per_m: float = PX_PER_M, margin: float = MARGIN,
    dpi: float = 100.0,
) -> Figure:
    """A figure with one frameless axes covering it, limits set to the arena plus margin.

    Built on ``matplotlib.figure.Figure`` directly (no pyplot), so nothing
    accumulates in pyplot's figure list when many snapshots are made.
    """
    w_px = round((width + 2 * margin) * px_per_m)
    h_px = round((height + 2 * margin) * px_per_m)
    fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    _prepare_axes(ax, width, height, margin)
    return fig


def _floor(ax: Any) -> Rectangle | None:
    return next((p for p in ax.patches if p.get_gid() == "floor"), None)


def _prepare_axes(ax: Any, width: float, height: float, margin: float) -> Rectangle:
    ax.set_xlim(-margin, width + margin)
    ax.set_ylim(-margin, height + margin)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.add_patch(Rectangle((-margin, -margin), width + 2 * margin, height + 2 * margin,
                           facecolor="white", edgecolor="none", zorder=0))
    floor = Rectangle((0.0, 0.0), width, height, facecolor=FLOOR, edgecolor="none",
                      zorder=0.5, gid="floor")
    ax.add_patch(floor)
    return floor


def draw_scene(
    scene: Mapping[str, Any],
    ax: Any = None,
    *,
    px_per_m: float = PX_PER_M,
    margin: float = MARGIN,
    show_cones: bool = True,
    show_rays: bool = True,
    show_supply: bool = True,
    show_labels: bool = True,
    show_counters: bool = True,
    trails: Sequence[np.ndarray] | None = None,
    title: str | None = None,
) -> Figure:
    """Draw one scene (docs/spec.md §4, paper Fig. 6) and return its figure.

    ``ax=None`` makes a new figure with the fixed pixel mapping described in
    the module docstring; pass an axes to draw into a figure of your own (e.g.
    a notebook grid), in which case the axes limits are set but the figure size
    is left alone. ``trails`` is one (n, 2) array of past positions per robot.
    The scene may carry extra keys ``scores`` (one value per robot) and
    ``dispensed`` (points dispensed so far); they are shown with the tick.
    """
    width, height = float(scene["width"]), float(scene["height"])
    if ax is None:
        fig = new_scene_figure(width, height, px_per_m=px_per_m, margin=margin)
        ax = fig.axes[0]
        floor = _floor(ax)
    else:
        fig = ax.figure
        floor = _prepare_axes(ax, width, height, margin)

    _draw_walls(ax, scene.get("walls", ()), width, height)
    for box in scene.get("boxes", ()):
        x0, y0, x1, y1 = (float(box[k]) for k in ("x0", "y0", "x1", "y1"))
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=_rgb(box["color"]),
                               edgecolor="none", zorder=Z_SOLID))
    if trails is not None:
        _draw_trails(ax, trails)
    for k, station in enumerate(scene.get("stations", ())):
        _draw_station(ax, k, station, show_supply=show_supply, show_labels=show_labels)
    for i, robot in enumerate(scene.get("robots", ())):
        _draw_robot(ax, i, robot, show_cone=show_cones, show_rays=show_rays,
                    show_label=show_labels, clip=floor)
    _draw_scale_bar(ax, width, margin)
    if show_counters:
        _draw_counters(ax, scene, width, height, margin)
    if title:
        ax.text(width, -margin * 0.45, title, ha="right", va="center", fontsize=8,
                zorder=Z_TEXT)
    return fig


def _rgb(color: Sequence[float]) -> tuple[float, float, float]:
    r, g, b = (float(c) for c in color[:3])
    return (min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0))


def _draw_walls(ax: Any, walls: Sequence[Mapping[str, Any]], width: float, height: float) -> None:
    """Each stripe segment as a band extruded away from the arena centre.

    The model's walls are lines on the boundary; drawing them outside keeps
    robots that touch a wall fully visible.
    """
    cx, cy = width / 2, height / 2
    for wall in walls:
        x0, y0, x1, y1 = (float(wall[k]) for k in ("x0", "y0", "x1", "y1"))
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy)
        if length == 0.0:
            continue
        nx, ny = -dy / length, dx / length
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        if nx * (mx - cx) + ny * (my - cy) < 0:  # make the normal point outwards
            nx, ny = -nx, -ny
        t = WALL_THICKNESS
        corners = [(x0, y0), (x1, y1), (x1 + nx * t, y1 + ny * t), (x0 + nx * t, y0 + ny * t)]
        ax.add_patch(Polygon(corners, closed=True, facecolor=_rgb(wall["color"]),
                             edgecolor="none", zorder=Z_SOLID))


def _draw_trails(ax: Any, trails: Sequence[np.ndarray]) -> None:
    for trail in trails:
        pts = np.asarray(trail, dtype=float).reshape(-1, 2)
        if len(pts) < 2:
            continue
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        # older segments fade out, so direction of travel is readable
        alpha = np.linspace(0.1, 0.8, len(segs))
        colors = np.column_stack([np.tile(TRAIL_COLOR, (len(segs), 1)), alpha])
        ax.add_collection(LineCollection(segs, colors=colors, linewidths=1.2, zorder=Z_TRAIL))


def _draw_station(ax: Any, k: int, station: Mapping[str, Any], *, show_supply: bool,
                  show_labels: bool) -> None:
    x, y, r = float(station["x"]), float(station["y"]), float(station["radius"])
    ax.add_patch(Circle((x, y), r, facecolor=_rgb(station["color"]), edgecolor=(0.3, 0.3, 0.3),
                        linewidth=0.6, zorder=Z_STATION))
    if not show_supply:
        return
    supply = float(station.get("supply", 0))
    max_supply = float(station.get("max_supply", 20)) or 1.0
    frac = min(max(supply / max_supply, 0.0), 1.0)
    ring_r, ring_w = r * 1.45, r * 0.3
    ax.add_patch(Wedge((x, y), ring_r, 0, 360, width=ring_w, facecolor=SUPPLY_TRACK,
                       edgecolor="none", zorder=Z_STATION))
    if frac > 0:  # the filled share of the ring, clockwise from 12 o'clock
        ax.add_patch(Wedge((x, y), ring_r, 90 - 360 * frac, 90, width=ring_w,
                           facecolor=SUPPLY_COLOR, edgecolor="none", zorder=Z_STATION))
    if show_labels:
        label = f"{supply:g}" if station.get("occupant") is None else f"{supply:g}*"
        ax.text(x + ring_r * 0.8, y + ring_r * 0.8, label, fontsize=6, ha="left", va="bottom",
                color=(0.2, 0.2, 0.2), zorder=Z_TEXT)


def _draw_robot(ax: Any, i: int, robot: Mapping[str, Any], *, show_cone: bool, show_rays: bool,
                show_label: bool, clip: Rectangle | None = None) -> None:
    x, y, r = float(robot["x"]), float(robot["y"]), float(robot["radius"])
    heading = float(robot["heading"])
    color = _rgb(robot.get("color", (0.0, 0.0, 1.0)))
    if show_cone:
        fov = float(robot.get("fov", math.radians(72.0)))
        deg = math.degrees(heading)
        half = math.degrees(fov) / 2
        cone = Wedge((x, y), CONE_LENGTH, deg - half, deg + half,
                     facecolor=(1.0, 0.85, 0.2, 0.22), edgecolor=(0.8, 0.6, 0.0, 0.6),
                     linewidth=0.5, zorder=Z_CONE)
        ax.add_patch(cone)
        if clip is not None:  # the cone shows what the robot sees: nothing beyond the walls
            cone.set_clip_path(clip)
    if show_rays:
        _draw_rays(ax, robot, x, y, r, heading)
    ax.add_patch(Circle((x, y), r, facecolor=color, edgecolor="none", zorder=Z_ROBOT))
    # heading tick from 40 % of the radius outwards: leaves the centre pixel blue
    hx, hy = math.cos(heading), math.sin(heading)
    ax.plot([x + 0.4 * r * hx, x + 1.0 * r * hx], [y + 0.4 * r * hy, y + 1.0 * r * hy],
            color="white", linewidth=1.2, solid_capstyle="butt", zorder=Z_ROBOT + 0.1)
    if show_label:
        ax.text(x - r * 1.2, y - r * 1.2, str(i), fontsize=6, ha="right", va="top",
                color=(0.0, 0.0, 0.5), zorder=Z_TEXT)


def _draw_rays(ax: Any, robot: Mapping[str, Any], x: float, y: float, r: float,
               heading: float) -> None:
    """The proximity rays from the rim; with sensor values, drawn to the hit point."""
    angles = robot.get("proximity_angles") or [math.radians(a) for a in (24.0, 0.0, -24.0)]
    reach = float(robot.get("proximity_range", 0.1))
    sensors = robot.get("sensors")
    values = list(sensors[-len(angles):]) if sensors is not None and len(sensors) >= len(angles) \
        else [0.0] * len(angles)
    segs, colors, hits = [], [], []
    for angle, value in zip(angles, values, strict=True):
        a = heading + float(angle)
        ux, uy = math.cos(a), math.sin(a)
        sx, sy = x + r * ux, y + r * uy
        v = min(max(float(value), 0.0), 1.0)
        d = (1.0 - v) * reach if v > 0 else reach
        segs.append([(sx, sy), (sx + d * ux, sy + d * uy)])
        colors.append((0.85, 0.1, 0.1, 0.9) if v > 0 else (0.3, 0.3, 0.3, 0.6))
        if v > 0:
            hits.append((sx + d * ux, sy + d * uy))
    ax.add_collection(LineCollection(segs, colors=colors, linewidths=0.7, zorder=Z_RAY))
    if hits:
        hx, hy = zip(*hits, strict=True)
        ax.scatter(hx, hy, s=3, color=(0.85, 0.1, 0.1), zorder=Z_RAY, linewidths=0)


def _draw_scale_bar(ax: Any, width: float, margin: float) -> None:
    """A bar in the bottom margin, 0.5 m for arenas of 1 m or more."""
    length = 0.5 if width >= 1.0 else 0.1
    y = -margin * 0.45
    ax.plot([0.0, length], [y, y], color="black", linewidth=2, solid_capstyle="butt",
            zorder=Z_TEXT)
    for xe in (0.0, length):
        ax.plot([xe, xe], [y - 0.012, y + 0.012], color="black", linewidth=1, zorder=Z_TEXT)
    ax.text(length + 0.03, y, f"{length:g} m", fontsize=7, va="center", ha="left",
            zorder=Z_TEXT)


def format_counters(scene: Mapping[str, Any]) -> tuple[str, str]:
    """The tick text and the score text shown above the arena.

    50 ticks = 1 simulated second (docs/spec.md, units).
    """
    tick = int(scene.get("tick", 0))
    left = f"tick {tick:,} ({tick / 50:,.1f} s)"
    parts = []
    scores = scene.get("scores")
    if scores is not None:
        parts.append("scores " + " ".join(f"{float(s):g}" for s in scores))
    if scene.get("dispensed") is not None:
        parts.append(f"dispensed {float(scene['dispensed']):g}")
    return left, "  |  ".join(parts)


def _draw_counters(ax: Any, scene: Mapping[str, Any], width: float, height: float,
                   margin: float) -> None:
    left, right = format_counters(scene)
    y = height + margin * 0.55
    ax.text(0.0, y, left, fontsize=7.5, ha="left", va="center", zorder=Z_TEXT)
    if right:
        ax.text(width, y, right, fontsize=7, ha="right", va="center", zorder=Z_TEXT)
