"""Slow brute-force sensor reference in plain NumPy (docs/spec.md §4.6).

Independent of the compiled sensors on purpose: no angular events, no
culling, no tangent-space tricks. Vision casts ``rays`` rays per pixel (at the
centres of equal sub-intervals) from the robot centre, intersects each with
every wall segment, every box edge and every disc, and averages the nearest
hit's colour; a wall's stripe colour comes from the hit point's perimeter
coordinate. Proximity casts the 3 rim rays the same way.

Scenes are plain dicts: ``width, height, stripe_len, wall_col[n,3], boxes[n,4],
box_col[n,3], discs[n,3], disc_col[n,3]``.
"""

from __future__ import annotations

import numpy as np

FOV = np.radians(72.0)  # docs/spec.md §4 defaults
PROX_ANGLES = np.radians([24.0, 0.0, -24.0])


def _walls(width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """The 4 walls as segments (a, b) in CCW order with their perimeter start."""
    corners = np.array([(0, 0), (width, 0), (width, height), (0, height), (0, 0)], float)
    segs = np.concatenate([corners[:-1], corners[1:]], axis=1)  # (4, 4)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    return segs, starts


def _box_edges(boxes: np.ndarray) -> np.ndarray:
    """4 edges per box as segments, shape (4 * n, 4); row 4*j + e belongs to box j."""
    out = []
    for x0, y0, x1, y1 in boxes:
        out += [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    return np.array(out, float).reshape(-1, 4)


def _ray_segments(ox, oy, ux, uy, segs):
    """Distance along each ray to each segment (inf if missed), and the segment parameter.

    Rays are rows (origins ox, oy and unit directions ux, uy, shape (n,)),
    segments columns; solves o + s u = a + tau (b - a).
    """
    ax, ay = segs[:, 0][None, :], segs[:, 1][None, :]
    ex, ey = (segs[:, 2] - segs[:, 0])[None, :], (segs[:, 3] - segs[:, 1])[None, :]
    ox, oy, ux, uy = ox[:, None], oy[:, None], ux[:, None], uy[:, None]
    den = ux * ey - uy * ex
    wx, wy = ax - ox, ay - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (wx * ey - wy * ex) / den
        tau = (wx * uy - wy * ux) / den
    ok = (den != 0) & (s >= 0) & (tau >= 0) & (tau <= 1)
    return np.where(ok, s, np.inf), tau


def _ray_discs(ox, oy, ux, uy, discs):
    """Distance along each ray to each disc (0 if the origin is inside, inf if missed)."""
    cx = discs[:, 0][None, :] - ox[:, None]
    cy = discs[:, 1][None, :] - oy[:, None]
    r = discs[:, 2][None, :]
    b = cx * ux[:, None] + cy * uy[:, None]
    c = cx * cx + cy * cy - r * r
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        s = b - np.sqrt(disc)
    hit = (disc >= 0) & (s >= 0)
    return np.where(c <= 0, 0.0, np.where(hit, s, np.inf))


def cast(scene: dict, ox, oy, ang, self_idx: int = -1):
    """Nearest hit of rays from (ox, oy) at world angles ``ang``: (distance, colour[n, 3])."""
    ang = np.asarray(ang, float)
    ox = np.broadcast_to(np.asarray(ox, float), ang.shape)
    oy = np.broadcast_to(np.asarray(oy, float), ang.shape)
    ux, uy = np.cos(ang), np.sin(ang)
    n = ang.size
    walls, starts = _walls(scene["width"], scene["height"])
    s_w, tau_w = _ray_segments(ox, oy, ux, uy, walls)
    k = np.argmin(s_w, axis=1)
    dist = s_w[np.arange(n), k]
    lengths = np.hypot(walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1])
    per = starts[k] + np.clip(tau_w[np.arange(n), k], 0, 1) * lengths[k]
    per = np.mod(per, lengths.sum())
    wall_col = np.asarray(scene["wall_col"], float)
    stripe = np.floor(per / scene["stripe_len"]).astype(int) % len(wall_col)
    col = wall_col[stripe].copy()
    boxes = np.asarray(scene["boxes"], float).reshape(-1, 4)
    if len(boxes):
        s_b, _ = _ray_segments(ox, oy, ux, uy, _box_edges(boxes))
        inside = (
            (ox[:, None] >= boxes[None, :, 0]) & (ox[:, None] <= boxes[None, :, 2])
            & (oy[:, None] >= boxes[None, :, 1]) & (oy[:, None] <= boxes[None, :, 3])
        )
        s_box = np.where(inside, 0.0, s_b.reshape(n, -1, 4).min(axis=2))
        j = np.argmin(s_box, axis=1)
        sj = s_box[np.arange(n), j]
        closer = sj < dist
        dist = np.where(closer, sj, dist)
        col[closer] = np.asarray(scene["box_col"], float)[j[closer]]
    discs = np.asarray(scene["discs"], float).reshape(-1, 3)
    keep = np.array([i for i in range(len(discs)) if i != self_idx], int)
    if len(keep):
        s_d = _ray_discs(ox, oy, ux, uy, discs[keep])
        j = np.argmin(s_d, axis=1)
        sj = s_d[np.arange(n), j]
        closer = sj < dist
        dist = np.where(closer, sj, dist)
        col[closer] = np.asarray(scene["disc_col"], float)[keep[j[closer]]]
    return dist, col


def ref_pixels(scene: dict, px, py, heading, self_idx=-1, fov=FOV,
               n_pixels=9, rays=1000) -> np.ndarray:
    """Pixel colours, leftmost first, shape (n_pixels, 3), from ``rays`` rays per pixel."""
    width = fov / n_pixels
    # pixel p covers relative angles [fov/2 - (p+1) w, fov/2 - p w]
    sub = (np.arange(rays) + 0.5) / rays
    rel = fov / 2 - (np.arange(n_pixels)[:, None] + sub[None, :]) * width
    _, col = cast(scene, px, py, heading + rel.reshape(-1), self_idx)
    return col.reshape(n_pixels, rays, 3).mean(axis=1)


def ref_vision(scene: dict, px, py, heading, self_idx=-1, fov=FOV,
               n_pixels=9, rays=1000) -> np.ndarray:
    """The 9 vision inputs: pixel thirds averaged into left, middle, right RGB."""
    pix = ref_pixels(scene, px, py, heading, self_idx, fov, n_pixels, rays)
    return pix.reshape(3, n_pixels // 3, 3).mean(axis=1).reshape(-1)


def ref_proximity(scene: dict, px, py, heading, radius, self_idx=-1,
                  angles=PROX_ANGLES, prox_range=0.1) -> np.ndarray:
    """Proximity values: rim rays, ``1 - d/range`` of the nearest hit, 0 beyond range."""
    ang = heading + np.asarray(angles, float)
    ox = px + radius * np.cos(ang)
    oy = py + radius * np.sin(ang)
    dist, _ = cast(scene, ox, oy, ang, self_idx)
    outside = (ox <= 0) | (ox >= scene["width"]) | (oy <= 0) | (oy >= scene["height"])
    dist = np.where(outside, 0.0, dist)
    return np.where(dist < prox_range, 1.0 - dist / prox_range, 0.0)


# ---------------------------------------------------------------- random scenes


def _clear(x, y, r, discs, boxes, width, height, gap):
    """True if a disc (x, y, r) keeps ``gap`` (negative: allowed overlap) from everything."""
    if min(x - r, y - r, width - x - r, height - y - r) < max(gap, 0.0):
        return False
    for bx0, by0, bx1, by1 in boxes:
        gx = max(bx0 - x, 0.0, x - bx1)
        gy = max(by0 - y, 0.0, y - by1)
        if np.hypot(gx, gy) - r < gap:
            return False
    for cx, cy, cr in discs:
        if np.hypot(cx - x, cy - y) - r - cr < gap:
            return False
    return True


def random_scene(rng: np.random.Generator, n_robots: int | None = None):
    """A random arena with boxes, stations and robots; returns (scene, robots, headings).

    Robots (the last rows of ``scene["discs"]``, indices in ``robots``) are put
    next to other objects, in corners and at random; overlaps of up to 1 mm
    occur, as docs/spec.md §4's collision tolerance allows.
    """
    width, height = rng.uniform(0.8, 3.0, 2)
    stripe_len = 0.25 if rng.random() < 0.5 else rng.uniform(0.07, 0.6)
    wall_col = rng.random((int(rng.integers(2, 4)), 3))
    boxes: list[tuple[float, float, float, float]] = []
    for _ in range(int(rng.integers(0, 5))):
        for _try in range(20):
            w, h = rng.uniform(0.05, 0.6, 2)
            x0, y0 = rng.uniform(0, width - w), rng.uniform(0, height - h)
            if all(x0 > b[2] or x0 + w < b[0] or y0 > b[3] or y0 + h < b[1] for b in boxes):
                boxes.append((x0, y0, x0 + w, y0 + h))
                break
    discs: list[tuple[float, float, float]] = []
    for _ in range(int(rng.integers(0, 13))):
        for _try in range(30):
            r = rng.uniform(0.02, 0.12)
            x, y = rng.uniform(r, width - r), rng.uniform(r, height - r)
            if _clear(x, y, r, discs, boxes, width, height, -0.001):
                discs.append((x, y, r))
                break
    n_robots = int(rng.integers(1, 7)) if n_robots is None else n_robots
    robots, headings = [], []
    rr = 0.03
    for _ in range(n_robots):
        for _try in range(100):
            mode = rng.integers(0, 3)
            if mode == 0 and (discs or boxes):  # next to another object
                if discs and (not boxes or rng.random() < 0.6):
                    cx, cy, cr = discs[int(rng.integers(len(discs)))]
                    a = rng.uniform(-np.pi, np.pi)
                    dist = cr + rr + rng.uniform(-0.001, 0.08)
                    x, y = cx + dist * np.cos(a), cy + dist * np.sin(a)
                else:
                    bx0, by0, bx1, by1 = boxes[int(rng.integers(len(boxes)))]
                    x = rng.uniform(bx0 - 0.1, bx1 + 0.1)
                    y = rng.choice([by0 - rr - rng.uniform(0, 0.05), by1 + rr + rng.uniform(0, 0.05)])
            elif mode == 1:  # in a corner
                x = rng.choice([rr, width - rr]) + rng.uniform(-0.0009, 0.05) * rng.choice([1, -1])
                y = rng.choice([rr, height - rr]) + rng.uniform(-0.0009, 0.05) * rng.choice([1, -1])
            else:
                x, y = rng.uniform(rr, width - rr), rng.uniform(rr, height - rr)
            if _clear(x, y, rr, discs, boxes, width, height, -0.001):
                break
        else:
            continue
        robots.append(len(discs))
        discs.append((x, y, rr))
        # aim at something half of the time, so objects straddle pixel and view edges
        if rng.random() < 0.5 and len(discs) > 1:
            cx, cy, _ = discs[int(rng.integers(len(discs) - 1))]
            edge = np.radians(4.0 * int(rng.integers(-9, 10)))
            h = np.arctan2(cy - y, cx - x) - edge + rng.normal(0, 0.002)
        elif mode == 1:
            h = np.arctan2(height / 2 - y, width / 2 - x) + np.pi + rng.normal(0, 0.5)
        else:
            h = rng.uniform(-np.pi, np.pi)
        headings.append(h)
    n = len(discs)
    disc_col = rng.random((n, 3))
    disc_col[robots] = (0.0, 0.0, 1.0)
    scene = {
        "width": float(width), "height": float(height), "stripe_len": float(stripe_len),
        "wall_col": wall_col,
        "boxes": np.array(boxes, float).reshape(-1, 4),
        "box_col": rng.random((len(boxes), 3)),
        "discs": np.array(discs, float).reshape(-1, 3),
        "disc_col": disc_col,
    }
    return scene, robots, headings


def scene_args(scene: dict) -> tuple:
    """The scene arguments in the order the compiled vision takes them."""
    return (scene["width"], scene["height"], scene["stripe_len"], scene["wall_col"],
            scene["boxes"], scene["box_col"], scene["discs"], scene["disc_col"])
