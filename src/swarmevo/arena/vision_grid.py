"""Exact vision in a large arena: only what can be seen is visited (docs/spec.md §4.6,
docs/design.md "Vision").

The same sensor as :mod:`swarmevo.arena.vision` (the same tangent intervals,
depth tests, tie rule and wall integral), for arenas with many discs and boxes
held in a :mod:`swarmevo.arena.grid`:

1. **Front to back, until covered.** The cells are visited in square rings
   around the observer's cell (ring k: the cells k cells away), only those that
   the view cone, grown by the largest disc radius, meets (each side of a ring
   cut first to the interval of cells it can meet, :func:`_side_span`). Every disc or box
   found in the cone becomes a candidate with its tangent interval, an upper
   bound on its depth anywhere over that interval (a disc: the distance of its
   centre; a box: of its farthest corner) and a lower bound (the distance of its
   nearest point). After ring k, nothing not yet found is nearer than
   ``k h - r_max``; a candidate whose upper bound is below that is removed from
   the uncovered gaps of the view (sorted open intervals in tangent space,
   :func:`_cover`). A candidate or a whole cell whose interval meets no gap is
   hidden and dropped (:func:`_hidden`, :func:`_cell_hidden`); once no gap is
   left, nothing farther can show anywhere in the view, and the search stops
   (occlusion culling). It also stops when a ring has no cell in the cone inside
   the arena.
2. **Sort.** The events (bin edges, candidate tangents) are bucket-sorted by
   tangent, stable (:func:`_bucket_sort`): O(c) for c candidates spread over the
   view.
3. **Sweep.** Up to 64 candidates, those covering the current interval are the
   set bits of a word and each one's depth is tested; beyond that they are kept
   in a binary heap ordered by their lower depth bounds, and an interval's
   nearest is found by visiting the heap from its root and skipping every subtree
   whose root's bound exceeds the best depth found so far (a branch and bound,
   exact).

Nearest is decided as in :mod:`~swarmevo.arena.vision`: the smallest depth,
and between equal depths the first in the order discs (by row), then boxes,
so the colour seen in every direction is the one the full sweep finds. The
intervals differ (culled candidates add no events), so the sums are equal up
to rounding, not bit for bit; the kernel uses this path only for arenas too
large for the other (:data:`GRID_MIN_OBJECTS`), so the paper's arena keeps its
bits.
"""

from __future__ import annotations

import math

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from swarmevo._jit import U as _U
from swarmevo._jit import kernel
from swarmevo.arena.grid import cell_index
from swarmevo.arena.vision import (
    _BIT_INDEX,
    _HDR,
    _INF,
    _MASK_BITS,
    _MAX_BINS,
    _MIN_DT,
    _ONE,
    _bin_tangents,
    _depth,
    _perim,
    _silhouette,
    _wall_integral,
    fast_atan,
)

#: An arena with at least this many discs and boxes uses the grid (kernel, batch).
GRID_MIN_OBJECTS = 128
# per candidate: code, t_lo, t_hi, fx, fy, q, r, g, b (as vision._REC), then the lower
# and upper bounds of its depth, and its tie key (discs by row, then boxes)
_REC = 12
_STAMP = _HDR - 1  # header slot: views computed with this scratch (box stamps)
# a lower depth bound is lowered by this fraction so that rounding cannot prune the
# candidate that the depth test would find nearest
_LB_SLACK = 1e-9


@kernel(error_model="numpy")
def vision_grid_scratch_size(n_discs, n_boxes):
    """Scratch length for :func:`vision_grid_bins` (docs/spec.md §4.6)."""
    n_obj = n_discs + n_boxes
    n_ev = 2 * n_obj + _MAX_BINS + 1
    return _HDR + _REC * n_obj + 8 * n_ev + 5 * n_obj + n_boxes + 2 * n_obj + 5


@kernel(inline="always", error_model="numpy")
def _cell_outside(cx, cy, e, ch, sh, lx, ly, rtx, rty):
    """True when a square of half side e centred at (cx, cy) (observer frame
    origin, world axes) lies wholly behind or beyond an edge line of the cone."""
    return (cx * ch + cy * sh + e * (abs(ch) + abs(sh)) < 0.0) | (
        cx * lx + cy * ly - e * (abs(lx) + abs(ly)) > 0.0) | (
        cx * rtx + cy * rty + e * (abs(rtx) + abs(rty)) < 0.0)


