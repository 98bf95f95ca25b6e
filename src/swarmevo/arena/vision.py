"""Exact vision sensor, compiled (docs/spec.md §4.6).

docs/spec.md §4: a 72 degree view centred on the heading, 9 pixels of 8 degrees (pixel 1
leftmost), each the mean over its angle of the colour of the nearest surface
seen from the robot centre; pixels 1-3, 4-6, 7-9 are averaged into left,
middle and right RGB. The mean of three equal-width pixel means is the mean
over the 24 degrees they cover, so the sensor computes the three group means
directly (`n_bins=3`); `n_bins=9` gives the pixels themselves.

The result is exact (up to rounding), not sampled: between consecutive
angular events (bin edges, disc tangents, box silhouette corners) the visible
object is constant, so one visibility query per interval, at any direction
inside it, gives its colour. The events are swept in order with each
candidate's state, so an interval knows which candidates cover it without
testing them all, and needs a depth test only where several overlap. An
interval that shows the arena wall is split at the stripe edges it spans, found from the perimeter coordinates of its two
ends (so only visible stripe edges cost anything).

Directions are handled in the robot frame (x' forward, y' left) by their
tangent ``t = y'/x'``: inside the field of view ``x' > 0``, so ``t`` is
monotonic in angle, needs no atan2 and never wraps. ``atan`` (an inlined
Cephes version) is taken once per event.

Public functions (all ``@kernel(error_model="numpy")``, see :mod:`swarmevo._jit`; callable
from njit code):

``vision(px, py, heading, self_idx, width, height, stripe_len, wall_col,
boxes, box_col, discs, disc_col, fov, out, scratch)``
    Fills ``out[0:9]`` with left R,G,B, middle R,G,B, right R,G,B.

``vision_bins(px, py, heading, self_idx, width, height, stripe_len, wall_col,
boxes, box_col, discs, disc_col, fov, n_bins, out, scratch)``
    Same, with ``n_bins`` equal bins (``n_bins=9``: the pixels), leftmost
    first: ``out[3*b + c]`` for bin ``b``, channel ``c``.

``vision_scratch_size(n_discs, n_boxes) -> int``
    Length of the float64 ``scratch`` array both need (``n_bins <= 16``).

Arguments:

- ``px, py, heading``: float, the observing robot's centre and heading (rad,
  CCW from +x).
- ``self_idx``: int, the observer's row in ``discs`` (excluded); -1 for none.
- ``width, height``: float, the arena ``[0, width] x [0, height]``.
- ``stripe_len``: float, stripe length along the perimeter, counted CCW from
  the lower-left corner (bottom wall first).
- ``wall_col``: float64[n_col, 3], stripe colours in order; stripe ``k`` has
  colour ``wall_col[k % n_col]`` (docs/spec.md §4.1: ``[[0,0,0],[0,1,0]]``).
- ``boxes``: float64[n_boxes, 4] rows ``(x0, y0, x1, y1)``, ``x0 < x1, y0 < y1``;
  ``box_col``: float64[n_boxes, 3].
- ``discs``: float64[n_discs, 3] rows ``(x, y, r)``: stations and robots in one
  array (e.g. stations first, then robots); ``disc_col``: float64[n_discs, 3],
  the colours at this tick (blinking = a different colour array).
- ``fov``: float, opening angle in radians (``0 < fov < pi``; docs/spec.md §1.2566).
- ``out``: float64 1-D, at least ``3*n_bins`` long (a row view is fine).
- ``scratch``: float64 1-D, at least ``vision_scratch_size(n_discs, n_boxes)``.

Nothing is allocated per call. Objects may overlap by about 1 mm (docs/spec.md §4's
collision tolerance); the error that causes is far below the 0.02 docs/spec.md §4.6 allows.
"""

from __future__ import annotations

import math

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from swarmevo._jit import U as _U
from swarmevo._jit import kernel

