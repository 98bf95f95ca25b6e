"""Differential drive and collision resolution, compiled (docs/spec.md §4.2).

Robots move one at a time in index order. Each robot's new position is
integrated from its wheel speeds, then pushed out of walls, boxes, stations
and the *current* positions of the other robots (a few passes, for corners).
If a small overlap remains (a robot squeezed into a gap) the move is refused
and the robot keeps its old position (its heading still turns). Since every
accepted move leaves the whole configuration overlap-free and the others have
not moved in between, the invariant "no overlap beyond a tiny slack" holds
after every robot's move, hence after every tick -- no tolerance is used up.
Displacements are limited to a quarter radius per sub-step (more sub-steps at
high speeds), so nothing can tunnel through a robot or a wall.

Robot contacts (``robot_contacts``, docs/spec.md §4.2): with "block" (the
default, above) robots never push each other. With "push", before the
resolution above, each robot j that robot i's new position overlaps is pushed
along the contact normal (i's new centre to j's) by half the overlap and i is
pushed back by the other half (equal masses, no friction or spin), provided
j's new position overlaps nothing (walls, boxes, stations, the other robots
with i at its pushed-back position); otherwise j stays. One level only: j
pushes nobody. i is then resolved as with "block". A sub-step starts
overlap-free and moves i at most a quarter radius, so the overlap is at most a
quarter radius (a larger one, after an earlier push-back, pushes nobody) and j
moves at most half of it: nothing tunnels. j's new position overlaps nothing,
i's old position included; i's final position is accepted only when it overlaps
nothing, else i keeps its old position; so the invariant holds with either
setting. A pushed robot's heading does not change.
"""

from __future__ import annotations

import math

from swarmevo._jit import U as _U
from swarmevo._jit import kernel
from swarmevo.arena.grid import gather
from swarmevo.arena.noise import ACTUATOR_SLOT, normal_pair

# Push-out passes per sub-step; a robot in a corner touching two things needs 2-3.
_PASSES = 4
# Overlap accepted after resolution (m). Far below docs/spec.md §4's 1 mm so rounding
# can never accumulate into a visible overlap.
SLACK = 1e-7
#: ``ArenaConfig.robot_contacts``; the kernel gets the index (0 = "block").
CONTACTS = ("block", "push")
CONTACTS_PUSH = 1


def substeps(max_wheel_speed: float, dt: float, robot_radius: float) -> int:
    """Sub-steps per tick so one sub-step moves at most a quarter radius."""
    return max(1, math.ceil(max_wheel_speed * dt / (0.25 * robot_radius)))


@kernel(inline="always")
def _push_circle(px, py, cx, cy, dist, fx, fy):
    """Push (px, py) to distance ``dist`` from (cx, cy); (fx, fy) = fallback direction."""
    dx = px - cx
    dy = py - cy
    d2 = dx * dx + dy * dy
    if d2 >= dist * dist:
        return px, py, False
    d = math.sqrt(d2)
    if d < 1e-12:
        dx, dy, d = fx, fy, math.sqrt(fx * fx + fy * fy)
        if d < 1e-12:
            dx, dy, d = 1.0, 0.0, 1.0
    return cx + dx / d * dist, cy + dy / d * dist, True


@kernel(inline="always")
def _push_box(px, py, x0, y0, x1, y1, r):
    """Push a disc of radius r at (px, py) out of the rectangle [x0,x1]x[y0,y1]."""
    qx = min(max(px, x0), x1)
    qy = min(max(py, y0), y1)
    dx = px - qx
    dy = py - qy
    d2 = dx * dx + dy * dy
    if d2 >= r * r:
        return px, py, False
    if d2 > 1e-24:
        d = math.sqrt(d2)
        return qx + dx / d * r, qy + dy / d * r, True
    # centre inside the box: leave through the nearest side
    left, right, down, up = px - x0, x1 - px, py - y0, y1 - py
    m = min(left, right, down, up)
    if m == left:
        return x0 - r, py, True
    if m == right:
        return x1 + r, py, True
    if m == down:
        return px, y0 - r, True
    return px, y1 + r, True


