"""Which stations each robot is within charging range of (docs/spec.md §4.4), kept
in a table of a few slots per robot (docs/design.md "Arrival ticks: a slot table
per robot").

Per robot r of an arena, slot k < K holds ``in_range[r, k]`` (a station) and
``since[r, k]`` (the tick r came within charging range of it): the stations r
is within range of in ascending order, then empty slots (-1, -1). The table is
a function of the arrival ticks alone: the grid's rules and the full loops leave
the same one, and a checkpoint's can be checked against the geometry. Its size is O(robots); an arrival tick per station and
robot would be O(robots x stations), 20 MiB in an arena of 1,024 robots.

``K`` comes from the geometry (:func:`charge_slots`): the stations keep their
spacing wherever they stand (the placement and every relocation check it,
docs/spec.md §4.1, §4.5), so only a few can be within range of one point. A
snapshot whose stations were put closer by hand gets the bound of its own layout
(:func:`layout_slots`); the kernel counts an arrival the table has no slot for,
and :class:`~swarmevo.arena.batch.ArenaBatch` stops with an error, so no arrival
is ever dropped silently. Plain NumPy: setup, snapshots and checkpoint checks.
"""

from __future__ import annotations

import math

import numpy as np

from swarmevo.arena.layout import station_gaps

#: Relative margin on the distances of the bounds: the kernel's test ``dx*dx + dy*dy
#: <= r*r`` and the placement's spacing test are exact to a few units in the last
#: place, so the bounds are taken for a range a little wider and a spacing a little
#: smaller than the settings.
SLACK = 1e-9

#: Largest cell index per axis in :func:`pairs_within` (clamped: never splits a pair).
_CELL_CAP = 1 << 31
_KEY_ROW = _CELL_CAP + 4


class SlotError(ValueError):
    """More stations within charging range of a robot than its table holds."""


def charge_slots(charge_range: float, spacing: float) -> int:
    """At most how many station centres lie within ``charge_range`` (rho) of one
    point when every two are at least ``spacing`` (delta > 0) apart.

    Proof. Let n >= 2 centres lie within rho of p, pairwise at least delta apart.
    (1) For n <= 6: if delta > rho no centre is at p (it would be within rho of
    the others). Seen from p the n directions cut the full turn into n angles, the
    smallest at most 2 pi / n; for its two centres u, v at distances a, b <= rho,
    ``|u - v|^2 = a^2 + b^2 - 2 a b cos(theta)`` with theta <= 2 pi / n. That is
    convex in a and in b, so at most its largest value at a, b in {0, rho}:
    ``rho^2 max(1, 4 sin^2(theta / 2)) <= (2 rho sin(pi / n))^2`` for n <= 6
    (``2 sin(pi / 6) = 1``). So delta <= 2 rho sin(pi / n): where delta is larger,
    at most n - 1 centres fit (n = 2: delta > 2 rho, one; n = 3: delta > sqrt(3)
    rho, two; then sqrt(2) rho, 1.176 rho, rho). Such a delta also exceeds rho,
    which (1) assumed. (2) Otherwise: discs of radius delta / 2 about the centres
    do not overlap and lie in the disc of radius rho + delta / 2 about p, so
    ``n pi delta^2 / 4 <= pi (rho + delta / 2)^2``, ``n <= (1 + 2 rho / delta)^2``.

    The paper's arena (rho 0.11 m, delta 0.2 m): 2. With :data:`SLACK`.
    """
    rho = charge_range * (1.0 + SLACK)
    delta = spacing * (1.0 - SLACK)
    for n in range(2, 7):
        if delta > 2.0 * rho * math.sin(math.pi / n):
            return n - 1
    return math.floor((1.0 + 2.0 * rho / delta) ** 2)


def slots(config) -> int:
    """``K`` of an arena of ``config`` whose stations keep their spacing: the bound
    of :func:`charge_slots`, no more than the stations, at least 1."""
    _, spacing = station_gaps(config)
    return max(1, min(config.n_stations, charge_slots(config.charge_range, spacing)))