_MAX_BINS = 16
# scratch header: a cache of what depends on (fov, n_bins) only, so that the
# tangents of the bin edges are computed once per scratch array, not per call:
# [0] marker, [1] fov, [2] n_bins, [3] tan(fov/2), [4] 1/cos(fov/2), [5:] edge tangents
_HDR = 8 + _MAX_BINS
_MARK = 7.0e300  # an unlikely value for a zeroed or reused array
# per candidate object: code (disc i: i, box j: -1-j), t_lo, t_hi, fx, fy, q, and its
# colour at this tick (r, g, b: the sweep takes the winner's colour without asking
# whether it is a disc or a box)
_REC = 9
_INF = math.inf
# intervals narrower than this (in tan space) carry no measurable weight and
# would only expose the perimeter arithmetic to rounding
_MIN_DT = 1e-12
# the sweep keeps the covering candidates as bits of a word too, when they fit in one
# (_MASK_BITS candidates at most; the shift is kept in range by _BIT_INDEX either way)
_MASK_BITS = 64
_BIT_INDEX = 63
_ONE = np.uint64(1)


@kernel(error_model="numpy")
def vision_scratch_size(n_discs, n_boxes):
    """Scratch length for :func:`vision` / :func:`vision_bins` (docs/spec.md §4.6)."""
    n_obj = n_discs + n_boxes
    return _HDR + _REC * n_obj + 4 * (2 * n_obj + _MAX_BINS + 1) + n_obj


# Cephes atan (|error| <= 1 ulp, checked against math.atan in the tests); inlined
# by LLVM it costs about half of a libm call, and vision takes one per event.
_AP0 = -8.750608600031904122785e-1
_AP1 = -1.615753718733365076637e1
_AP2 = -7.500855792314704667340e1
_AP3 = -1.228866684490136173410e2
_AP4 = -6.485021904942025371773e1
_AQ0 = 2.485846490142306297962e1
_AQ1 = 1.650270098316988542046e2
_AQ2 = 4.328810604912902668951e2
_AQ3 = 4.853903996359136964868e2
_AQ4 = 1.945506571482613964425e2
_MOREBITS = 6.123233995736765886130e-17


@kernel(inline="always", error_model="numpy")
def fast_atan(x):
    """atan(x) for finite x, to 1 ulp (Cephes range reduction and rational fit)."""
    sign = 1.0
    if x < 0.0:
        x = -x
        sign = -1.0
    if x > 2.414213562373095:  # tan(3 pi / 8)
        y = 0.5 * math.pi
        extra = _MOREBITS
        x = -1.0 / x
    elif x <= 0.66:
        y = 0.0
        extra = 0.0
    else:
        y = 0.25 * math.pi
        extra = 0.5 * _MOREBITS
        x = (x - 1.0) / (x + 1.0)
    z = x * x
    num = (((_AP0 * z + _AP1) * z + _AP2) * z + _AP3) * z + _AP4
    den = ((((z + _AQ0) * z + _AQ1) * z + _AQ2) * z + _AQ3) * z + _AQ4
    return sign * (y + (x * (z * num / den) + x + extra))


@kernel(inline="always", error_model="numpy")
def _insert(scratch, et, ea, ec, n, t, a, code):
    """Insert event (t, angle a, code) into the sorted event list of length n; code
    -1: a bin edge, 2m: candidate m starts, 2m + 1: candidate m ends."""
    j = n
    while j > 0 and scratch[_U(et + j - 1)] > t:
        scratch[_U(et + j)] = scratch[_U(et + j - 1)]
        scratch[_U(ea + j)] = scratch[_U(ea + j - 1)]
        scratch[_U(ec + j)] = scratch[_U(ec + j - 1)]
        j -= 1
    scratch[_U(et + j)] = t
    scratch[_U(ea + j)] = a
    scratch[_U(ec + j)] = code
    return n + 1