@kernel(inline="always")
def _free(px, py, i, pose, r, width, height, rects, stations, station_r):
    """True when robot i at (px, py) overlaps nothing by more than SLACK.

    Squared distances and an early exit: this runs for every robot every
    sub-step, and nearly always finds nothing.
    """
    lo = r - SLACK
    if px < lo or py < lo or px > width - lo or py > height - lo:
        return False
    lo2 = lo * lo
    for b in range(rects.shape[0]):
        if rects[_U(b), 0] < px < rects[_U(b), 2] and rects[_U(b), 1] < py < rects[_U(b), 3]:
            return False
        qx = min(max(px, rects[_U(b), 0]), rects[_U(b), 2])
        qy = min(max(py, rects[_U(b), 1]), rects[_U(b), 3])
        if (px - qx) ** 2 + (py - qy) ** 2 < lo2:
            return False
    ds = station_r + r - SLACK
    ds2 = ds * ds
    for s in range(stations.shape[0]):
        if (px - stations[_U(s), 0]) ** 2 + (py - stations[_U(s), 1]) ** 2 < ds2:
            return False
    dr = 2 * r - SLACK
    dr2 = dr * dr
    for j in range(pose.shape[0]):
        if j != i and (px - pose[_U(j), 0]) ** 2 + (py - pose[_U(j), 1]) ** 2 < dr2:
            return False
    return True


@kernel(inline="always")
def _clear(px, py, i, pose, r, width, height, rects, stations, station_r):
    """True when the first push-out pass of :func:`_resolve` would move nothing: the
    same comparisons on the same values, so the move it accepts is the same bits.

    Nearly every sub-step of every robot is clear; this one pass then replaces
    the push-out pass and the overlap test after it.
    """
    if min(max(px, r), width - r) != px or min(max(py, r), height - r) != py:
        return False
    r2 = r * r
    for b in range(rects.shape[0]):
        qx = min(max(px, rects[_U(b), 0]), rects[_U(b), 2])
        qy = min(max(py, rects[_U(b), 1]), rects[_U(b), 3])
        dx = px - qx
        dy = py - qy
        if dx * dx + dy * dy < r2:
            return False
    ds = station_r + r
    ds2 = ds * ds
    for s in range(stations.shape[0]):
        dx = px - stations[_U(s), 0]
        dy = py - stations[_U(s), 1]
        if dx * dx + dy * dy < ds2:
            return False
    dr = 2 * r
    dr2 = dr * dr
    for j in range(pose.shape[0]):
        if j != i:
            dx = px - pose[_U(j), 0]
            dy = py - pose[_U(j), 1]
            if dx * dx + dy * dy < dr2:
                return False
    return True


@kernel(inline="always")
def _resolve(px, py, ox, oy, i, pose, r, width, height, rects, stations, station_r):
    """Push-out passes; (ox, oy) = old position, for the fallback direction."""
    for _ in range(_PASSES):
        moved = False
        # walls: clamp keeps the disc inside the arena
        nx = min(max(px, r), width - r)
        ny = min(max(py, r), height - r)
        if nx != px or ny != py:
            px, py, moved = nx, ny, True
        for b in range(rects.shape[0]):
            ub = _U(b)
            px, py, hit = _push_box(px, py, rects[ub, 0], rects[ub, 1], rects[ub, 2], rects[ub, 3],
                                    r)
            moved |= hit
        for s in range(stations.shape[0]):
            us = _U(s)
            px, py, hit = _push_circle(px, py, stations[us, 0], stations[us, 1], station_r + r,
                                       ox - stations[us, 0], oy - stations[us, 1])
            moved |= hit
        for j in range(pose.shape[0]):
            if j != i:
                px, py, hit = _push_circle(px, py, pose[_U(j), 0], pose[_U(j), 1], 2 * r,
                                           ox - pose[_U(j), 0], oy - pose[_U(j), 1])
                moved |= hit
        if not moved:
            break
    return px, py


