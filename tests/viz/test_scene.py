"""Snapshots put the expected colours at the expected pixels (docs/spec.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from swarmevo.viz.scene import MARGIN, PX_PER_M, draw_scene, figure_rgb, scene_pixel
from tests.viz.scenes import BLACK, BLUE, RED, make_scene, robot, station


def color_at(img: np.ndarray, scene: dict, x: float, y: float) -> np.ndarray:
    return img[scene_pixel(scene, x, y)].astype(int)


def close(a, b, tol=12) -> bool:
    return bool(np.all(np.abs(np.asarray(a, int) - np.asarray(b, int)) <= tol))


@pytest.fixture(scope="module")
def rendered():
    scene = make_scene(
        tick=250,
        stations=[station(1.0, 1.0, RED), station(1.5, 1.5, BLUE, supply=7, mode="blue_blinking"),
                  station(0.25, 0.25, BLACK, supply=0)],
        robots=[robot(0.3, 1.6, heading=0.5, sensors=[0.0] * 9 + [0.5, 0.0, 0.0]),
                robot(1.8, 0.2, heading=2.0)],
    )
    scene["scores"], scene["dispensed"] = [1, 0], 1
    fig = draw_scene(scene)
    return scene, fig, figure_rgb(fig)


def test_image_size_follows_the_fixed_mapping(rendered):
    scene, fig, img = rendered
    side = round((2.0 + 2 * MARGIN) * PX_PER_M)
    assert isinstance(fig, Figure)
    assert img.shape == (side, side, 3)
    # the axes fills the figure exactly, so data -> pixel is the documented affine map
    ax = fig.axes[0]
    col, row_from_bottom = ax.transData.transform((1.0, 1.0))
    r, c = scene_pixel(scene, 1.0, 1.0)
    assert abs(col - c) <= 1 and abs((side - row_from_bottom) - r) <= 1


def test_robot_centres_are_blue(rendered):
    scene, _, img = rendered
    for rb in scene["robots"]:
        assert close(color_at(img, scene, rb["x"], rb["y"]), (0, 0, 255))


def test_station_centres_show_their_current_colour(rendered):
    scene, _, img = rendered
    expected = [(255, 0, 0), (0, 0, 255), (0, 0, 0)]
    for st, rgb in zip(scene["stations"], expected, strict=True):
        assert close(color_at(img, scene, st["x"], st["y"]), rgb)


def test_wall_stripes_are_black_then_green_outside_the_floor(rendered):
    scene, _, img = rendered
    # bottom wall, drawn just below y = 0: stripe 0 (0..0.25 m) black, stripe 1 green
    assert close(color_at(img, scene, 0.12, -0.02), (0, 0, 0))
    assert close(color_at(img, scene, 0.37, -0.02), (0, 255, 0))
    # every stripe in the scene shows its own colour in the middle of its band
    for wall in scene["walls"]:
        mx, my = (wall["x0"] + wall["x1"]) / 2, (wall["y0"] + wall["y1"]) / 2
        ox = -0.02 if mx < 1e-9 else (0.02 if mx > 2 - 1e-9 else 0.0)
        oy = -0.02 if my < 1e-9 else (0.02 if my > 2 - 1e-9 else 0.0)
        want = np.array(wall["color"]) * 255
        assert close(color_at(img, scene, mx + ox, my + oy), want), wall


def test_boxes_in_their_shades(rendered):
    scene, _, img = rendered
    for box in scene["boxes"]:
        cx, cy = (box["x0"] + box["x1"]) / 2, (box["y0"] + box["y1"]) / 2
        assert close(color_at(img, scene, cx, cy), np.array(box["color"]) * 255, tol=3)


def test_view_cone_and_rays_are_drawn(rendered):
    scene, _, img = rendered
    floor = color_at(img, scene, 1.0, 0.2)
    rb = scene["robots"][0]
    # a point 0.2 m ahead of robot 0 lies in its 72-degree view cone: tinted, not floor
    ahead = (rb["x"] + 0.2 * math.cos(rb["heading"]), rb["y"] + 0.2 * math.sin(rb["heading"]))
    assert not close(color_at(img, scene, *ahead), floor, tol=4)
    # a point 0.2 m behind it is plain floor
    behind = (rb["x"] - 0.2 * math.cos(rb["heading"]), rb["y"] - 0.2 * math.sin(rb["heading"]))
    assert close(color_at(img, scene, *behind), floor, tol=2)


def test_drawing_into_a_given_axes_returns_its_figure():
    fig = Figure()
    ax = fig.add_subplot(1, 2, 1)
    assert draw_scene(make_scene(), ax, show_rays=False) is fig
    assert ax.get_xlim() == (-MARGIN, 2.0 + MARGIN)