@kernel(inline="always", error_model="numpy")
def _perim(px, py, dx, dy, width, height):
    """Perimeter coordinate (CCW from the lower-left corner) where the ray leaves the arena."""
    sx = _INF
    if dx > 0.0:
        sx = (width - px) / dx
    elif dx < 0.0:
        sx = -px / dx
    sy = _INF
    if dy > 0.0:
        sy = (height - py) / dy
    elif dy < 0.0:
        sy = -py / dy
    if sx < sy:
        y = min(max(py + sx * dy, 0.0), height)
        if dx > 0.0:
            return width + y  # right wall, going up
        return 2.0 * width + 2.0 * height - y  # left wall, going down
    x = min(max(px + sy * dx, 0.0), width)
    if dy < 0.0:
        return x  # bottom wall, going right
    return 2.0 * width + height - x  # top wall, going left


@kernel(inline="always", error_model="numpy")
def _wall_integral(px, py, ch, sh, t_a, a_a, pa, t_b, a_b, pb, width, height, stripe_len,
                   wall_col, out, o):
    """Add the angle-weighted stripe colours of the wall seen over [t_a, t_b] to out[o:o+3].

    pa, pb: perimeter coordinates where the directions t_a, t_b meet the wall.
    """
    per = 2.0 * (width + height)
    if pb < pa - 1e-9:
        pb += per  # the view runs CCW across the lower-left corner
    elif pb < pa:
        pb = pa
    n_col = wall_col.shape[0]
    a_prev = a_a
    t_prev = t_a
    # next stripe edge as (period start, index) so that every step advances,
    # whatever the rounding of pa
    base = math.floor(pa / per) * per
    k_next = math.floor((pa - base) / stripe_len) + 1.0
    # the current segment lies in stripe k_next - 1 of this period (two colours, the
    # paper's: a mask, not an integer division)
    k_cur = int(k_next - 1.0)
    ci = k_cur & 1 if n_col == 2 and k_cur >= 0 else k_cur % n_col
    while True:
        e_loc = k_next * stripe_len
        if e_loc >= per:
            e_loc = per  # the last stripe may be short; the period ends here
        e = base + e_loc
        if e >= pb:
            e = pb
            a_e = a_b
        else:
            q = e_loc if e_loc < per else 0.0
            if q < width:
                ex, ey = q, 0.0
            elif q < width + height:
                ex, ey = width, q - width
            elif q < 2.0 * width + height:
                ex, ey = 2.0 * width + height - q, height
            else:
                ex, ey = 0.0, per - q
            rx = ex - px
            ry = ey - py
            fx = rx * ch + ry * sh
            fy = ry * ch - rx * sh
            t_e = fy / fx if fx > 0.0 else t_b
            t_e = min(max(t_e, t_prev), t_b)
            a_e = min(max(fast_atan(t_e), a_prev), a_b)
            t_prev = t_e
        w = a_e - a_prev
        out[_U(o)] += w * wall_col[_U(ci), 0]
        out[_U(o + 1)] += w * wall_col[_U(ci), 1]
        out[_U(o + 2)] += w * wall_col[_U(ci), 2]
        if e >= pb:
            return
        a_prev = a_e
        if e_loc >= per:
            base += per
            k_next = 1.0
            ci = 0
        else:
            k_next += 1.0
            ci += 1
            if ci == n_col:
                ci = 0


@kernel(inline="always", error_model="numpy")
def _depth(scratch, c, t, vv, dx, dy, px, py, boxes):
    """Distance (in units of |(1, t)|) to candidate record c along direction t, known to hit it."""
    code = int(scratch[_U(c)])
    if code >= 0:
        q = scratch[_U(c + 5)]
        if q <= 0.0:
            return 0.0
        bb = scratch[_U(c + 3)] + t * scratch[_U(c + 4)]
        disc = max(bb * bb - vv * q, 0.0)
        return (bb - math.sqrt(disc)) / vv
    j = -1 - code
    sx = -_INF
    if dx > 0.0:
        sx = (boxes[_U(j), 0] - px) / dx
    elif dx < 0.0:
        sx = (boxes[_U(j), 2] - px) / dx
    sy = -_INF
    if dy > 0.0:
        sy = (boxes[_U(j), 1] - py) / dy
    elif dy < 0.0:
        sy = (boxes[_U(j), 3] - py) / dy
    return max(sx, sy, 0.0)


