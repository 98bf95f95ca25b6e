"""All 12 sensor inputs of one robot, compiled (docs/spec.md §4.6).

Input order (docs/spec.md §4): left R, G, B, middle R, G, B, right R, G, B (vision,
:mod:`swarmevo.arena.vision`), proximity left, front, right
(:mod:`swarmevo.arena.proximity`).

``sensors(px, py, heading, radius, self_idx, width, height, stripe_len,
wall_col, boxes, box_col, discs, disc_col, fov, prox_dirs, prox_range, out,
scratch)`` (``@kernel()``, :mod:`swarmevo._jit`) fills ``out[0:9 + n_prox]``; the cosine and
sine of the heading are computed once for both sensors. Arguments are those
of :func:`~swarmevo.arena.vision.vision` and
:func:`~swarmevo.arena.proximity.proximity`:

- ``px, py, heading, radius``: the robot (centre, heading in rad CCW from +x,
  radius);
- ``self_idx``: its row in ``discs`` (excluded from both sensors), -1 for none;
- ``width, height, stripe_len, wall_col``: the arena ``[0, width] x [0, height]``
  and its stripes (``wall_col`` float64[n_col, 3], stripe ``k`` coloured
  ``wall_col[k % n_col]``, counted CCW from the lower-left corner);
- ``boxes`` float64[n_boxes, 4] ``(x0, y0, x1, y1)``, ``box_col`` float64[n_boxes, 3];
- ``discs`` float64[n_discs, 3] ``(x, y, r)`` of stations and robots, ``disc_col``
  float64[n_discs, 3] their colours at this tick;
- ``fov``: opening angle (rad); ``prox_dirs`` float64[n_prox, 2] from
  :func:`~swarmevo.arena.proximity.proximity_dirs`; ``prox_range``;
- ``out``: float64 1-D (a row of the kernel's input array); ``scratch``:
  float64[sensor_scratch_size(n_discs, n_boxes)], reused across calls.

A kernel would typically keep, per arena, ``discs[a]`` = stations then robots
(robot ``r`` at row ``n_stations + r``, so ``self_idx = n_stations + r``) and
allocate one ``scratch`` per arena inside its prange body.
"""

from __future__ import annotations

import math

from swarmevo._jit import kernel
from swarmevo.arena.proximity import _proximity_core, _proximity_grid_core
from swarmevo.arena.vision import _vision_core, vision_scratch_size
from swarmevo.arena.vision_grid import _vision_grid_core, vision_grid_scratch_size


def sensor_scratch_size(n_discs: int, n_boxes: int) -> int:
    """Scratch length :func:`sensors` needs (docs/spec.md §4.6); in njit code use
    :func:`~swarmevo.arena.vision.vision_scratch_size`.

    Plain Python on purpose: Numba's on-disk cache of a function is not
    invalidated when a function it calls in another file changes, and a stale
    size here would not match the vision code actually run.
    """
    return int(vision_scratch_size(n_discs, n_boxes))


def sensor_grid_scratch_size(n_discs: int, n_boxes: int) -> int:
    """Scratch length :func:`sensors_grid` needs (docs/spec.md §4.6)."""
    return int(vision_grid_scratch_size(n_discs, n_boxes))


@kernel()
def sensors(px, py, heading, radius, self_idx, width, height, stripe_len, wall_col,
            boxes, box_col, discs, disc_col, fov, prox_dirs, prox_range, out, scratch):
    """The 12 inputs of one robot in docs/spec.md §4 order into out[0:12]."""
    ch = math.cos(heading)
    sh = math.sin(heading)
    _vision_core(px, py, ch, sh, self_idx, width, height, stripe_len, wall_col,
                 boxes, box_col, discs, disc_col, fov, 3, out, 0, scratch)
    _proximity_core(px, py, ch, sh, radius, self_idx, width, height, boxes, discs,
                    prox_dirs, prox_range, out, 9)


@kernel()
def sensors_grid(px, py, heading, radius, self_idx, width, height, stripe_len, wall_col,
                 boxes, box_col, discs, disc_col, fov, prox_dirs, prox_range, out, scratch,
                 h, nx, ny, r_max, cell_start, cell_item, box_start, box_item):
    """:func:`sensors` from a grid of the discs and boxes (:mod:`swarmevo.arena.grid`,
    :mod:`swarmevo.arena.vision_grid`); ``scratch``: sensor_grid_scratch_size long."""
    ch = math.cos(heading)
    sh = math.sin(heading)
    _vision_grid_core(px, py, ch, sh, self_idx, width, height, stripe_len, wall_col, boxes,
                      box_col, discs, disc_col, fov, 3, out, 0, scratch, h, nx, ny, r_max,
                      cell_start, cell_item, box_start, box_item)
    _proximity_grid_core(px, py, ch, sh, radius, self_idx, width, height, boxes, discs,
                         prox_dirs, prox_range, out, 9, h, nx, ny, r_max, cell_start, cell_item,
                         box_start, box_item)