@kernel(inline="always", error_model="numpy")
def _half_line(u, w, lo, hi):
    """``[lo, hi]`` cut to where ``u x >= w``."""
    if u > 0.0:
        lo = max(lo, w / u)
    elif u < 0.0:
        hi = min(hi, w / u)
    elif w > 0.0:
        hi = -_INF
    return lo, hi


@kernel(inline="always", error_model="numpy")
def _side_span(a0, a1, c_fixed, p_free, h, e, u_h, v_h, u_l, v_l, u_r, v_r):
    """The cells ``a0 .. a1`` of one side of a ring (one coordinate ``c_fixed`` of their
    centres fixed, relative to the observer; the other ``(a + 0.5) h - p_free``) cut
    to those that :func:`_cell_outside` may keep: each of its three tests is linear
    along the side, so they are an interval. One cell of slack each way makes rounding
    harmless; the caller still tests every cell, so it visits the same cells in the same
    order as a walk of the whole side, and nothing when the interval is empty. A
    bound that is not a number keeps the whole side."""
    lo = -_INF
    hi = _INF
    # not behind: x u_h + c v_h + e (|u_h| + |v_h|) >= 0
    lo, hi = _half_line(u_h, -(c_fixed * v_h + e * (abs(u_h) + abs(v_h))), lo, hi)
    # not beyond the left edge: x u_l + c v_l - e (|u_l| + |v_l|) <= 0
    lo, hi = _half_line(-u_l, c_fixed * v_l - e * (abs(u_l) + abs(v_l)), lo, hi)
    # not beyond the right edge: x u_r + c v_r + e (|u_r| + |v_r|) >= 0
    lo, hi = _half_line(u_r, -(c_fixed * v_r + e * (abs(u_r) + abs(v_r))), lo, hi)
    f_lo = (lo + p_free) / h - 0.5 - 1.0
    f_hi = (hi + p_free) / h - 0.5 + 1.0
    if f_lo > a0:
        a0 = int(min(f_lo, a1 + 1.0))
    if f_hi < a1:
        a1 = int(math.floor(max(f_hi, a0 - 1.0)))
    return a0, a1


@kernel(inline="always", error_model="numpy")
def _cover(scratch, gp, n_g, lo, hi):
    """Remove [lo, hi] from the sorted, disjoint open gaps ``(a, b)`` at
    ``scratch[gp:]`` (pairs); returns their number. A gap narrower than
    vision._MIN_DT is dropped: the sweep gives such an interval no weight."""
    # first gap ending after lo, last gap starting before hi (binary searches)
    i0 = 0
    i1 = n_g
    while i0 < i1:
        mid = (i0 + i1) >> 1
        if scratch[_U(gp + 2 * mid + 1)] > lo:
            i1 = mid
        else:
            i0 = mid + 1
    j0 = i0
    j1 = n_g
    while j0 < j1:
        mid = (j0 + j1) >> 1
        if scratch[_U(gp + 2 * mid)] < hi:
            j0 = mid + 1
        else:
            j1 = mid
    last = j0 - 1  # gaps i0 .. last meet [lo, hi]
    if last < i0:
        return n_g
    n_new = 0
    a_left = scratch[_U(gp + 2 * i0)]
    b_right = scratch[_U(gp + 2 * last + 1)]
    keep_left = lo - a_left >= _MIN_DT
    keep_right = b_right - hi >= _MIN_DT
    if keep_left:
        n_new += 1
    if keep_right:
        n_new += 1
    removed = last - i0 + 1
    shift = n_new - removed
    if shift > 0:
        for g in range(n_g - 1, last, -1):
            scratch[_U(gp + 2 * (g + shift))] = scratch[_U(gp + 2 * g)]
            scratch[_U(gp + 2 * (g + shift) + 1)] = scratch[_U(gp + 2 * g + 1)]
    elif shift < 0:
        for g in range(last + 1, n_g):
            scratch[_U(gp + 2 * (g + shift))] = scratch[_U(gp + 2 * g)]
            scratch[_U(gp + 2 * (g + shift) + 1)] = scratch[_U(gp + 2 * g + 1)]
    w = i0
    if keep_left:
        scratch[_U(gp + 2 * w)] = a_left
        scratch[_U(gp + 2 * w + 1)] = lo
        w += 1
    if keep_right:
        scratch[_U(gp + 2 * w)] = hi
        scratch[_U(gp + 2 * w + 1)] = b_right
    return n_g + shift


