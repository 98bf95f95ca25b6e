"""Proximity rays, compiled (docs/spec.md §4.6, inputs 10-12).

docs/spec.md §4: 3 rays from the robot's rim at +24 (left), 0 and -24 (right) degrees
relative to the heading, range 0.1 m; value ``1 - d / range`` for the nearest
hit at distance ``d`` along the ray, 0 when nothing is in range. Everything
solid is seen: walls, boxes, stations, other robots. Ray ``k`` starts at
``centre + radius * (cos(h + a_k), sin(h + a_k))`` and points along ``h + a_k``.
A ray that starts inside or on another object (robots may overlap by about
1 mm, docs/spec.md §4 motion), or outside the arena, has ``d = 0`` (value 1).

Public functions (``@kernel()``, see :mod:`swarmevo._jit`; callable from njit code):

``proximity(px, py, heading, radius, self_idx, width, height, boxes, discs,
prox_dirs, prox_range, out)``
    Fills ``out[0:n]``, ``n = prox_dirs.shape[0]``, in the order of ``prox_dirs``
    (docs/spec.md §4.6: left, front, right).

``proximity_dirs(angles) -> float64[n, 2]``
    ``(cos a, sin a)`` rows for sensor angles ``a`` (radians, relative to the
    heading); build once (e.g. from ``ArenaConfig.proximity_angles``) so that
    no per-call trigonometry is needed for them.

Arguments: ``px, py, heading`` the robot's centre and heading; ``radius`` its
radius; ``self_idx`` its row in ``discs`` (excluded), -1 for none;
``width, height`` the arena ``[0, width] x [0, height]``; ``boxes``
float64[n_boxes, 4] rows ``(x0, y0, x1, y1)``; ``discs`` float64[n_discs, 3]
rows ``(x, y, r)`` (stations and robots); ``prox_range`` the range (0.1 m);
``out`` float64 1-D. Nothing is allocated per call.
"""

from __future__ import annotations

import math

import numpy as np

from swarmevo._jit import U as _U
from swarmevo._jit import kernel
from swarmevo.arena.grid import cell_range

_INF = math.inf


def proximity_dirs(angles) -> np.ndarray:
    """``(cos a, sin a)`` per sensor angle (docs/spec.md §4.6: +24, 0, -24 degrees)."""
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    return np.ascontiguousarray(np.stack([np.cos(a), np.sin(a)], axis=1))


@kernel(inline="always")
def _ray(ch, sh, prox_dirs, k):
    """World direction of ray k for a robot with heading cosine/sine (ch, sh)."""
    ca = prox_dirs[_U(k), 0]
    sa = prox_dirs[_U(k), 1]
    return ch * ca - sh * sa, sh * ca + ch * sa


@kernel(inline="always")
def _ray_to_disc(dx, dy, radius, ux, uy, r):
    """Distance along a ray from the rim to a disc at (dx, dy) from the centre, or
    infinity when the ray misses it; 0 when the ray starts inside it."""
    rx = dx - radius * ux  # disc centre relative to the ray origin
    ry = dy - radius * uy
    c2 = rx * rx + ry * ry - r * r
    if c2 <= 0.0:
        return 0.0
    b = rx * ux + ry * uy
    if b <= 0.0:
        return _INF
    disc = b * b - c2
    if disc < 0.0:
        return _INF
    return b - math.sqrt(disc)


@kernel(inline="always")
def _ray_to_box(ox, oy, ux, uy, x0, y0, x1, y1):
    """Distance along a ray from (ox, oy) to a box (slab test), or infinity on a miss."""
    if x0 <= ox <= x1 and y0 <= oy <= y1:
        return 0.0
    if ux != 0.0:
        ta = (x0 - ox) / ux
        tb = (x1 - ox) / ux
        lo = min(ta, tb)
        hi = max(ta, tb)
    elif x0 <= ox <= x1:
        lo = -_INF
        hi = _INF
    else:
        return _INF
    if uy != 0.0:
        ta = (y0 - oy) / uy
        tb = (y1 - oy) / uy
        lo = max(lo, min(ta, tb))
        hi = min(hi, max(ta, tb))
    elif not (y0 <= oy <= y1):
        return _INF
    if lo > hi or hi < 0.0:
        return _INF
    return max(lo, 0.0)


