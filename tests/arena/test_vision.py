"""Exact vision sensor against the brute-force reference and hand-checked cases (docs/spec.md §4.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmevo.arena.vision import fast_atan, vision, vision_bins, vision_scratch_size
from tests.arena.reference import random_scene, ref_pixels, scene_args

FOV = math.radians(72.0)
BLACK_GREEN = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _run(scene, x, y, h, self_idx, n_bins=9):
    out = np.full(3 * n_bins, -7.0)
    scratch = np.zeros(vision_scratch_size(len(scene["discs"]), len(scene["boxes"])))
    vision_bins(x, y, h, self_idx, *scene_args(scene), FOV, n_bins, out, scratch)
    return out


def _empty(width=2.0, height=2.0, stripe_len=0.25, wall_col=BLACK_GREEN):
    return {"width": width, "height": height, "stripe_len": stripe_len, "wall_col": wall_col,
            "boxes": np.zeros((0, 4)), "box_col": np.zeros((0, 3)),
            "discs": np.zeros((0, 3)), "disc_col": np.zeros((0, 3))}


def test_matches_dense_reference_on_random_scenes():
    """Random arenas, boxes, stations, robots next to things, in corners, aimed at pixel edges."""
    worst = 0.0
    views = 0
    for seed in range(60):
        scene, robots, headings = random_scene(np.random.default_rng(seed))
        for i, h in zip(robots, headings, strict=True):
            x, y, _ = scene["discs"][i]
            got = _run(scene, x, y, h, i)
            ref = ref_pixels(scene, x, y, h, i).reshape(-1)
            worst = max(worst, float(np.abs(got - ref).max()))
            views += 1
    assert views > 150
    # docs/spec.md §4.6 allows 0.02; the reference's own sampling error is ~1e-3 at most
    assert worst < 3e-3, worst


def test_more_candidates_than_bits_of_a_word_match_the_reference():
    """Over 64 candidates in view the sweep scans their states instead of a word of
    bits (see test_vision_bits): still exact against the brute-force reference."""
    rng = np.random.default_rng(4)
    scene = _empty()
    rows = [[0.1, 1.0, 0.03]]  # the observer, row 0; then discs in front, none overlapping
    while len(rows) < 91:
        a, d, r = rng.uniform(-0.6, 0.6), rng.uniform(0.2, 1.5), rng.uniform(0.005, 0.03)
        x, y = 0.1 + d * np.cos(a), 1.0 + d * np.sin(a)
        if all(np.hypot(x - u, y - v) > r + w + 1e-3 for u, v, w in rows):
            rows.append([x, y, r])
    discs = np.array(rows)
    n = len(rows) - 1
    scene["discs"] = discs
    scene["disc_col"] = rng.random((n + 1, 3))
    x, y = 0.1, 1.0
    fx, fy = discs[1:, 0] - x, discs[1:, 1] - y
    in_view = (fx > 0) & (np.abs(np.arctan2(fy, fx)) < 0.5 * FOV - 0.05)
    assert in_view.sum() > 64
    got = _run(scene, x, y, 0.0, 0)
    # exact: the error is the reference's sampling error, shrinking with more rays
    errs = [np.abs(got - ref_pixels(scene, x, y, 0.0, 0, rays=r).reshape(-1)).max()
            for r in (4000, 40000)]
    assert errs[1] < 3e-3 and errs[1] < 0.3 * errs[0], errs


def test_error_shrinks_with_denser_reference():
    """The compiled result is exact: a 20x denser reference agrees 20x better."""
    for seed in (3, 11):
        scene, robots, headings = random_scene(np.random.default_rng(seed))
        i, h = robots[0], headings[0]
        x, y, _ = scene["discs"][i]
        got = _run(scene, x, y, h, i)
        ref = ref_pixels(scene, x, y, h, i, rays=20000).reshape(-1)
        assert np.abs(got - ref).max() < 2e-4


def test_groups_are_pixel_thirds():
    scene, robots, headings = random_scene(np.random.default_rng(5))
    scratch = np.zeros(vision_scratch_size(len(scene["discs"]), len(scene["boxes"])))
    for i, h in zip(robots, headings, strict=True):
        x, y, _ = scene["discs"][i]
        pix = _run(scene, x, y, h, i).reshape(3, 3, 3).mean(axis=1).reshape(-1)
        out = np.zeros(9)
        vision(x, y, h, i, *scene_args(scene), FOV, out, scratch)
        np.testing.assert_allclose(out, pix, atol=1e-12)


def test_wall_square_on_known_stripe_fractions():
    """Facing the bottom wall at distance 1 from x = 1 (a stripe edge): heading -90 deg.

    The robot's left is +x. Stripe k covers [0.25k, 0.25k+0.25), odd k green.
    Middle group: x in 1 -+ tan(12 deg) (< 0.25): half black, half green.
    Left group (+12..+36 deg): x = 1 + tan(a): green on [1.25, 1.5).
    """
    out = _run(_empty(), 1.0, 1.0, -math.pi / 2, -1, n_bins=3).reshape(3, 3)
    g = math.radians(24.0)
    green_left = (math.atan(0.5) - math.atan(0.25)) / g
    # right group: x = 1 - tan(a) in [0.27, 0.79]: green on [0.75, 1) and [0.25, 0.5)
    green_right = (math.atan(0.25) - math.radians(12.0)
                   + math.radians(36.0) - math.atan(0.5)) / g
    np.testing.assert_allclose(out[:, 1], [green_left, 0.5, green_right], atol=1e-13)
    np.testing.assert_allclose(out[:, [0, 2]], 0.0, atol=0)


def test_disc_centred_in_middle_pixel_covers_known_angle():
    """A red disc of angular radius 3 deg dead ahead, uniform grey walls: pixel 5 is 6/8 red."""
    grey = np.array([[0.2, 0.2, 0.2]])
    scene = _empty(wall_col=grey)
    d = 0.5
    scene["discs"] = np.array([[1.0 + d, 1.0, d * math.sin(math.radians(3.0))]])
    scene["disc_col"] = np.array([[1.0, 0.0, 0.0]])
    pix = _run(scene, 1.0, 1.0, 0.0, -1).reshape(9, 3)
    np.testing.assert_allclose(pix[4], 0.75 * np.array([1, 0, 0]) + 0.25 * 0.2, atol=1e-13)
    np.testing.assert_allclose(np.delete(pix, 4, axis=0), 0.2, atol=1e-13)
    mid = _run(scene, 1.0, 1.0, 0.0, -1, n_bins=3).reshape(3, 3)[1]
    np.testing.assert_allclose(mid, 0.25 * np.array([1, 0, 0]) + 0.75 * 0.2, atol=1e-13)


def test_station_colour_change_changes_exactly_the_pixels_that_see_it():
    for seed in range(20):
        scene, robots, headings = random_scene(np.random.default_rng(100 + seed))
        stations = [k for k in range(len(scene["discs"])) if k not in robots]
        if not stations:
            continue
        s = stations[0]
        i, h = robots[0], headings[0]
        x, y, _ = scene["discs"][i]
        before = _run(scene, x, y, h, i).reshape(9, 3)
        changed = dict(scene, disc_col=scene["disc_col"].copy())
        changed["disc_col"][s] = 1.0 - scene["disc_col"][s]
        after = _run(changed, x, y, h, i).reshape(9, 3)
        # the fraction of each pixel showing the station, from the reference's hit test
        white = dict(scene, disc_col=np.zeros_like(scene["disc_col"]),
                     box_col=np.zeros_like(scene["box_col"]),
                     wall_col=np.zeros_like(scene["wall_col"]))
        white["disc_col"][s] = 1.0
        seen = ref_pixels(white, x, y, h, i)[:, 0]
        expect = seen[:, None] * (changed["disc_col"][s] - scene["disc_col"][s])
        np.testing.assert_allclose(after - before, expect, atol=2e-3)
        unseen = seen == 0.0
        assert np.array_equal(after[unseen], before[unseen])  # bit for bit


def test_uniform_colour_everywhere_gives_that_colour():
    for seed in range(10):
        scene, robots, headings = random_scene(np.random.default_rng(200 + seed))
        c = np.array([0.3, 0.6, 0.9])
        flat = dict(scene, wall_col=np.tile(c, (2, 1)),
                    box_col=np.tile(c, (len(scene["boxes"]), 1)),
                    disc_col=np.tile(c, (len(scene["discs"]), 1)))
        for i, h in zip(robots, headings, strict=True):
            x, y, _ = scene["discs"][i]
            np.testing.assert_allclose(_run(flat, x, y, h, i).reshape(9, 3), np.tile(c, (9, 1)),
                                       atol=1e-12)


def test_scratch_too_short_is_refused():
    scene = _empty()
    with pytest.raises(ValueError, match="scratch"):
        vision(1.0, 1.0, 0.0, -1, *scene_args(scene), FOV, np.zeros(9), np.zeros(3))


def test_fast_atan_matches_math_atan():
    xs = np.concatenate([np.linspace(-30, 30, 20001), np.geomspace(1e-12, 1e8, 2000)])
    for x in xs:
        assert abs(fast_atan(x) - math.atan(x)) <= 4.5e-16
        assert abs(fast_atan(-x) + math.atan(x)) <= 4.5e-16


def _mirror(scene, x, y, h, i):
    """Mirror image about x = width/2 (stripes mirror too when width/stripe_len is odd)."""
    w = scene["width"]
    m = dict(scene, boxes=scene["boxes"].copy(), discs=scene["discs"].copy())
    m["boxes"][:, [0, 2]] = w - scene["boxes"][:, [2, 0]]
    m["discs"][:, 0] = w - scene["discs"][:, 0]
    return m, w - x, y, math.pi - h, i


@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 5))
def test_mirror_swaps_left_and_right(seed, k):
    """docs/spec.md §4.1 geometry: mirroring swaps pixel order. Width 7 stripes so the stripes mirror too."""
    scene, robots, headings = random_scene(np.random.default_rng(seed))
    scene = dict(scene, width=1.75, height=2.0, stripe_len=0.25, wall_col=BLACK_GREEN,
                 boxes=scene["boxes"][(scene["boxes"][:, 2] < 1.75)],
                 box_col=scene["box_col"][(scene["boxes"][:, 2] < 1.75)])
    i = robots[k % len(robots)]
    x, y, r = scene["discs"][i]
    if x + r > 1.75 or y + r > 2.0:
        return  # the robot is outside the cut-down arena
    h = headings[k % len(robots)]
    got = _run(scene, x, y, h, i).reshape(9, 3)
    mirrored = _run(*_mirror(scene, x, y, h, i)).reshape(9, 3)
    np.testing.assert_allclose(mirrored[::-1], got, atol=1e-9)


@given(seed=st.integers(0, 2**32 - 1))
def test_half_turn_of_default_arena_changes_nothing(seed):
    """2 x 2 m with 0.25 m stripes: a half turn about the centre shifts the stripes by 16."""
    scene, robots, headings = random_scene(np.random.default_rng(seed))
    scene = dict(scene, width=2.0, height=2.0, stripe_len=0.25, wall_col=BLACK_GREEN)
    keep_b = (scene["boxes"][:, 2] < 2.0) & (scene["boxes"][:, 3] < 2.0)
    scene["boxes"], scene["box_col"] = scene["boxes"][keep_b], scene["box_col"][keep_b]
    i, h = robots[0], headings[0]
    x, y, r = scene["discs"][i]
    if x + r > 2.0 or y + r > 2.0:
        return
    got = _run(scene, x, y, h, i)
    rot = dict(scene, boxes=2.0 - scene["boxes"][:, [2, 3, 0, 1]], discs=scene["discs"].copy())
    rot["discs"][:, :2] = 2.0 - scene["discs"][:, :2]
    turned = _run(rot, 2.0 - x, 2.0 - y, h + math.pi, i)
    np.testing.assert_allclose(turned, got, atol=1e-9)
    assert np.all((got >= 0.0) & (got <= 1.0 + 1e-12))


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("inside", [True, False])
def test_box_at_the_cone_edge_is_culled_only_when_wholly_outside(side, inside):
    """A box is skipped before its silhouette only when it lies wholly outside the
    cone: a box whose nearest corner is 0.3 degrees inside an edge line is seen as
    a sliver in the outermost pixel on that side, one 0.3 degrees outside is not."""
    scene = _empty()
    half = FOV / 2
    # the box's corner nearest to the view axis lies at angle +-(half -+ 0.3 deg), 0.8 m away
    a = side * (half - math.radians(0.3) * (1 if inside else -1))
    cx, cy = 1.0 + 0.8 * math.cos(a), 1.0 + 0.8 * math.sin(a)
    # the box extends away from the axis (up on the left side, down on the right)
    y0, y1 = (cy, cy + 0.2) if side > 0 else (cy - 0.2, cy)
    scene["boxes"] = np.array([[cx - 0.1, y0, cx, y1]])
    scene["box_col"] = np.array([[1.0, 0.0, 1.0]])
    got = _run(scene, 1.0, 1.0, 0.0, -1).reshape(9, 3)
    ref = ref_pixels(scene, 1.0, 1.0, 0.0, -1, rays=20000)
    assert np.abs(got - ref).max() < 2e-4
    edge = 0 if side > 0 else 8  # pixel 0 is the leftmost
    if inside:
        assert got[edge, 0] > 0.01  # the box's red: a sliver of it in the edge pixel
    else:
        assert got[:, 0].max() == 0.0  # nothing red in view