@kernel(inline="always", error_model="numpy")
def _hidden(scratch, gp, n_g, lo, hi):
    """True when no gap meets the open interval (lo, hi): everything there is
    covered by something nearer than what is found now (module docstring)."""
    i0 = 0
    i1 = n_g
    while i0 < i1:
        mid = (i0 + i1) >> 1
        if scratch[_U(gp + 2 * mid + 1)] > lo:
            i1 = mid
        else:
            i0 = mid + 1
    return i0 >= n_g or scratch[_U(gp + 2 * i0)] >= hi


@kernel(inline="always", error_model="numpy")
def _cell_hidden(scratch, gp, n_g, cx, cy, e, ch, sh):
    """True when the square of half side e at (cx, cy) (observer at the origin)
    lies in front of the observer and its tangent interval is wholly covered."""
    t_lo = _INF
    t_hi = -_INF
    for corner in range(4):
        x = cx + (e if corner & 1 else -e)
        y = cy + (e if corner & 2 else -e)
        fx = x * ch + y * sh
        if fx <= 0.0:
            return False
        t = (y * ch - x * sh) / fx
        t_lo = min(t_lo, t)
        t_hi = max(t_hi, t)
    return _hidden(scratch, gp, n_g, t_lo, t_hi)


@kernel(inline="always", error_model="numpy")
def _add_candidate(scratch, n_c, code, key, t_lo, t_hi, fx, fy, q, col, ci, lb, ub, et, ea, ec,
                   n_ev, big_t):
    c = _HDR + _REC * n_c
    scratch[_U(c)] = code
    scratch[_U(c + 1)] = t_lo
    scratch[_U(c + 2)] = t_hi
    scratch[_U(c + 3)] = fx
    scratch[_U(c + 4)] = fy
    scratch[_U(c + 5)] = q
    scratch[_U(c + 6)] = col[_U(ci), 0]
    scratch[_U(c + 7)] = col[_U(ci), 1]
    scratch[_U(c + 8)] = col[_U(ci), 2]
    scratch[_U(c + 9)] = lb
    scratch[_U(c + 10)] = ub
    scratch[_U(c + 11)] = key
    if -big_t < t_lo:
        scratch[_U(et + n_ev)] = t_lo
        scratch[_U(ea + n_ev)] = fast_atan(t_lo)
        scratch[_U(ec + n_ev)] = 2.0 * n_c
        n_ev += 1
    if t_hi < big_t:
        scratch[_U(et + n_ev)] = t_hi
        scratch[_U(ea + n_ev)] = fast_atan(t_hi)
        scratch[_U(ec + n_ev)] = 2.0 * n_c + 1.0
        n_ev += 1
    return n_ev


@kernel(inline="always", error_model="numpy")
def _disc_in_view(scratch, i, px, py, ch, sh, self_idx, discs, disc_col, big_t, sec, et, ea, ec,
                  n_ev, n_c, gp, n_g):
    """Disc row i as a candidate when it is in the cone (vision._disc_candidates'
    test and tangents); returns (n_ev, n_c)."""
    if i == self_idx:
        return n_ev, n_c
    r = discs[_U(i), 2]
    rx = discs[_U(i), 0] - px
    ry = discs[_U(i), 1] - py
    fx = rx * ch + ry * sh
    fy = ry * ch - rx * sh
    if (fx < -r) | (fy - big_t * fx > r * sec) | (fy + big_t * fx < -r * sec):
        return n_ev, n_c
    q = fx * fx + fy * fy - r * r
    if q <= 0.0:
        t_lo = -_INF
        t_hi = _INF
        lb = 0.0
        ub = 0.0
    else:
        s = math.sqrt(q)
        vx = fx * s + fy * r
        vy = fy * s - fx * r
        lx = fx * s - fy * r
        ly = fy * s + fx * r
        if vx <= 0.0 and lx <= 0.0:
            return n_ev, n_c
        t_lo = vy / vx if vx > 0.0 else -_INF
        t_hi = ly / lx if lx > 0.0 else _INF
        d = math.sqrt(fx * fx + fy * fy)
        lb = max(d - r, 0.0)
        ub = d
    if t_lo >= big_t or t_hi <= -big_t or _hidden(scratch, gp, n_g, t_lo, t_hi):
        return n_ev, n_c
    n_ev = _add_candidate(scratch, n_c, float(i), float(i), t_lo, t_hi, fx, fy, q, disc_col, i,
                          lb, ub, et, ea, ec, n_ev, big_t)
    return n_ev, n_c + 1