@kernel(inline="always")
def _push_robots(px, py, i, pose, r, width, height, rects, stations, station_r):
    """Push the robots that robot i at (px, py) overlaps ("push" contacts, see the
    module docstring); returns i's pushed-back position. ``pose[i]`` holds i's old
    position before and after (it is i's pushed-back position only while j's new
    position is checked)."""
    ox = pose[_U(i), 0]
    oy = pose[_U(i), 1]
    d_min = 2 * r
    lo2 = (d_min - SLACK) ** 2
    max_overlap = 0.25 * r + SLACK
    for j in range(pose.shape[0]):
        if j == i:
            continue
        dx = pose[_U(j), 0] - px
        dy = pose[_U(j), 1] - py
        d2 = dx * dx + dy * dy
        if d2 >= d_min * d_min:
            continue
        d = math.sqrt(d2)
        if d_min - d > max_overlap:
            continue  # not from one sub-step's move: left to the resolution
        half = 0.5 * (d_min - d)
        ux = dx / d
        uy = dy / d
        qx = pose[_U(j), 0] + ux * half
        qy = pose[_U(j), 1] + uy * half
        if (qx - ox) ** 2 + (qy - oy) ** 2 < lo2:
            continue  # j would overlap i's old position, where i stays if refused
        bx = px - ux * half
        by = py - uy * half
        pose[_U(i), 0] = bx
        pose[_U(i), 1] = by
        if _free(qx, qy, j, pose, r, width, height, rects, stations, station_r):
            pose[_U(j), 0] = qx
            pose[_U(j), 1] = qy
            px = bx
            py = by
        pose[_U(i), 0] = ox
        pose[_U(i), 1] = oy
    return px, py


@kernel()
def move_robots(pose, motors, vmax, axle, dt, n_sub, r, width, height, rects, stations, station_r,
                noise_sd, noise_key, t, contacts=0):
    """Move every robot of one arena by one tick (in place).

    ``pose[n, 3]`` = x, y, heading; ``motors[n, 2]`` = left, right commands in
    [-1, 1] (clipped; NaN counts as 0), times ``vmax`` = wheel speeds (docs/spec.md
    §4.1 drive). With ``noise_sd > 0`` each wheel's speed gets Gaussian noise of
    sd ``noise_sd * vmax`` from the arena's stream (``noise_key``, tick ``t``),
    clipped to [-vmax, vmax] (§4.3 actuator noise). The pose integrates the
    unicycle with the mid-step heading. ``contacts``: index into :data:`CONTACTS`
    (0 "block": robots do not push each other; 1 "push": see the module docstring).
    """
    h_dt = dt / n_sub
    n = pose.shape[0]
    for i in range(n):
        ml = motors[_U(i), 0]
        mr = motors[_U(i), 1]
        ml = 0.0 if ml != ml else min(max(ml, -1.0), 1.0)
        mr = 0.0 if mr != mr else min(max(mr, -1.0), 1.0)
        if noise_sd > 0.0:
            z0, z1 = normal_pair(noise_key, t, i, n, ACTUATOR_SLOT)
            vl = min(max((ml + noise_sd * z0) * vmax, -vmax), vmax)
            vr = min(max((mr + noise_sd * z1) * vmax, -vmax), vmax)
            v = 0.5 * (vl + vr)
            w = (vr - vl) / axle
        else:
            # Noise-free: the original expressions, so results stay bit for bit.
            v = 0.5 * vmax * (ml + mr)
            w = vmax * (mr - ml) / axle
        for _ in range(n_sub):
            h = pose[_U(i), 2]
            hm = h + 0.5 * w * h_dt
            ox = pose[_U(i), 0]
            oy = pose[_U(i), 1]
            px = ox + v * h_dt * math.cos(hm)
            py = oy + v * h_dt * math.sin(hm)
            if _clear(px, py, i, pose, r, width, height, rects, stations, station_r):
                pose[_U(i), 0] = px
                pose[_U(i), 1] = py
            else:
                if contacts == CONTACTS_PUSH:
                    px, py = _push_robots(px, py, i, pose, r, width, height, rects, stations,
                                          station_r)
                px, py = _resolve(px, py, ox, oy, i, pose, r, width, height, rects, stations,
                                  station_r)
                if _free(px, py, i, pose, r, width, height, rects, stations, station_r):
                    pose[_U(i), 0] = px
                    pose[_U(i), 1] = py
            h = h + w * h_dt
            # keep headings in [-pi, pi) so state stays bounded over long runs
            if h >= math.pi or h < -math.pi:
                h -= 2 * math.pi * math.floor((h + math.pi) / (2 * math.pi))
            pose[_U(i), 2] = h