@kernel(inline="always", error_model="numpy")
def _bin_tangents(scratch, fov, n_bins):
    """The tangents of the cone and bin edges, cached in the scratch header (they only
    change with the field of view); returns (tan of the half angle, its secant)."""
    half = 0.5 * fov
    binw = fov / n_bins
    if not (scratch[0] == _MARK and scratch[1] == fov and scratch[2] == n_bins):
        big_t = math.tan(half)
        scratch[3] = big_t
        scratch[4] = math.sqrt(1.0 + big_t * big_t)
        scratch[5] = -big_t
        for k in range(1, n_bins):
            scratch[_U(5 + k)] = math.tan(binw * k - half)
        scratch[_U(5 + n_bins)] = big_t
        scratch[1] = fov
        scratch[2] = n_bins
        scratch[0] = _MARK
    return scratch[3], scratch[4]


@kernel(inline="always", error_model="numpy")
def _disc_candidates(px, py, ch, sh, self_idx, discs, disc_col, big_t, sec, scratch, et, ea, ec,
                     n_ev, n_c, near):
    """Record every disc (station, robot) inside the cone as a candidate with its
    tangent interval, and its tangents as events; returns (n_ev, n_c).

    First, without a branch per disc, the list of discs that may be inside the
    cone (most are not, at a 72 degree view, and which ones follows no pattern a
    branch predictor could learn), in the scratch area ``near`` that the sweep
    uses only later (its candidate states).
    """
    n_in = 0
    for i in range(discs.shape[0]):
        r = discs[_U(i), 2]
        rx = discs[_U(i), 0] - px
        ry = discs[_U(i), 1] - py
        fx = rx * ch + ry * sh
        fy = ry * ch - rx * sh
        # outside the cone: behind, or beyond either edge line by more than r
        outside = (i == self_idx) | (fx < -r) | (fy - big_t * fx > r * sec) | (
            fy + big_t * fx < -r * sec)
        scratch[_U(near + n_in)] = i
        n_in += 0 if outside else 1
    for k in range(n_in):
        i = int(scratch[_U(near + k)])
        r = discs[_U(i), 2]
        rx = discs[_U(i), 0] - px
        ry = discs[_U(i), 1] - py
        fx = rx * ch + ry * sh
        fy = ry * ch - rx * sh
        q = fx * fx + fy * fy - r * r
        if q <= 0.0:  # observer inside the disc: it fills the view
            t_lo = -_INF
            t_hi = _INF
        else:
            s = math.sqrt(q)
            vx = fx * s + fy * r  # right (clockwise) tangent direction
            vy = fy * s - fx * r
            lx = fx * s - fy * r  # left tangent direction
            ly = fy * s + fx * r
            if vx <= 0.0 and lx <= 0.0:
                continue  # both tangents behind: disc (< 180 deg wide) is behind
            # a tangent behind means the disc enters the front half-plane at -/+90 deg
            t_lo = vy / vx if vx > 0.0 else -_INF
            t_hi = ly / lx if lx > 0.0 else _INF
        if t_lo >= big_t or t_hi <= -big_t:
            continue
        c = _HDR + _REC * n_c
        scratch[_U(c)] = i
        scratch[_U(c + 1)] = t_lo
        scratch[_U(c + 2)] = t_hi
        scratch[_U(c + 3)] = fx
        scratch[_U(c + 4)] = fy
        scratch[_U(c + 5)] = q
        scratch[_U(c + 6)] = disc_col[_U(i), 0]
        scratch[_U(c + 7)] = disc_col[_U(i), 1]
        scratch[_U(c + 8)] = disc_col[_U(i), 2]
        if -big_t < t_lo:
            n_ev = _insert(scratch, et, ea, ec, n_ev, t_lo, fast_atan(t_lo), 2.0 * n_c)
        if t_hi < big_t:
            n_ev = _insert(scratch, et, ea, ec, n_ev, t_hi, fast_atan(t_hi), 2.0 * n_c + 1.0)
        n_c += 1
    return n_ev, n_c