@kernel(inline="always", error_model="numpy")
def _box_in_view(scratch, j, n_d, px, py, ch, sh, boxes, box_col, big_t, lx, ly, rtx, rty, et,
                 ea, ec, n_ev, n_c, gp, n_g):
    """Box j as a candidate when it is in the cone (vision._box_candidates' test and
    silhouette); returns (n_ev, n_c)."""
    uj = _U(j)
    x0 = boxes[uj, 0]
    y0 = boxes[uj, 1]
    x1 = boxes[uj, 2]
    y1 = boxes[uj, 3]
    hw = 0.5 * (x1 - x0)
    hh = 0.5 * (y1 - y0)
    cx = x0 + hw - px
    cy = y0 + hh - py
    if (cx * ch + cy * sh + hw * abs(ch) + hh * abs(sh) < 0.0) | (
            cx * lx + cy * ly - hw * abs(lx) - hh * abs(ly) > 0.0) | (
            cx * rtx + cy * rty + hw * abs(rtx) + hh * abs(rty) < 0.0):
        return n_ev, n_c
    inside, ax, ay, bx, by = _silhouette(px, py, x0, y0, x1, y1)
    if inside:
        t_lo = -_INF
        t_hi = _INF
        lb = 0.0
        ub = 0.0
    else:
        rx = ax - px
        ry = ay - py
        afx = rx * ch + ry * sh
        afy = ry * ch - rx * sh
        rx = bx - px
        ry = by - py
        bfx = rx * ch + ry * sh
        bfy = ry * ch - rx * sh
        if afx * bfy - afy * bfx < 0.0:
            afx, afy, bfx, bfy = bfx, bfy, afx, afy
        if afx <= 0.0 and bfx <= 0.0:
            return n_ev, n_c
        t_lo = afy / afx if afx > 0.0 else -_INF
        t_hi = bfy / bfx if bfx > 0.0 else _INF
        gx = max(x0 - px, 0.0, px - x1)
        gy = max(y0 - py, 0.0, py - y1)
        lb = math.sqrt(gx * gx + gy * gy)
        fx_ = max(abs(x0 - px), abs(x1 - px))
        fy_ = max(abs(y0 - py), abs(y1 - py))
        ub = math.sqrt(fx_ * fx_ + fy_ * fy_)
    if t_lo >= big_t or t_hi <= -big_t or _hidden(scratch, gp, n_g, t_lo, t_hi):
        return n_ev, n_c
    n_ev = _add_candidate(scratch, n_c, float(-1 - j), float(n_d + j), t_lo, t_hi, 0.0, 0.0,
                          0.0, box_col, j, lb, ub, et, ea, ec, n_ev, big_t)
    return n_ev, n_c + 1