def pairs_within(a: np.ndarray, b: np.ndarray, dist: float) -> tuple[np.ndarray, np.ndarray]:
    """``(i, j)`` of every point ``a[i]`` and ``b[j]`` (rows x, y) with ``dx*dx + dy*dy
    <= dist*dist`` (``dx = a_x - b_x``: the kernel's test, to the bit), i then j
    ascending; points with a non-finite coordinate are within nothing.

    A hash of square cells a little wider than ``dist``: two points within
    ``dist`` lie in the same or neighbouring cells, so only those are compared
    (time and memory O(points + pairs) for spread points).
    """
    a = np.asarray(a, np.float64).reshape(-1, 2)
    b = np.asarray(b, np.float64).reshape(-1, 2)
    ia = np.flatnonzero(np.isfinite(a).all(axis=1))
    ib = np.flatnonzero(np.isfinite(b).all(axis=1))
    none = np.zeros(0, np.int64)
    if not (ia.size and ib.size) or not dist >= 0.0:
        return none, none.copy()
    cell = max(dist * (1.0 + 1e-6), 1e-300)
    lo = np.minimum(a[ia].min(axis=0), b[ib].min(axis=0))

    def cells(p: np.ndarray) -> np.ndarray:
        # clamping is monotone: two points one cell apart stay at most one apart
        with np.errstate(over="ignore", invalid="ignore"):
            c = np.floor((p - lo) / cell)
        return np.clip(np.nan_to_num(c, posinf=_CELL_CAP), 0, _CELL_CAP).astype(np.int64)

    ca, cb = cells(a[ia]), cells(b[ib])
    kb = cb[:, 0] * _KEY_ROW + cb[:, 1]
    order = np.argsort(kb, kind="stable")
    kb_sorted, jb = kb[order], ib[order]
    out_i, out_j = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            key = (ca[:, 0] + dx) * _KEY_ROW + (ca[:, 1] + dy)
            start = np.searchsorted(kb_sorted, key, side="left")
            count = np.searchsorted(kb_sorted, key, side="right") - start
            if not count.any():
                continue
            rows = np.repeat(np.arange(ia.size), count)
            first = np.repeat(start - (np.cumsum(count) - count), count)
            out_i.append(ia[rows])
            out_j.append(jb[first + np.arange(rows.size)])
    if not out_i:
        return none, none.copy()
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    ddx = a[i, 0] - b[j, 0]
    ddy = a[i, 1] - b[j, 1]
    keep = ddx * ddx + ddy * ddy <= dist * dist
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order], j[order]


def keeps_spacing(stations: np.ndarray, spacing: float) -> bool:
    """Every two (finite) centres at least ``spacing`` apart, by the placement's test."""
    p = np.asarray(stations, np.float64).reshape(-1, 2)
    i, j = pairs_within(p, p, spacing)
    i, j = i[i < j], j[i < j]
    dx, dy = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1]
    return not bool((dx * dx + dy * dy < spacing * spacing).any())


def layout_slots(stations: np.ndarray, charge_range: float) -> int:
    """At most how many of these centres lie within ``charge_range`` of one point,
    whatever their spacing: the stations within range of a point are within twice
    the range of each other, so within it of the first of them; at least 1."""
    p = np.asarray(stations, np.float64).reshape(-1, 2)
    i, _ = pairs_within(p, p, 2.0 * charge_range * (1.0 + SLACK))
    return max(1, int(np.bincount(i).max())) if i.size else 1


def pack(row: np.ndarray, station: np.ndarray, tick: np.ndarray, n_rows: int, k: int
         ) -> tuple[np.ndarray, np.ndarray]:
    """``(in_range[n_rows, k], since[n_rows, k])`` holding the entries (row, station,
    tick), each row's stations ascending then empty slots; :class:`SlotError` when
    a row has more than ``k`` entries."""
    row, station, tick = (np.asarray(x, np.int64).reshape(-1) for x in (row, station, tick))
    order = np.lexsort((station, row))
    row, station, tick = row[order], station[order], tick[order]
    counts = np.bincount(row, minlength=n_rows)
    if counts.size and int(counts.max()) > k:
        r = int(counts.argmax())
        raise SlotError(f"row {r} is within charging range of {int(counts[r])} stations; "
                        f"the table holds {k}")
    slot = np.arange(row.size) - (np.cumsum(counts) - counts)[row]
    in_range = np.full((n_rows, k), -1, np.int64)
    since = np.full((n_rows, k), -1, np.int64)
    in_range[row, slot] = station
    since[row, slot] = tick
    return in_range, since


def from_dense(dense: np.ndarray, keep: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The tables ``(A, R, k)`` of arrival ticks ``dense[a, s, r]`` (the layout of an
    arrival tick per station and robot) at the entries ``keep`` selects."""
    n_a, _, n_r = dense.shape
    a, s, r = np.nonzero(keep)
    in_range, since = pack(a * n_r + r, s, dense[a, s, r], n_a * n_r, k)
    return in_range.reshape(n_a, n_r, k), since.reshape(n_a, n_r, k)


def to_dense(in_range: np.ndarray, since: np.ndarray, n_stations: int) -> np.ndarray:
    """``dense[a, s, r]``: the tick robot r came within range of station s, -1 while
    out of range, from the tables ``(A, R, K)``."""
    n_a, n_r, _ = in_range.shape
    dense = np.full((n_a, n_stations, n_r), -1, np.int64)
    a, r, k = np.nonzero(in_range >= 0)
    dense[a, in_range[a, r, k], r] = since[a, r, k]
    return dense