@kernel(inline="always", error_model="numpy")
def _silhouette(px, py, x0, y0, x1, y1):
    """(inside, ax, ay, bx, by): the two corners bounding a box as seen from the
    observer's region (outside: one of 8 regions; inside: it fills the view)."""
    if px < x0:
        if py < y0:
            return False, x1, y0, x0, y1
        if py > y1:
            return False, x0, y0, x1, y1
        return False, x0, y0, x0, y1
    if px > x1:
        if py < y0:
            return False, x0, y0, x1, y1
        if py > y1:
            return False, x0, y1, x1, y0
        return False, x1, y0, x1, y1
    if py < y0:
        return False, x0, y0, x1, y0
    if py > y1:
        return False, x0, y1, x1, y1
    return True, x0, y0, x1, y1


@kernel(inline="always", error_model="numpy")
def _box_candidates(px, py, ch, sh, boxes, box_col, big_t, scratch, et, ea, ec, n_ev, n_c,
                    near):
    """Record every box inside the cone as a candidate (id ``-1 - j``) with its
    silhouette's tangent interval, and those tangents as events; returns (n_ev, n_c).

    A box wholly behind the observer or wholly beyond one edge line of the cone
    is skipped before its silhouette is computed (most boxes, at a 72 degree
    view): each test is a linear function of the position, whose extreme over
    the box is its value at the centre plus the half sizes times the absolute
    coefficients, so no corner is needed.
    """
    # edge lines through the observer: left L = fy - T fx, right Rt = fy + T fx
    lx = -sh - big_t * ch
    ly = ch - big_t * sh
    rtx = -sh + big_t * ch
    rty = ch + big_t * sh
    alx = abs(lx)
    aly = abs(ly)
    artx = abs(rtx)
    arty = abs(rty)
    ach = abs(ch)
    ash = abs(sh)
    n_in = 0
    for j in range(boxes.shape[0]):  # as for the discs: the list first, branch-free
        uj = _U(j)
        hw = 0.5 * (boxes[uj, 2] - boxes[uj, 0])
        hh = 0.5 * (boxes[uj, 3] - boxes[uj, 1])
        cx = boxes[uj, 0] + hw - px
        cy = boxes[uj, 1] + hh - py
        outside = (cx * ch + cy * sh + hw * ach + hh * ash < 0.0) | (
            cx * lx + cy * ly - hw * alx - hh * aly > 0.0) | (
            cx * rtx + cy * rty + hw * artx + hh * arty < 0.0)
        scratch[_U(near + n_in)] = j
        n_in += 0 if outside else 1
    for k in range(n_in):
        j = int(scratch[_U(near + k)])
        uj = _U(j)
        inside, ax, ay, bx, by = _silhouette(px, py, boxes[uj, 0], boxes[uj, 1], boxes[uj, 2],
                                             boxes[uj, 3])
        if inside:
            t_lo = -_INF
            t_hi = _INF
        else:
            rx = ax - px
            ry = ay - py
            afx = rx * ch + ry * sh
            afy = ry * ch - rx * sh
            rx = bx - px
            ry = by - py
            bfx = rx * ch + ry * sh
            bfy = ry * ch - rx * sh
            if afx * bfy - afy * bfx < 0.0:  # make a the clockwise (right) one
                afx, afy, bfx, bfy = bfx, bfy, afx, afy
            if afx <= 0.0 and bfx <= 0.0:
                continue
            t_lo = afy / afx if afx > 0.0 else -_INF
            t_hi = bfy / bfx if bfx > 0.0 else _INF
        if t_lo >= big_t or t_hi <= -big_t:
            continue
        c = _HDR + _REC * n_c
        scratch[_U(c)] = -1 - j
        scratch[_U(c + 1)] = t_lo
        scratch[_U(c + 2)] = t_hi
        scratch[_U(c + 6)] = box_col[uj, 0]
        scratch[_U(c + 7)] = box_col[uj, 1]
        scratch[_U(c + 8)] = box_col[uj, 2]
        if -big_t < t_lo:
            n_ev = _insert(scratch, et, ea, ec, n_ev, t_lo, fast_atan(t_lo), 2.0 * n_c)
        if t_hi < big_t:
            n_ev = _insert(scratch, et, ea, ec, n_ev, t_hi, fast_atan(t_hi), 2.0 * n_c + 1.0)
        n_c += 1
    return n_ev, n_c