@kernel(inline="always", error_model="numpy")
def _bucket_sort(scratch, et, ea, ec, tt, ta, tc, bk, n, big_t):
    """Stable sort of the events (et, ea, ec)[0:n] by tangent into (tt, ta, tc).

    The events lie in ``[-big_t, big_t]``: a counting sort by equal buckets of the
    tangent (about two events a bucket, ``bk`` their counts), then an insertion
    pass, which moves an event only past those of its own bucket. Both steps keep
    equal tangents in their order, so the result is that of any stable sort, in
    O(n) for events spread over the view, where a merge sort takes n log n steps,
    most of them a branch no predictor learns.
    """
    nb = (n >> 1) + 1
    for q in range(nb + 1):
        scratch[_U(bk + q)] = 0.0
    scale = nb / (2.0 * big_t)
    top = nb - 1.0
    for k in range(n):
        v = (scratch[_U(et + k)] + big_t) * scale
        q = int(min(v, top)) if v >= 0.0 else 0
        scratch[_U(bk + q + 1)] += 1.0
    for q in range(nb):
        scratch[_U(bk + q + 1)] += scratch[_U(bk + q)]
    for k in range(n):
        v = (scratch[_U(et + k)] + big_t) * scale
        q = int(min(v, top)) if v >= 0.0 else 0
        d = int(scratch[_U(bk + q)])
        scratch[_U(bk + q)] = d + 1.0
        scratch[_U(tt + d)] = scratch[_U(et + k)]
        scratch[_U(ta + d)] = scratch[_U(ea + k)]
        scratch[_U(tc + d)] = scratch[_U(ec + k)]
    for k in range(1, n):
        x = scratch[_U(tt + k)]
        if not scratch[_U(tt + k - 1)] > x:
            continue
        xa = scratch[_U(ta + k)]
        xc = scratch[_U(tc + k)]
        j = k
        while j > 0 and scratch[_U(tt + j - 1)] > x:
            scratch[_U(tt + j)] = scratch[_U(tt + j - 1)]
            scratch[_U(ta + j)] = scratch[_U(ta + j - 1)]
            scratch[_U(tc + j)] = scratch[_U(tc + j - 1)]
            j -= 1
        scratch[_U(tt + j)] = x
        scratch[_U(ta + j)] = xa
        scratch[_U(tc + j)] = xc


@kernel(inline="always", error_model="numpy")
def _lb(scratch, m):
    return scratch[_U(_HDR + _REC * m + 9)]


@kernel(inline="always", error_model="numpy")
def _heap_push(scratch, hp, hpos, n, m):
    """Insert candidate m into the heap (ordered by lower depth bound); returns its size."""
    key = _lb(scratch, m)
    j = n
    while j > 0:
        parent = (j - 1) >> 1
        pm = int(scratch[_U(hp + parent)])
        if _lb(scratch, pm) <= key:
            break
        scratch[_U(hp + j)] = pm
        scratch[_U(hpos + pm)] = j
        j = parent
    scratch[_U(hp + j)] = m
    scratch[_U(hpos + m)] = j
    return n + 1


@kernel(inline="always", error_model="numpy")
def _heap_remove(scratch, hp, hpos, n, m):
    """Remove candidate m from the heap; returns its size."""
    j = int(scratch[_U(hpos + m)])
    n -= 1
    scratch[_U(hpos + m)] = -1.0
    if j == n:
        return n
    last = int(scratch[_U(hp + n)])
    key = _lb(scratch, last)
    # up
    while j > 0:
        parent = (j - 1) >> 1
        pm = int(scratch[_U(hp + parent)])
        if _lb(scratch, pm) <= key:
            break
        scratch[_U(hp + j)] = pm
        scratch[_U(hpos + pm)] = j
        j = parent
    # down
    while True:
        a = 2 * j + 1
        if a >= n:
            break
        b = a + 1
        ca = int(scratch[_U(hp + a)])
        child = a
        cm = ca
        if b < n:
            cb = int(scratch[_U(hp + b)])
            if _lb(scratch, cb) < _lb(scratch, ca):
                child = b
                cm = cb
        if _lb(scratch, cm) >= key:
            break
        scratch[_U(hp + j)] = cm
        scratch[_U(hpos + cm)] = j
        j = child
    scratch[_U(hp + j)] = last
    scratch[_U(hpos + last)] = j
    return n