# ------------------------------------------------------------------ with a grid
# The functions above test every box, station and robot. In a large arena the
# kernel hands them only the ones near the moving robot (``near``: box indices,
# then disc rows of the grid, stations before robots, each ascending), gathered
# within a radius that covers the move and ``_DRIFT`` of push-out; a push-out that
# drifts farther falls back to the full functions. A box, station or robot left
# out is one that the full functions would test without effect (no overlap, so
# no push and no refusal), visited in the same order otherwise: the same bits.


@kernel(inline="always")
def _clear_near(px, py, i, pose, r, width, height, rects, stations, station_r, near, nb, nd,
                n_st):
    """:func:`_clear` over the gathered boxes and discs only."""
    if min(max(px, r), width - r) != px or min(max(py, r), height - r) != py:
        return False
    r2 = r * r
    for k in range(nb):
        b = near[_U(k)]
        qx = min(max(px, rects[_U(b), 0]), rects[_U(b), 2])
        qy = min(max(py, rects[_U(b), 1]), rects[_U(b), 3])
        dx = px - qx
        dy = py - qy
        if dx * dx + dy * dy < r2:
            return False
    ds = station_r + r
    ds2 = ds * ds
    dr = 2 * r
    dr2 = dr * dr
    for k in range(nb, nb + nd):
        row = near[_U(k)]
        if row < n_st:
            dx = px - stations[_U(row), 0]
            dy = py - stations[_U(row), 1]
            if dx * dx + dy * dy < ds2:
                return False
        else:
            j = row - n_st
            if j != i:
                dx = px - pose[_U(j), 0]
                dy = py - pose[_U(j), 1]
                if dx * dx + dy * dy < dr2:
                    return False
    return True


@kernel(inline="always")
def _free_near(px, py, i, pose, r, width, height, rects, stations, station_r, near, nb, nd,
               n_st):
    """:func:`_free` over the gathered boxes and discs only."""
    lo = r - SLACK
    if px < lo or py < lo or px > width - lo or py > height - lo:
        return False
    lo2 = lo * lo
    for k in range(nb):
        b = near[_U(k)]
        if rects[_U(b), 0] < px < rects[_U(b), 2] and rects[_U(b), 1] < py < rects[_U(b), 3]:
            return False
        qx = min(max(px, rects[_U(b), 0]), rects[_U(b), 2])
        qy = min(max(py, rects[_U(b), 1]), rects[_U(b), 3])
        if (px - qx) ** 2 + (py - qy) ** 2 < lo2:
            return False
    ds = station_r + r - SLACK
    ds2 = ds * ds
    dr = 2 * r - SLACK
    dr2 = dr * dr
    for k in range(nb, nb + nd):
        row = near[_U(k)]
        if row < n_st:
            if (px - stations[_U(row), 0]) ** 2 + (py - stations[_U(row), 1]) ** 2 < ds2:
                return False
        else:
            j = row - n_st
            if j != i and (px - pose[_U(j), 0]) ** 2 + (py - pose[_U(j), 1]) ** 2 < dr2:
                return False
    return True


@kernel(inline="always")
def _resolve_near(px, py, ox, oy, i, pose, r, width, height, rects, stations, station_r, near,
                  nb, nd, n_st):
    """:func:`_resolve` over the gathered boxes and discs only; also returns the
    largest distance from (ox, oy) the position reached on the way."""
    far2 = (px - ox) ** 2 + (py - oy) ** 2
    for _ in range(_PASSES):
        moved = False
        nx = min(max(px, r), width - r)
        ny = min(max(py, r), height - r)
        if nx != px or ny != py:
            px, py, moved = nx, ny, True
            far2 = max(far2, (px - ox) ** 2 + (py - oy) ** 2)
        for k in range(nb):
            ub = _U(near[_U(k)])
            px, py, hit = _push_box(px, py, rects[ub, 0], rects[ub, 1], rects[ub, 2], rects[ub, 3],
                                    r)
            moved |= hit
            far2 = max(far2, (px - ox) ** 2 + (py - oy) ** 2)
        for k in range(nb, nb + nd):
            row = near[_U(k)]
            if row < n_st:
                us = _U(row)
                px, py, hit = _push_circle(px, py, stations[us, 0], stations[us, 1],
                                           station_r + r, ox - stations[us, 0],
                                           oy - stations[us, 1])
                moved |= hit
            else:
                j = row - n_st
                if j != i:
                    px, py, hit = _push_circle(px, py, pose[_U(j), 0], pose[_U(j), 1], 2 * r,
                                               ox - pose[_U(j), 0], oy - pose[_U(j), 1])
                    moved |= hit
            far2 = max(far2, (px - ox) ** 2 + (py - oy) ** 2)
        if not moved:
            break
    return px, py, math.sqrt(far2)