@kernel(inline="always", error_model="numpy")
def _nearest(scratch, n_c, cs, n_cov, one, mask, use_mask, t, vv, dx, dy, px, py, boxes):
    """The record of the nearest of the ``n_cov`` candidates covering direction t (their
    state ``scratch[cs + m]`` is 1; ``one`` is the candidate when there is only one);
    a depth test only where several cover it, in candidate order, the first of
    equal depths winning.

    With ``use_mask`` the covering candidates are the set bits of ``mask`` (bit m:
    candidate m), visited lowest first, which is candidate order: the same tests in
    the same order as the scan over all states, without its branch per candidate
    (which candidates cover an interval follows no pattern a predictor can learn).
    """
    if n_cov == 1:
        return _HDR + _REC * one
    best = _INF
    best_c = _HDR
    if use_mask:
        mm = mask
        for _ in range(n_cov):
            m = trailing_zeros(mm)
            mm &= mm - _ONE
            c = _HDR + _REC * int(m)
            s = _depth(scratch, c, t, vv, dx, dy, px, py, boxes)
            better = s < best  # strict: the first of equal depths wins (and NaN never)
            best_c = c if better else best_c
            best = s if better else best
        return best_c
    for m in range(n_c):
        if scratch[_U(cs + m)] == 1.0:
            c = _HDR + _REC * m
            s = _depth(scratch, c, t, vv, dx, dy, px, py, boxes)
            if s < best:
                best = s
                best_c = c
    return best_c