@kernel(inline="always", error_model="numpy")
def _nearest_in_heap(scratch, hp, n_h, stack, t, vv, dx, dy, px, py, boxes):
    """The record of the nearest covering candidate (ties: the smaller key), by a
    pruned walk of the heap: a subtree whose root's lower bound exceeds the best
    depth found holds nothing nearer (docs/design.md "Vision")."""
    root = int(scratch[_U(hp)])
    if n_h == 1:
        return _HDR + _REC * root
    norm = math.sqrt(vv)  # depths are in units of |(1, t)|, bounds in metres
    best = _INF
    best_key = _INF
    best_c = _HDR + _REC * root
    n_s = 1
    scratch[_U(stack)] = 0.0
    while n_s > 0:
        n_s -= 1
        j = int(scratch[_U(stack + n_s)])
        m = int(scratch[_U(hp + j)])
        c = _HDR + _REC * m
        if scratch[_U(c + 9)] * (1.0 - _LB_SLACK) > best * norm:
            continue
        s = _depth(scratch, c, t, vv, dx, dy, px, py, boxes)
        key = scratch[_U(c + 11)]
        if s < best or (s == best and key < best_key):
            best = s
            best_key = key
            best_c = c
        a = 2 * j + 1
        if a < n_h:
            scratch[_U(stack + n_s)] = a
            n_s += 1
            if a + 1 < n_h:
                scratch[_U(stack + n_s)] = a + 1
                n_s += 1
    return best_c


@kernel(error_model="numpy")
def _vision_grid_core(px, py, ch, sh, self_idx, width, height, stripe_len, wall_col, boxes,
                      box_col, discs, disc_col, fov, n_bins, out, off, scratch, h, nx, ny, r_max,
                      cell_start, cell_item, box_start, box_item):
    """Fill out[off : off + 3*n_bins] (docs/spec.md §4.6) from the grid: the
    candidates front to back until the view is covered, then sort and sweep
    (module docstring)."""
    n_d = discs.shape[0]
    n_b = boxes.shape[0]
    if n_bins > _MAX_BINS or n_bins < 1:
        raise ValueError("vision: n_bins must be in 1..16")
    if scratch.shape[0] < vision_grid_scratch_size(n_d, n_b):
        raise ValueError("vision: scratch too short, see vision_grid_scratch_size")
    half = 0.5 * fov
    binw = fov / n_bins
    big_t, sec = _bin_tangents(scratch, fov, n_bins)
    n_obj = n_d + n_b
    n_evmax = 2 * n_obj + _MAX_BINS + 1
    et = _HDR + _REC * n_obj
    ea = et + n_evmax
    ep = ea + n_evmax
    ec = ep + n_evmax
    tt = ec + n_evmax
    ta = tt + n_evmax
    tc = ta + n_evmax
    bk = tc + n_evmax  # bucket counts of the sort
    cs = bk + n_evmax + 1  # candidate states
    hpos = cs + n_obj  # heap position of a candidate, -1 outside
    hp = hpos + n_obj  # the heap (candidate numbers)
    stack = hp + n_obj
    pend = stack + n_obj  # candidates not yet counted in the coverage
    stamp = pend + n_obj  # per box: the view that last met it
    view = scratch[_U(_STAMP)] + 1.0
    if not (view >= 1.0 and view < 1e15):
        view = 1.0
        for j in range(n_b):
            scratch[_U(stamp + j)] = 0.0
    scratch[_U(_STAMP)] = view
    n_ev = 0
    for k in range(n_bins + 1):
        scratch[_U(et + n_ev)] = scratch[_U(5 + k)]
        scratch[_U(ea + n_ev)] = binw * k - half
        scratch[_U(ec + n_ev)] = -1.0
        n_ev += 1
    # edge lines of the cone (vision._box_candidates)
    lx = -sh - big_t * ch
    ly = ch - big_t * sh
    rtx = -sh + big_t * ch
    rty = ch + big_t * sh
    e = 0.5 * h + r_max
    ci = cell_index(px, h, nx)
    cj = cell_index(py, h, ny)
    k_max = max(ci, nx - 1 - ci, cj, ny - 1 - cj)
    n_c = 0
    n_p = 0  # pending candidates
    n_seen = 0
    gp = stamp + n_b  # the parts of the view not yet covered, (a, b) pairs
    scratch[_U(gp)] = -big_t
    scratch[_U(gp + 1)] = big_t
    n_g = 1
    for k in range(k_max + 1):
        met = False
        # ring k: rows cj - k and cj + k in full, columns ci - k and ci + k between
        for side in range(4):
            if side < 2:
                j = cj - k if side == 0 else cj + k
                if j < 0 or j >= ny or (side == 1 and k == 0):
                    continue
                a0 = max(ci - k, 0)
                a1 = min(ci + k, nx - 1)
            else:
                i = ci - k if side == 2 else ci + k
                if i < 0 or i >= nx or k == 0:
                    continue
                a0 = max(cj - k + 1, 0)
                a1 = min(cj + k - 1, ny - 1)
            if side < 2:
                cy = (j + 0.5) * h - py
                a0, a1 = _side_span(a0, a1, cy, px, h, e, ch, sh, lx, ly, rtx, rty)
            else:
                cx = (i + 0.5) * h - px
                a0, a1 = _side_span(a0, a1, cx, py, h, e, sh, ch, ly, lx, rty, rtx)
            for a in range(a0, a1 + 1):
                if side < 2:
                    i = a
                else:
                    j = a
                cx = (i + 0.5) * h - px
                cy = (j + 0.5) * h - py
                if _cell_outside(cx, cy, e, ch, sh, lx, ly, rtx, rty):
                    continue
                met = True
                if k > 1 and _cell_hidden(scratch, gp, n_g, cx, cy, e, ch, sh):
                    continue
                c = i + nx * j
                for q in range(cell_start[_U(c)], cell_start[_U(c + 1)]):
                    n_ev, n_c = _disc_in_view(scratch, cell_item[_U(q)], px, py, ch, sh,
                                              self_idx, discs, disc_col, big_t, sec, et, ea, ec,
                                              n_ev, n_c, gp, n_g)
                for q in range(box_start[_U(c)], box_start[_U(c + 1)]):
                    b = box_item[_U(q)]
                    if scratch[_U(stamp + b)] == view:
                        continue
                    scratch[_U(stamp + b)] = view
                    n_ev, n_c = _box_in_view(scratch, b, n_d, px, py, ch, sh, boxes, box_col,
                                             big_t, lx, ly, rtx, rty, et, ea, ec, n_ev, n_c, gp,
                                             n_g)
        if not met:
            break
        for m in range(n_seen, n_c):  # the new candidates wait for their bound
            scratch[_U(pend + n_p)] = m
            n_p += 1
        n_seen = n_c
        # nothing not yet found lies nearer than k h - r_max
        reach = k * h - r_max
        kept = 0
        for w in range(n_p):
            m = int(scratch[_U(pend + w)])
            rc = _HDR + _REC * m
            if scratch[_U(rc + 10)] < reach:
                n_g = _cover(scratch, gp, n_g, scratch[_U(rc + 1)], scratch[_U(rc + 2)])
            else:
                scratch[_U(pend + kept)] = m
                kept += 1
        n_p = kept
        if n_g == 0:
            break
    _bucket_sort(scratch, et, ea, ec, tt, ta, tc, bk, n_ev, big_t)
    _grid_shade(px, py, ch, sh, width, height, stripe_len, wall_col, boxes, fov, n_bins, out,
                off, scratch, tt, ta, ep, tc, cs, hpos, hp, stack, n_ev, n_c, big_t)