@kernel()
def _proximity_core(px, py, ch, sh, radius, self_idx, width, height, boxes, discs,
                    prox_dirs, prox_range, out, off):
    """Fill out[off : off + n_rays]; ch, sh = cos, sin of the heading (docs/spec.md §4.6).

    The nearest hit per ray is kept in ``out`` (walls first, then the discs and boxes
    within reach) and mapped to ``1 - d / range`` at the end.
    """
    n_r = prox_dirs.shape[0]
    # a ray starting farther than its range from every wall line cannot see a wall
    # within range (the distance along it is at least the perpendicular one), and
    # any distance of at least the range reads 0: such rays skip the divisions and
    # read the same. The margin covers |u| rounding a little above 1.
    far = prox_range * (1.0 + 1e-9)
    for k in range(n_r):
        ux, uy = _ray(ch, sh, prox_dirs, k)
        ox = px + radius * ux
        oy = py + radius * uy
        if ox <= 0.0 or ox >= width or oy <= 0.0 or oy >= height:
            out[_U(off + k)] = 0.0
            continue
        if far < ox and far < oy and ox < width - far and oy < height - far:
            out[_U(off + k)] = _INF
            continue
        s = _INF
        if ux > 0.0:
            s = (width - ox) / ux
        elif ux < 0.0:
            s = -ox / ux
        if uy > 0.0:
            s = min(s, (height - oy) / uy)
        elif uy < 0.0:
            s = min(s, -oy / uy)
        out[_U(off + k)] = s
    # only objects within reach of some ray are tested: one distance check each
    reach = radius + prox_range
    for i in range(discs.shape[0]):
        if i == self_idx:
            continue
        r = discs[_U(i), 2]
        dx = discs[_U(i), 0] - px
        dy = discs[_U(i), 1] - py
        if dx * dx + dy * dy > (reach + r) * (reach + r):
            continue
        for k in range(n_r):
            ux, uy = _ray(ch, sh, prox_dirs, k)
            d = _ray_to_disc(dx, dy, radius, ux, uy, r)
            if d < out[_U(off + k)]:
                out[_U(off + k)] = d
    for j in range(boxes.shape[0]):
        x0 = boxes[_U(j), 0]
        y0 = boxes[_U(j), 1]
        x1 = boxes[_U(j), 2]
        y1 = boxes[_U(j), 3]
        gx = max(x0 - px, 0.0, px - x1)
        gy = max(y0 - py, 0.0, py - y1)
        if gx * gx + gy * gy > reach * reach:
            continue
        for k in range(n_r):
            ux, uy = _ray(ch, sh, prox_dirs, k)
            d = _ray_to_box(px + radius * ux, py + radius * uy, ux, uy, x0, y0, x1, y1)
            if d < out[_U(off + k)]:
                out[_U(off + k)] = d
    for k in range(n_r):
        d = out[_U(off + k)]
        out[_U(off + k)] = 1.0 - d / prox_range if d < prox_range else 0.0


@kernel()
def proximity(px, py, heading, radius, self_idx, width, height, boxes, discs,
              prox_dirs, prox_range, out):
    """Proximity values into out[0:n_rays] (docs/spec.md §4.6, inputs 10-12)."""
    _proximity_core(px, py, math.cos(heading), math.sin(heading), radius, self_idx,
                    width, height, boxes, discs, prox_dirs, prox_range, out, 0)


@kernel(inline="always")
def _near_disc(dx, dy, r, radius, reach, ch, sh, prox_dirs, out, off):
    if dx * dx + dy * dy > (reach + r) * (reach + r):
        return
    for k in range(prox_dirs.shape[0]):
        ux, uy = _ray(ch, sh, prox_dirs, k)
        d = _ray_to_disc(dx, dy, radius, ux, uy, r)
        if d < out[_U(off + k)]:
            out[_U(off + k)] = d


@kernel()
def _proximity_grid_core(px, py, ch, sh, radius, self_idx, width, height, boxes, discs,
                         prox_dirs, prox_range, out, off, h, nx, ny, r_max, cell_start,
                         cell_item, box_start, box_item):
    """:func:`_proximity_core` over the discs and boxes that a grid
    (:mod:`swarmevo.arena.grid`) puts within reach: the nearest hit is a minimum,
    so visiting fewer candidates, in another order, some boxes twice, gives the
    same values."""
    n_r = prox_dirs.shape[0]
    far = prox_range * (1.0 + 1e-9)
    for k in range(n_r):
        ux, uy = _ray(ch, sh, prox_dirs, k)
        ox = px + radius * ux
        oy = py + radius * uy
        if ox <= 0.0 or ox >= width or oy <= 0.0 or oy >= height:
            out[_U(off + k)] = 0.0
            continue
        if far < ox and far < oy and ox < width - far and oy < height - far:
            out[_U(off + k)] = _INF
            continue
        s = _INF
        if ux > 0.0:
            s = (width - ox) / ux
        elif ux < 0.0:
            s = -ox / ux
        if uy > 0.0:
            s = min(s, (height - oy) / uy)
        elif uy < 0.0:
            s = min(s, -oy / uy)
        out[_U(off + k)] = s
    reach = radius + prox_range
    d = reach + r_max
    i0, i1 = cell_range(px, d, h, nx)
    j0, j1 = cell_range(py, d, h, ny)
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            c = i + nx * j
            for q in range(cell_start[_U(c)], cell_start[_U(c + 1)]):
                row = cell_item[_U(q)]
                if row == self_idx:
                    continue
                _near_disc(discs[_U(row), 0] - px, discs[_U(row), 1] - py, discs[_U(row), 2],
                           radius, reach, ch, sh, prox_dirs, out, off)
    i0, i1 = cell_range(px, reach, h, nx)
    j0, j1 = cell_range(py, reach, h, ny)
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            c = i + nx * j
            for q in range(box_start[_U(c)], box_start[_U(c + 1)]):
                b = box_item[_U(q)]
                x0 = boxes[_U(b), 0]
                y0 = boxes[_U(b), 1]
                x1 = boxes[_U(b), 2]
                y1 = boxes[_U(b), 3]
                gx = max(x0 - px, 0.0, px - x1)
                gy = max(y0 - py, 0.0, py - y1)
                if gx * gx + gy * gy > reach * reach:
                    continue
                for k in range(n_r):
                    ux, uy = _ray(ch, sh, prox_dirs, k)
                    dd = _ray_to_box(px + radius * ux, py + radius * uy, ux, uy, x0, y0, x1, y1)
                    if dd < out[_U(off + k)]:
                        out[_U(off + k)] = dd
    for k in range(n_r):
        dd = out[_U(off + k)]
        out[_U(off + k)] = 1.0 - dd / prox_range if dd < prox_range else 0.0