@kernel(inline="always", error_model="numpy")
def _shade(px, py, ch, sh, width, height, stripe_len, wall_col, boxes, fov, n_bins, out, off,
           scratch, et, ea, ep, ec, cs, n_ev, n_c, big_t):
    """Integrate the colour of the nearest surface over every interval between events
    into its bin, then divide by the bin width: each bin's mean colour.

    The events are swept in order, keeping each candidate's state (+1 at its
    start, -1 at its end; 1 = it covers the interval, exactly when its open
    tangent interval holds the interval's midpoint), so an interval costs a
    depth test only where several candidates cover it.
    """
    binw = fov / n_bins
    for k in range(3 * n_bins):
        out[_U(off + k)] = 0.0
    for k in range(n_ev):
        scratch[_U(ep + k)] = -1.0
    n_cov = 0  # candidates with state 1
    one = 0  # sum of their indices: the candidate itself when n_cov == 1
    use_mask = n_c <= _MASK_BITS
    mask = np.uint64(0)  # with use_mask: bit m set = candidate m has state 1
    for m in range(n_c):
        # no start event: it starts left of the cone's right edge
        on = not (-big_t < scratch[_U(_HDR + _REC * m + 1)])
        scratch[_U(cs + m)] = 1.0 if on else 0.0
        if on:
            n_cov += 1
            one += m
            mask |= _ONE << np.uint64(m & _BIT_INDEX)
    edges = 0  # bin edges passed: the interval after the j-th lies in bin n_bins - j
    for k in range(n_ev - 1):
        code = scratch[_U(ec + k)]
        if code < 0.0:
            edges += 1
        else:
            m = int(code) >> 1
            before = scratch[_U(cs + m)]
            after = before + (-1.0 if int(code) & 1 else 1.0)
            scratch[_U(cs + m)] = after
            bit = _ONE << np.uint64(m & _BIT_INDEX)
            if after == 1.0:
                n_cov += 1
                one += m
                mask |= bit
            elif before == 1.0:
                n_cov -= 1
                one -= m
                mask &= ~bit
        t_a = scratch[_U(et + k)]
        t_b = scratch[_U(et + k + 1)]
        if t_b - t_a < _MIN_DT:
            continue
        a_a = scratch[_U(ea + k)]
        a_b = scratch[_U(ea + k + 1)]
        # the interval lies inside one bin (bin edges are events; the sweep starts at
        # the right edge, and bins run leftmost first)
        b = min(max(n_bins - edges, 0), n_bins - 1)
        o = off + 3 * b
        t = 0.5 * (t_a + t_b)
        vv = 1.0 + t * t
        dx = ch - t * sh  # world direction of (1, t) in the robot frame
        dy = sh + t * ch
        w = a_b - a_a
        if n_cov > 0:
            best_c = _nearest(scratch, n_c, cs, n_cov, one, mask, use_mask, t, vv, dx, dy, px,
                              py, boxes)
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
def _vision_core(px, py, ch, sh, self_idx, width, height, stripe_len, wall_col,
                 boxes, box_col, discs, disc_col, fov, n_bins, out, off, scratch):
    """Fill out[off : off + 3*n_bins]; ch, sh = cos, sin of the heading (docs/spec.md §4.6).

    Steps: the bin edges' tangents; the candidates (discs, then boxes) inside the
    cone with their tangent intervals, every interval end an event; the colour of
    the nearest surface integrated over each interval between events.
    """
    n_d = discs.shape[0]
    n_b = boxes.shape[0]
    if n_bins > _MAX_BINS or n_bins < 1:
        raise ValueError("vision: n_bins must be in 1..16")
    if scratch.shape[0] < vision_scratch_size(n_d, n_b):
        raise ValueError("vision: scratch too short, see vision_scratch_size")
    half = 0.5 * fov
    binw = fov / n_bins
    big_t, sec = _bin_tangents(scratch, fov, n_bins)  # sec = 1/cos(half): cone culling
    n_evmax = 2 * (n_d + n_b) + _MAX_BINS + 1
    et = _HDR + _REC * (n_d + n_b)  # event tangents
    ea = et + n_evmax  # event angles
    ep = ea + n_evmax  # perimeter coordinate of the event's wall point, -1: not yet known
    ec = ep + n_evmax  # event codes (see _insert)
    cs = ec + n_evmax  # candidate states during the sweep (see _shade)
    n_ev = 0
    for k in range(n_bins + 1):
        # ascending t = from the right edge leftwards
        n_ev = _insert(scratch, et, ea, ec, n_ev, scratch[_U(5 + k)], binw * k - half, -1.0)
    n_ev, n_c = _disc_candidates(px, py, ch, sh, self_idx, discs, disc_col, big_t, sec, scratch,
                                 et, ea, ec, n_ev, 0, cs)
    n_ev, n_c = _box_candidates(px, py, ch, sh, boxes, box_col, big_t, scratch, et, ea, ec, n_ev,
                                n_c, cs)
    _shade(px, py, ch, sh, width, height, stripe_len, wall_col, boxes, fov, n_bins, out, off,
           scratch, et, ea, ep, ec, cs, n_ev, n_c, big_t)


@kernel(error_model="numpy")
def vision_bins(px, py, heading, self_idx, width, height, stripe_len, wall_col,
                boxes, box_col, discs, disc_col, fov, n_bins, out, scratch):
    """Mean colour of ``n_bins`` equal bins of the view, leftmost first (docs/spec.md §4.6)."""
    _vision_core(px, py, math.cos(heading), math.sin(heading), self_idx, width, height,
                 stripe_len, wall_col, boxes, box_col, discs, disc_col, fov, n_bins,
                 out, 0, scratch)


@kernel(error_model="numpy")
def vision(px, py, heading, self_idx, width, height, stripe_len, wall_col,
           boxes, box_col, discs, disc_col, fov, out, scratch):
    """Left, middle, right mean RGB into out[0:9] (docs/spec.md §4.6, inputs 1-9)."""
    _vision_core(px, py, math.cos(heading), math.sin(heading), self_idx, width, height,
                 stripe_len, wall_col, boxes, box_col, discs, disc_col, fov, 3,
                 out, 0, scratch)