@kernel(inline="always", error_model="numpy")
def _nearest_in_mask(scratch, mask, n_cov, one, t, vv, dx, dy, px, py, boxes):
    """The record of the nearest of the ``n_cov`` candidates whose bits are set in
    ``mask`` (ties: the smaller key; ``one``: the candidate when it is the only one)."""
    if n_cov == 1:
        return _HDR + _REC * one
    best = _INF
    best_key = _INF
    best_c = _HDR
    mm = mask
    for _ in range(n_cov):
        m = trailing_zeros(mm)
        mm &= mm - _ONE
        c = _HDR + _REC * int(m)
        s = _depth(scratch, c, t, vv, dx, dy, px, py, boxes)
        key = scratch[_U(c + 11)]
        if s < best or (s == best and key < best_key):
            best = s
            best_key = key
            best_c = c
    return best_c


@kernel(inline="always", error_model="numpy")
def _grid_shade(px, py, ch, sh, width, height, stripe_len, wall_col, boxes, fov, n_bins, out, off,
                scratch, et, ea, ep, ec, cs, hpos, hp, stack, n_ev, n_c, big_t):
    """vision._shade with the covering candidates as bits of a word (at most
    :data:`~swarmevo.arena.vision._MASK_BITS` candidates) or in a heap (module docstring):
    either way the nearest of them, ties to the smaller key, so the same colour."""
    binw = fov / n_bins
    for k in range(3 * n_bins):
        out[_U(off + k)] = 0.0
    for k in range(n_ev):
        scratch[_U(ep + k)] = -1.0
    use_mask = n_c <= _MASK_BITS
    mask = np.uint64(0)  # with use_mask: bit m set = candidate m covers the interval
    one = 0  # with use_mask: the sum of the covering candidates (the one, when alone)
    n_h = 0  # covering candidates (in the heap without use_mask)
    for m in range(n_c):
        scratch[_U(hpos + m)] = -1.0
        on = not (-big_t < scratch[_U(_HDR + _REC * m + 1)])
        scratch[_U(cs + m)] = 1.0 if on else 0.0
        if on:
            if use_mask:
                mask |= _ONE << np.uint64(m & _BIT_INDEX)
                one += m
                n_h += 1
            else:
                n_h = _heap_push(scratch, hp, hpos, n_h, m)
    edges = 0
    for k in range(n_ev - 1):
        code = scratch[_U(ec + k)]
        if code < 0.0:
            edges += 1
        else:
            m = int(code) >> 1
            before = scratch[_U(cs + m)]
            after = before + (-1.0 if int(code) & 1 else 1.0)
            scratch[_U(cs + m)] = after
            if use_mask:
                bit = _ONE << np.uint64(m & _BIT_INDEX)
                if after == 1.0:
                    mask |= bit
                    one += m
                    n_h += 1
                elif before == 1.0:
                    mask &= ~bit
                    one -= m
                    n_h -= 1
            elif after == 1.0:
                n_h = _heap_push(scratch, hp, hpos, n_h, m)
            elif before == 1.0:
                n_h = _heap_remove(scratch, hp, hpos, n_h, m)
        t_a = scratch[_U(et + k)]
        t_b = scratch[_U(et + k + 1)]
        if t_b - t_a < _MIN_DT:
            continue
        a_a = scratch[_U(ea + k)]
        a_b = scratch[_U(ea + k + 1)]
        b = min(max(n_bins - edges, 0), n_bins - 1)
        o = off + 3 * b
        w = a_b - a_a
        if n_h > 0:
            t = 0.5 * (t_a + t_b)
            vv = 1.0 + t * t
            dx = ch - t * sh
            dy = sh + t * ch
            if use_mask:
                best_c = _nearest_in_mask(scratch, mask, n_h, one, t, vv, dx, dy, px, py, boxes)
            else:
                best_c = _nearest_in_heap(scratch, hp, n_h, stack, t, vv, dx, dy, px, py, boxes)
            out[_U(o)] += w * scratch[_U(best_c + 6)]
            out[_U(o + 1)] += w * scratch[_U(best_c + 7)]
            out[_U(o + 2)] += w * scratch[_U(best_c + 8)]
        else:
            pa = scratch[_U(ep + k)]
            if pa < 0.0:
                pa = _perim(px, py, ch - t_a * sh, sh + t_a * ch, width, height)
            pb = _perim(px, py, ch - t_b * sh, sh + t_b * ch, width, height)
            scratch[_U(ep + k + 1)] = pb
            _wall_integral(px, py, ch, sh, t_a, a_a, pa, t_b, a_b, pb, width, height,
                           stripe_len, wall_col, out, o)
    inv = 1.0 / binw
    for k in range(3 * n_bins):
        out[_U(off + k)] *= inv


@kernel(error_model="numpy")
def vision_grid_bins(px, py, heading, self_idx, width, height, stripe_len, wall_col, boxes,
                     box_col, discs, disc_col, fov, n_bins, out, scratch, h, nx, ny, r_max,
                     cell_start, cell_item, box_start, box_item):
    """:func:`swarmevo.arena.vision.vision_bins` from a grid (docs/spec.md §4.6):
    ``h, nx, ny`` and the tables of :mod:`swarmevo.arena.grid` built from these
    ``discs`` and ``boxes``; ``r_max`` at least every disc's radius."""
    _vision_grid_core(px, py, math.cos(heading), math.sin(heading), self_idx, width, height,
                      stripe_len, wall_col, boxes, box_col, discs, disc_col, fov, n_bins, out, 0,
                      scratch, h, nx, ny, r_max, cell_start, cell_item, box_start, box_item)