#: How far a push-out may carry a robot from where its sub-step started before the
#: gathered neighbours no longer cover it (then the full functions run), in radii.
_DRIFT = 2.0


@kernel()
def move_robots_grid(pose, motors, vmax, axle, dt, n_sub, r, width, height, rects, stations,
                     station_r, noise_sd, noise_key, t, h, nx, ny, cell_start, cell_item,
                     box_start, box_item, built, n_st, near, moved):
    """:func:`move_robots` with "block" contacts, testing only what the grid puts
    near each robot (the same bits, see above). ``built[n_discs, 3]``: the disc
    list the grid was built from (robot i at row ``n_st + i``); ``moved[0]``:
    the largest distance a robot has moved since, kept up to date; ``near``: an
    int64 work array of at least n_boxes + n_discs."""
    h_dt = dt / n_sub
    n = pose.shape[0]
    cap = near.shape[0]
    d_reach = max(2 * r, station_r + r)
    drift = _DRIFT * r
    for i in range(n):
        ml = motors[_U(i), 0]
        mr = motors[_U(i), 1]
        ml = 0.0 if ml != ml else min(max(ml, -1.0), 1.0)
        mr = 0.0 if mr != mr else min(max(mr, -1.0), 1.0)
        if noise_sd > 0.0:
            z0, z1 = normal_pair(noise_key, t, i, n, ACTUATOR_SLOT)
            vl = min(max((ml + noise_sd * z0) * vmax, -vmax), vmax)
            vr = min(max((mr + noise_sd * z1) * vmax, -vmax), vmax)
            v = 0.5 * (vl + vr)
            w = (vr - vl) / axle
        else:
            v = 0.5 * vmax * (ml + mr)
            w = vmax * (mr - ml) / axle
        step = abs(v) * h_dt
        for _ in range(n_sub):
            h_ = pose[_U(i), 2]
            hm = h_ + 0.5 * w * h_dt
            ox = pose[_U(i), 0]
            oy = pose[_U(i), 1]
            px = ox + v * h_dt * math.cos(hm)
            py = oy + v * h_dt * math.sin(hm)
            nb = gather(ox, oy, r + step + drift, h, nx, ny, box_start, box_item, near, cap)
            nd = -1
            if nb >= 0:
                nd = gather(ox, oy, d_reach + step + drift + moved[0], h, nx, ny, cell_start,
                            cell_item, near[nb:], cap - nb)
            if nd < 0:  # more than the work array holds: the full functions
                nb = -1
            if nb >= 0 and _clear_near(px, py, i, pose, r, width, height, rects, stations,
                                       station_r, near, nb, nd, n_st):
                pose[_U(i), 0] = px
                pose[_U(i), 1] = py
            else:
                qx, qy, far = px, py, _INF_DRIFT
                if nb >= 0:
                    qx, qy, far = _resolve_near(px, py, ox, oy, i, pose, r, width, height, rects,
                                                stations, station_r, near, nb, nd, n_st)
                if far <= step + drift:
                    ok = _free_near(qx, qy, i, pose, r, width, height, rects, stations,
                                    station_r, near, nb, nd, n_st)
                else:
                    qx, qy = _resolve(px, py, ox, oy, i, pose, r, width, height, rects, stations,
                                      station_r)
                    ok = _free(qx, qy, i, pose, r, width, height, rects, stations, station_r)
                if ok:
                    pose[_U(i), 0] = qx
                    pose[_U(i), 1] = qy
            h_ = h_ + w * h_dt
            if h_ >= math.pi or h_ < -math.pi:
                h_ -= 2 * math.pi * math.floor((h_ + math.pi) / (2 * math.pi))
            pose[_U(i), 2] = h_
        dx = pose[_U(i), 0] - built[_U(n_st + i), 0]
        dy = pose[_U(i), 1] - built[_U(n_st + i), 1]
        moved[0] = max(moved[0], math.sqrt(dx * dx + dy * dy))


_INF_DRIFT = math.inf
