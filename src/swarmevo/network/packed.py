"""Many networks in flat arrays, stepped by Numba kernels (docs/spec.md §2).

Layout in ``docs/design.md`` ("Packed networks"). Every neuron's input sum
runs over its source neurons in local order (inputs, outputs, hidden), with
the link genes of one pair merged, as in
:class:`swarmevo.network.reference.Network`: the two agree to the last bit.

Two forms of a network's weights, chosen per network by :func:`pack`:

- dense (most networks): a source-major block ``W[src, row]`` of
  ``n * r`` weights (``n`` neurons, ``r = n - n_inputs`` computed ones, absent
  links 0). Eight rows, which are independent sums, share one vector
  register (:mod:`swarmevo.network._simd`), without reordering any sum; the inputs' part of every
  sum is the same in all 5 updates of a tick and is computed once per tick
  (a prefix of the same sequential sum, so it changes no bit).
- sparse (networks with many neurons but few links): the same sums without
  the zero terms. Only the *live* rows are computed: the outputs and the
  hidden neurons with a path of links to an output (docs/spec.md §2: the
  others cannot move the robot, and their activations stay 0 here; the
  reference computes them). They go in blocks of eight "lanes" (see
  :func:`sparse_lanes`), one vector register per block, each lane one row's
  sum with its terms in the reference order, padded with zero terms to the
  block's longest row. The inputs' part of each row (its first links, sorted
  by source) is summed once per tick, as in the dense form.

Adding a zero term ``0 * a`` to a sum that started at +0 changes no bit (the
sum cannot become -0), so both forms give the same bits for finite inputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import prange

from swarmevo._jit import U as _U
from swarmevo._jit import kernel, njit
from swarmevo.network._simd import chain8, gather_clip8, gather_sum8
from swarmevo.network.reference import N_UPDATES, OUTPUT_BIAS, _sizes

_N_CHUNKS = 64  # work pieces of step_all; more than any thread count we run on


@dataclass(frozen=True, eq=False)
class PackedNetworks:
    """Many networks in flat arrays; network ``k`` owns neurons
    ``node_start[k]:node_start[k+1]`` and links ``link_start[k]:link_start[k+1]``.

    Local neuron order: inputs, outputs, hidden (genome order). Links hold
    local indices.
    ``act`` is the mutable activation state (the arrays themselves are fixed).
    ``neuron_ids`` gives each packed neuron's id (for inspection and drawing).

    Links are merged per (source, destination) pair (parallel link genes add
    their weights in genome order) and sorted by (destination, source). A
    network whose dense block is not empty (``w_start[k + 1] > w_start[k]``)
    is stepped from the block ``w[w_start[k]:w_start[k + 1]]``, shape
    ``(n, n - n_inputs)``, source-major; the others from the link rows, only
    the rows ``live_rows[live_start[k]:live_start[k + 1]]`` (see :func:`live_rows`).
    """

    n_inputs: int
    n_outputs: int
    node_start: np.ndarray  # int64[n_nets + 1]
    bias: np.ndarray  # float64[total]
    act: np.ndarray  # float64[total]
    link_start: np.ndarray  # int64[n_nets + 1]
    link_src: np.ndarray  # int32[total_links]
    link_dst: np.ndarray  # int32[total_links]
    link_w: np.ndarray  # float64[total_links]
    neuron_ids: np.ndarray  # int64[total]
    row_start: np.ndarray  # int64[total + 1]: links into packed neuron i are row_start[i]:row_start[i+1]
    w_start: np.ndarray  # int64[n_nets + 1]: network k's dense block, empty for a sparse one
    w: np.ndarray  # float64[sum of the dense blocks]
    live_start: np.ndarray  # int64[n_nets + 1]: a sparse network's live rows, see live_rows
    live_rows: np.ndarray  # int64: local indices of the live computed neurons, ascending
    row_split: np.ndarray  # int64[total]: a row's first link from a non-input neuron
    # what the sparse step reads (see sparse_lanes), derived from the arrays above
    blk_start: np.ndarray  # int64[n_nets + 1]: network k's blocks of 8 live rows
    blk_ptr: np.ndarray  # int64[2 * n_blocks + 1]: block b's input / other steps
    lane_row: np.ndarray  # int64[8 * n_blocks]: local index of each lane's row, -1 padding
    lane_bias: np.ndarray  # float64[8 * n_blocks]: each lane's bias
    lane_src: np.ndarray  # int32[8 * n_steps]: each term's source in the step's buffer
    lane_w: np.ndarray  # float64[8 * n_steps]: each term's weight, 0 padding

    @property
    def n_nets(self) -> int:
        return int(self.node_start.shape[0] - 1)

    @property
    def max_neurons(self) -> int:
        """Size a ``net_step`` scratch array needs (:func:`scratch_size`: three times
        the largest network's neuron count plus 24; 2 without networks)."""
        return scratch_size(self.node_start)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(node_start, bias, act, w_start, w, blk_start, blk_ptr, lane_row,
        lane_bias, lane_src, lane_w): what the kernels read, in
        :func:`net_step`'s argument order.

        The link rows (``row_start``, ``link_src``, ``link_w``), ``link_start``
        and ``link_dst`` are the networks' definition (what a snapshot keeps, and
        what the lanes are derived from); the kernels read the lanes.
        """
        return (self.node_start, self.bias, self.act, self.w_start, self.w, self.blk_start,
                self.blk_ptr, self.lane_row, self.lane_bias, self.lane_src, self.lane_w)

    def step(self, inputs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """One tick of every network: ``inputs (n_nets, n_inputs) -> (n_nets, n_outputs)``.

        ``out``, if given, is a C-contiguous float64 array written in place.
        """
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        if x.shape != (self.n_nets, self.n_inputs):
            raise ValueError(f"inputs must have shape {(self.n_nets, self.n_inputs)}, got {x.shape}")
        if out is None:
            out = np.empty((self.n_nets, self.n_outputs), dtype=np.float64)
        elif out.shape != (self.n_nets, self.n_outputs) or out.dtype != np.float64:
            raise ValueError(f"out must be float64 of shape {(self.n_nets, self.n_outputs)}")
        step_all(*self.arrays(), x, out)
        return out

    def live_mask(self, k: int) -> np.ndarray:
        """Which neurons of network ``k`` this form computes (bool, local order): all
        of a dense network; the inputs and the live rows (:func:`live_rows`) of a
        sparse one. The others cannot change a motor command and stay 0."""
        k = self._check(k)
        s, e = int(self.node_start[k]), int(self.node_start[k + 1])
        if self.w_start[k + 1] > self.w_start[k]:
            return np.ones(e - s, bool)
        mask = np.zeros(e - s, bool)
        mask[:self.n_inputs] = True
        mask[self.live_rows[self.live_start[k]:self.live_start[k + 1]]] = True
        return mask

    def reset(self, k: int | None = None) -> None:
        """Activations of network ``k`` (or all) to 0 (docs/spec.md §2)."""
        if k is None:
            self.act[:] = 0.0
        else:
            reset_net(self._check(k), self.node_start, self.act)

    def get_state(self, k: int | None = None) -> np.ndarray:
        """Copy of the activations of network ``k`` (or all), for checkpoints."""
        if k is None:
            return self.act.copy()
        k = self._check(k)
        return self.act[self.node_start[k]:self.node_start[k + 1]].copy()

    def set_state(self, state: np.ndarray, k: int | None = None) -> None:
        """Restore activations saved by :meth:`get_state` (same ``k``)."""
        lo, hi = (0, self.act.shape[0]) if k is None else (
            self.node_start[self._check(k)], self.node_start[k + 1])
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (hi - lo,):
            raise ValueError(f"state must have shape {(hi - lo,)}, got {state.shape}")
        self.act[lo:hi] = state

    def _check(self, k: int) -> int:
        if not 0 <= k < self.n_nets:
            raise IndexError(f"network {k} out of range [0, {self.n_nets})")
        return int(k)


#: Scratch beyond three times the neurons: rows are rounded up to blocks of 8 (a
#: dense step: 2 row vectors; a sparse step: 3, see _sparse_step)
_SCRATCH_EXTRA = 24


def scratch_size(node_start: np.ndarray) -> int:
    """Scratch length :func:`net_step` needs for the networks of ``node_start``: three
    times the largest neuron count, plus 24 (rows are rounded up to 8)."""
    if node_start.shape[0] < 2:
        return 2
    return 3 * int(np.diff(node_start).max()) + _SCRATCH_EXTRA


#: A network is stepped dense while its block has at most this many entries per
#: link (plus a constant): a dense entry costs a fraction of a sparse link.
_DENSE_PER_LINK = 4
_DENSE_EXTRA = 64


def _concat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.empty(0, dtype)


_TABLE_LIMIT = 1 << 26  # entries of the (net, id) lookup table before falling back to search


def _local_indices(node_ids, node_net, node_local, src, dst, link_net, n_nets, id_space, n_fixed):
    """Local neuron index of every link endpoint (-1: names no neuron of its net).

    Inputs and outputs: local = id - id_space (inputs come first, then
    outputs). Hidden: the node gene's local index in the same network. Also
    rejects duplicate node ids within a genome (docs/spec.md §1).
    """
    n_ids = id_space + n_fixed
    key = node_net * n_ids + node_ids  # only used where ids are in [0, n_ids)
    in_range = all(a.shape[0] == 0 or (a.min() >= 0 and a.max() < n_ids)
                   for a in (node_ids, src, dst))
    if in_range and n_nets * n_ids <= _TABLE_LIMIT:
        # Valid genomes (all ids < n_ids): a dense (net, id) table is one
        # gather per endpoint, several times faster than sorted search.
        sorted_key = np.sort(key)
        if np.any(sorted_key[1:] == sorted_key[:-1]):
            raise ValueError("duplicate node gene ids in a genome")
        table = np.full((n_nets, n_ids), -1, np.int32)
        table[:, id_space:] = np.arange(n_fixed, dtype=np.int32)
        table[node_net, node_ids] = node_local
        flat = table.reshape(-1)
        return (flat[link_net * n_ids + src].astype(np.int64),
                flat[link_net * n_ids + dst].astype(np.int64))
    # General ids: compress node ids to ranks among the distinct ones so the
    # (net, id) key cannot overflow, then look endpoints up by sorted search.
    uniq = np.unique(node_ids)
    n_uniq = max(1, uniq.shape[0])
    node_key = node_net * n_uniq + np.searchsorted(uniq, node_ids)
    order = np.argsort(node_key, kind="stable")
    sorted_key = node_key[order]
    if np.any(sorted_key[1:] == sorted_key[:-1]):
        raise ValueError("duplicate node gene ids in a genome")

    def lookup(ids: np.ndarray) -> np.ndarray:
        out = np.full(ids.shape[0], -1, np.int64)
        fixed = (ids >= id_space) & (ids < n_ids)
        out[fixed] = ids[fixed] - id_space
        if sorted_key.shape[0]:
            rank = np.minimum(np.searchsorted(uniq, ids), uniq.shape[0] - 1)
            k = link_net * n_uniq + rank
            p = np.minimum(np.searchsorted(sorted_key, k), sorted_key.shape[0] - 1)
            hit = (uniq[rank] == ids) & (sorted_key[p] == k)
            out[hit] = node_local[order[p[hit]]]
        return out

    return lookup(src), lookup(dst)


def pack(
    genomes: Sequence[Any],
    layout: Any = None,
    *,
    inputs: int = 12,
    outputs: int = 2,
    id_space: int = 1000,
    output_bias: float = OUTPUT_BIAS,
) -> PackedNetworks:
    """Pack genomes into one :class:`PackedNetworks`, activations 0 (docs/spec.md §2).

    ``output_bias``: the fixed bias of the output neurons (docs/spec.md §2;
    the ``output_bias`` setting).

    Vectorised: ids are looked up by sorted search, not per gene in Python.
    Dangling links and links into inputs are dropped (they have no effect).
    Raises ValueError for duplicate node ids in a genome or a node gene that
    uses an input/output id (docs/spec.md §1 forbids both).
    """
    n_in, n_out, id_space = _sizes(layout, inputs, outputs, id_space)
    n_fixed = n_in + n_out
    n_nets = len(genomes)
    n_nodes = np.fromiter((g.node_ids.shape[0] for g in genomes), np.int64, n_nets)
    n_links = np.fromiter((g.link_src.shape[0] for g in genomes), np.int64, n_nets)
    node_ids = _concat([g.node_ids for g in genomes], np.int64)
    node_bias = _concat([g.node_bias for g in genomes], np.float64)
    src = _concat([g.link_src for g in genomes], np.int64)
    dst = _concat([g.link_dst for g in genomes], np.int64)
    weight = _concat([g.link_weight for g in genomes], np.float64)

    sizes = n_fixed + n_nodes
    node_start = np.zeros(n_nets + 1, np.int64)
    np.cumsum(sizes, out=node_start[1:])
    total = int(node_start[-1])
    node_net = np.repeat(np.arange(n_nets, dtype=np.int64), n_nodes)
    node_first = np.zeros(n_nets + 1, np.int64)  # index of a net's first node gene
    np.cumsum(n_nodes, out=node_first[1:])
    node_local = n_fixed + np.arange(node_ids.shape[0], dtype=np.int64) - node_first[node_net]
    node_pos = node_start[node_net] + node_local  # packed index of each hidden neuron

    if np.any((node_ids >= id_space) & (node_ids < id_space + n_fixed)):
        raise ValueError("a node gene uses an input/output id")

    bias = np.zeros(total, np.float64)
    fixed_base = node_start[:-1, None]
    bias[(fixed_base + n_in + np.arange(n_out)).ravel()] = output_bias
    bias[node_pos] = node_bias
    neuron_ids = np.empty(total, np.int64)
    neuron_ids[(fixed_base + np.arange(n_fixed)).ravel()] = np.tile(
        id_space + np.arange(n_fixed, dtype=np.int64), n_nets)
    neuron_ids[node_pos] = node_ids

    link_net = np.repeat(np.arange(n_nets, dtype=np.int64), n_links)
    ls, ld = _local_indices(node_ids, node_net, node_local, src, dst, link_net,
                            n_nets, id_space, n_fixed)
    keep = (ls >= 0) & (ld >= n_in)  # dangling links and links into inputs: no effect
    ls, ld, kept_net, kept_w = ls[keep], ld[keep], link_net[keep], weight[keep]
    # Sort by (net, dst, src), stably: the link genes of one pair stay in
    # genome order, and are merged into one link whose weight is their sum.
    max_size = int(sizes.max()) if n_nets else 1
    key = (kept_net * max_size + ld) * max_size + ls
    by_key = np.argsort(key, kind="stable")
    key, ls, ld, kept_net, kept_w = (key[by_key], ls[by_key], ld[by_key], kept_net[by_key],
                                     kept_w[by_key])
    if key.shape[0] > 1 and np.any(key[1:] == key[:-1]):
        first = np.ones(key.shape[0], bool)
        first[1:] = key[1:] != key[:-1]
        kept_w = _merge_sequential(kept_w, np.flatnonzero(first))
        ls, ld, kept_net = ls[first], ld[first], kept_net[first]
    link_start = np.zeros(n_nets + 1, np.int64)
    np.cumsum(np.bincount(kept_net, minlength=n_nets), out=link_start[1:])
    # Row pointers over packed neurons: sorting by (net, dst) is sorting by
    # the packed index node_start[net] + dst, so a cumulative count is enough.
    row_start = np.zeros(total + 1, np.int64)
    np.cumsum(np.bincount(node_start[kept_net] + ld, minlength=total), out=row_start[1:])
    # Dense blocks where they are not much larger than the link list.
    rows = sizes - n_in
    block = sizes * rows
    dense = (rows > 0) & (block <= _DENSE_PER_LINK * np.diff(link_start) + _DENSE_EXTRA)
    w_start = np.zeros(n_nets + 1, np.int64)
    np.cumsum(np.where(dense, block, 0), out=w_start[1:])
    w = np.zeros(int(w_start[-1]), np.float64)
    in_dense = dense[kept_net]
    w[w_start[kept_net[in_dense]] + ls[in_dense] * rows[kept_net[in_dense]]
      + ld[in_dense] - n_in] = kept_w[in_dense]
    link_src = ls.astype(np.int32)
    link_w = np.ascontiguousarray(kept_w, dtype=np.float64)
    live_start, live, row_split = live_rows(node_start, w_start, row_start, link_src, n_in, n_out)
    lanes = _lanes(node_start, w_start, row_start, link_src, link_w, bias, live_start, live,
                   row_split, n_in, 1)
    return PackedNetworks(
        n_inputs=n_in,
        n_outputs=n_out,
        node_start=node_start,
        bias=bias,
        act=np.zeros(total, np.float64),
        link_start=link_start,
        link_src=link_src,
        link_dst=ld.astype(np.int32),
        link_w=link_w,
        neuron_ids=neuron_ids,
        row_start=row_start,
        w_start=w_start,
        w=w,
        live_start=live_start,
        live_rows=live,
        row_split=row_split,
        **dict(zip(LANE_ARRAYS, lanes, strict=True)),
    )


def live_rows(node_start: np.ndarray, w_start: np.ndarray, row_start: np.ndarray,
              link_src: np.ndarray, n_inputs: int = 12, n_outputs: int = 2
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the sparse step computes, derived from the packed arrays alone:
    ``(live_start, live_rows, row_split)``.

    A sparse network's live rows (``live_rows[live_start[k]:live_start[k + 1]]``,
    local indices, ascending) are its outputs and every hidden neuron from
    which a path of links leads to an output. Nothing else can change a motor
    command (docs/spec.md §2), and every source of a live row is an input or
    live, so stepping only these gives the outputs bit for bit. Dense
    networks have no entries (they compute every row). ``row_split[i]``: the
    first link of row ``i`` whose source is not an input (rows are sorted by
    source, so the inputs' links come first).

    Raises ValueError when the arrays are not consistent packed networks (a
    damaged snapshot), before any kernel reads them.
    """
    node_start = np.asarray(node_start, np.int64)
    w_start = np.asarray(w_start, np.int64)
    row_start = np.asarray(row_start, np.int64)
    link_src = np.asarray(link_src, np.int32)
    if not _rows_consistent(node_start, w_start, row_start, link_src, n_inputs + n_outputs):
        raise ValueError("not consistent packed networks")
    return _live_rows(node_start, w_start, row_start, link_src, n_inputs, n_outputs)


#: The names of :func:`sparse_lanes`' arrays (fields of :class:`PackedNetworks`)
LANE_ARRAYS = ("blk_start", "blk_ptr", "lane_row", "lane_bias", "lane_src", "lane_w")

_LANES = 8


def sparse_lanes(node_start: np.ndarray, w_start: np.ndarray, row_start: np.ndarray,
                 link_src: np.ndarray, link_w: np.ndarray, bias: np.ndarray,
                 n_inputs: int = 12, n_outputs: int = 2) -> tuple[np.ndarray, ...]:
    """What the sparse step reads, derived from the packed arrays alone (in the
    order of :data:`LANE_ARRAYS`):

    - the live rows of each sparse network (:func:`live_rows`) go in blocks of
      eight lanes, longest first (by their links from non-inputs; ties in
      local order); network ``k``'s blocks are ``blk_start[k]:blk_start[k + 1]``
      (none for a dense network);
    - ``lane_row[8 b + q]``: the local index of lane ``q``'s row in block ``b``
      (-1: padding), ``lane_bias`` its bias (0 for padding);
    - block ``b``'s terms are steps of 8 (one per lane): the steps
      ``blk_ptr[2 b]:blk_ptr[2 b + 1]`` hold its rows' links from inputs, the
      steps ``blk_ptr[2 b + 1]:blk_ptr[2 b + 2]`` the others, each lane's in its
      row's order (by source) and padded at the end with weight 0, source 0;
    - ``lane_w[8 j + q]``, ``lane_src[8 j + q]``: step ``j``'s term for lane
      ``q``, its source an input ``i`` (in the input steps: ``i``) or, in the
      other steps, the row of lane ``q'`` of the network's ``m``-th block
      (``8 m + q'``, its position in the step's buffer of lane activations).

    The order of the rows in their blocks changes no sum (the rows of one
    update are independent); a longest-first order needs fewer padded steps.

    Raises ValueError when the arrays are not consistent packed networks.
    """
    return group_lanes(node_start, w_start, row_start, link_src, link_w, bias, 1, n_inputs,
                       n_outputs)


def group_lanes(node_start: np.ndarray, w_start: np.ndarray, row_start: np.ndarray,
                link_src: np.ndarray, link_w: np.ndarray, bias: np.ndarray, group: int,
                n_inputs: int = 12, n_outputs: int = 2) -> tuple[np.ndarray, ...]:
    """:func:`sparse_lanes` for groups of ``group`` consecutive networks stepped
    together by :func:`group_step` (an arena's robots): the live rows of a
    group's sparse networks share its blocks, longest first across the group,
    so fewer lanes and steps are padding than with a block list per network.

    The same arrays, per group ``g`` in place of network ``k``: ``blk_start[g]``;
    ``lane_row`` counts neurons from the group's first one; an input step's
    source is ``m * n_inputs + i``, input ``i`` of the group's ``m``-th network
    (its row of the group's inputs); the other steps' sources are positions in
    the group's buffer of lane activations. Every sum keeps its terms in its
    row's order, so the bits are those of :func:`net_step`.
    """
    if int(group) < 1:
        raise ValueError(f"group must be at least 1, got {group}")
    node_start = np.asarray(node_start, np.int64)
    w_start = np.asarray(w_start, np.int64)
    row_start = np.asarray(row_start, np.int64)
    link_src = np.asarray(link_src, np.int32)
    live_start, live, row_split = live_rows(node_start, w_start, row_start, link_src, n_inputs,
                                            n_outputs)
    link_w = np.asarray(link_w, np.float64)
    bias = np.asarray(bias, np.float64)
    total = int(node_start[-1]) if node_start.shape[0] > 1 else 0
    if link_w.shape != link_src.shape or bias.shape != (total,):
        raise ValueError("not consistent packed networks")
    return _lanes(node_start, w_start, row_start, link_src, link_w, bias, live_start, live,
                  row_split, n_inputs, int(group))


@njit(cache=True)
def _lane_order(rows, row_start, row_split, s):
    """``rows`` (ascending indices from neuron ``s``) sorted by their links from
    non-inputs, most first, ties in index order (a stable insertion sort: a few
    dozen rows)."""
    out = rows.copy()
    for a in range(1, out.shape[0]):
        v = out[a]
        c = row_start[s + v + 1] - row_split[s + v]
        b = a
        while b > 0 and row_start[s + out[b - 1] + 1] - row_split[s + out[b - 1]] < c:
            out[b] = out[b - 1]
            b -= 1
        out[b] = v
    return out


@njit(cache=True)
def _lanes(node_start, w_start, row_start, link_src, link_w, bias, live_start, live, row_split,
           n_in, group):
    """:func:`sparse_lanes` (``group`` 1) and :func:`group_lanes` on checked arrays.

    A group is ``group`` consecutive networks (the last may be short); its live
    rows share its blocks. Rows are numbered from the group's first neuron
    ``s``: in local order for ``group`` 1, and in network order, then local
    order, in a larger group (the neurons of consecutive networks are
    consecutive)."""
    n_nets = node_start.shape[0] - 1
    n_groups = (max(n_nets, 0) + group - 1) // group
    order = live.copy()
    blk_start = np.zeros(n_groups + 1, np.int64)
    n_steps = 0
    for g in range(n_groups):
        k0 = g * group
        k1 = min(k0 + group, n_nets)
        s = node_start[k0]
        r0 = live_start[k0]
        r1 = live_start[k1]
        for k in range(k0, k1):  # live rows from the group's first neuron
            for q in range(live_start[k], live_start[k + 1]):
                order[q] = live[q] + node_start[k] - s
        order[r0:r1] = _lane_order(order[r0:r1], row_start, row_split, s)
        for q0 in range(r0, r1, _LANES):
            n_pre = 0
            n_rec = 0
            for q in range(q0, min(q0 + _LANES, r1)):
                p = s + order[q]
                n_pre = max(n_pre, row_split[p] - row_start[p])
                n_rec = max(n_rec, row_start[p + 1] - row_split[p])
            n_steps += n_pre + n_rec
        blk_start[g + 1] = blk_start[g] + (r1 - r0 + _LANES - 1) // _LANES
    n_blocks = blk_start[n_groups]
    blk_ptr = np.zeros(2 * n_blocks + 1, np.int64)
    lane_row = np.full(_LANES * n_blocks, -1, np.int64)
    lane_bias = np.zeros(_LANES * n_blocks, np.float64)
    lane_src = np.zeros(_LANES * n_steps, np.int32)
    lane_w = np.zeros(_LANES * n_steps, np.float64)
    max_n = 1
    for g in range(n_groups):
        max_n = max(max_n, node_start[min((g + 1) * group, n_nets)] - node_start[g * group])
    pos = np.zeros(max_n, np.int64)  # buffer position of each live row of one group
    step = 0
    for g in range(n_groups):
        k0 = g * group
        s = node_start[k0]
        r0 = live_start[k0]
        r1 = live_start[min(k0 + group, n_nets)]
        for q in range(r0, r1):
            pos[order[q]] = q - r0
        for b in range(blk_start[g], blk_start[g + 1]):
            q0 = r0 + (b - blk_start[g]) * _LANES
            for part in range(2):  # 0: the links from inputs, 1: the others
                n_part = 0
                for q in range(q0, min(q0 + _LANES, r1)):
                    p = s + order[q]
                    lo = row_start[p] if part == 0 else row_split[p]
                    hi = row_split[p] if part == 0 else row_start[p + 1]
                    n_part = max(n_part, hi - lo)
                    k = k0  # the row's network: its sources are local to it
                    while node_start[k + 1] <= p:
                        k += 1
                    for t in range(hi - lo):
                        e = _LANES * (step + t) + (q - q0)
                        src = link_src[lo + t]
                        lane_src[e] = ((k - k0) * n_in + src if src < n_in
                                       else pos[node_start[k] - s + src])
                        lane_w[e] = link_w[lo + t]
                step += n_part
                blk_ptr[2 * b + 1 + part] = step
            for q in range(q0, min(q0 + _LANES, r1)):
                lane_row[_LANES * b + (q - q0)] = order[q]
                lane_bias[_LANES * b + (q - q0)] = bias[s + order[q]]
    return blk_start, blk_ptr, lane_row, lane_bias, lane_src, lane_w


def _rows_consistent(node_start, w_start, row_start, link_src, min_size: int) -> bool:
    """Networks of at least ``min_size`` neurons whose link rows stay inside their
    own network (what the kernels index without bounds checks)."""
    n_nets = node_start.shape[0] - 1
    ok = (node_start.ndim == w_start.ndim == row_start.ndim == link_src.ndim == 1
          and n_nets >= 0 and w_start.shape[0] == n_nets + 1)
    if not (ok and n_nets):
        return ok
    total = int(node_start[-1])
    sizes = np.diff(node_start)
    ok = (node_start[0] == 0 and bool((sizes >= min_size).all())
          and row_start.shape[0] == total + 1 and row_start[0] == 0
          and row_start[-1] == link_src.shape[0] and bool((np.diff(row_start) >= 0).all()))
    if ok and link_src.shape[0]:
        neuron_net = np.repeat(np.arange(n_nets), sizes)
        link_net = neuron_net[np.repeat(np.arange(total), np.diff(row_start))]
        ok = bool(((link_src >= 0) & (link_src < sizes[link_net])).all())
    return ok


def check_packed(net: dict, n_nets: int, n_inputs: int = 12, n_outputs: int = 2) -> None:
    """Raise ValueError unless ``net`` (the arrays of :meth:`PackedNetworks.arrays`
    by name, as a snapshot holds them) are ``n_nets`` consistent packed networks:
    the link rows inside their networks, activations and biases one per neuron,
    every dense block empty or exactly ``n * (n - n_inputs)`` weights."""
    node_start, row_start = net["node_start"], net["row_start"]
    w_start, w = net["w_start"], net["w"]
    ok = (node_start.ndim == 1 and node_start.shape[0] == n_nets + 1
          and _rows_consistent(node_start, w_start, row_start, net["link_src"],
                               n_inputs + n_outputs))
    ok = ok and net["bias"].ndim == 1 and net["act"].shape == net["bias"].shape \
        and net["link_w"].shape == net["link_src"].shape \
        and (n_nets == 0 or node_start[-1] == net["bias"].shape[0])
    ok = ok and w.ndim == 1 and w_start[0] == 0 and w_start[-1] == w.shape[0] \
        and bool((np.diff(w_start) >= 0).all())
    if ok:
        sizes = np.diff(node_start)
        block = np.diff(w_start)
        ok = bool(((block == 0) | (block == sizes * (sizes - n_inputs))).all())
    if not ok:
        raise ValueError("not consistent packed networks")


@njit(cache=True)
def _live_rows(node_start, w_start, row_start, link_src, n_in, n_out):
    """:func:`live_rows` on checked arrays: a search backwards along the links
    from the outputs, per sparse network."""
    n_nets = node_start.shape[0] - 1
    total = node_start[n_nets] if n_nets > 0 else 0
    row_split = row_start[:total].copy()
    for p in range(total):
        s = row_start[p]
        while s < row_start[p + 1] and link_src[s] < n_in:
            s += 1
        row_split[p] = s
    live_start = np.zeros(n_nets + 1, np.int64)
    mark = np.zeros(total, np.bool_)
    stack = np.empty(max(total, 1), np.int64)
    n_live = 0
    for k in range(n_nets):
        s = node_start[k]
        n = node_start[k + 1] - s
        if w_start[k + 1] == w_start[k]:  # sparse: mark what leads to an output
            top = 0
            for i in range(n_in, n_in + n_out):
                mark[s + i] = True
                stack[top] = i
                top += 1
            while top > 0:
                top -= 1
                i = stack[top]
                for j in range(row_start[s + i], row_start[s + i + 1]):
                    src = link_src[j]
                    if src >= n_in and not mark[s + src]:
                        mark[s + src] = True
                        stack[top] = src
                        top += 1
            for i in range(n_in, n):
                if mark[s + i]:
                    n_live += 1
        live_start[k + 1] = n_live
    live = np.empty(n_live, np.int64)
    q = 0
    for k in range(n_nets):
        s = node_start[k]
        if live_start[k + 1] > live_start[k]:
            for i in range(n_in, node_start[k + 1] - s):
                if mark[s + i]:
                    live[q] = i
                    q += 1
    return live_start, live, row_split


def _merge_sequential(w: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Sum of each run ``w[starts[i]:starts[i+1]]``, added left to right
    (``np.add.reduceat`` does not promise an order)."""
    out = np.empty(starts.shape[0], np.float64)
    ends = np.append(starts[1:], w.shape[0])
    for i, (lo, hi) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        v = float(w[lo])
        for x in w[lo + 1:hi].tolist():
            v += x
        out[i] = v
    return out


# ---------------------------------------------------------------------------
# Kernels. fastmath stays off: the kernels must reproduce Network bit for bit.


# Indices in the steps below are uint64 (swarmevo._jit.U): no wraparound code.


@kernel(fastmath=False, nogil=True, inline="always")
def _dense_rows_scalar(s, n, n_in, act, bias, w, w0, pre, v):
    """One update of a dense network, row by row (the reference order; used for the
    last block of the packed array, where the 8-row block would read past its end)."""
    r = n - n_in
    for i in range(r):
        acc = pre[_U(i)]
        for j in range(n_in, n):
            acc += w[_U(w0 + j * r + i)] * act[_U(s + j)]
        v[_U(i)] = acc


@kernel(fastmath=False, nogil=True)
def _dense_step(s, n, n_in, x, act, bias, w, w0, scratch):
    """The 5 updates of a dense network (see the module docstring).

    The rows go in blocks of 8, one vector register per block, each lane a
    row's sum adding its terms in the reference order
    (:func:`swarmevo.network._simd.chain8`: the same bits as eight scalar
    chains). A block may read up to 7 weights past its column (the next
    column's, or the next network's): finite numbers into lanes that are
    never stored into an activation. Only where that would leave the array
    (the very last block of ``w``) the rows go one by one. Scratch: the inputs'
    part of every sum in ``scratch[0:r8]``, an update's sums in
    ``scratch[r8:2*r8]`` (``r8``: the rows rounded up to 8, at most
    :func:`scratch_size`).
    """
    r = n - n_in
    for j in range(n_in):
        act[_U(s + j)] = x[_U(j)]
    if w0 + n * r + 7 <= w.shape[0]:
        r8 = (r + 7) // 8 * 8
        for i in range(r8):
            scratch[_U(i)] = 0.0
        for i0 in range(0, r, 8):  # the inputs' part, once per tick
            chain8(w, w0 + i0, r, x, 0, 0, n_in, scratch, i0, i0)
        for _ in range(N_UPDATES):
            for i0 in range(0, r, 8):
                chain8(w, w0 + i0, r, act, s, n_in, n, scratch, i0, r8 + i0)
            # new activations only after all sums: synchronous update; branch-free
            # clip (with random signs a branch mispredicts often)
            for i in range(r):
                act[_U(s + n_in + i)] = min(max(scratch[_U(r8 + i)] - bias[_U(s + n_in + i)],
                                                0.0), 1.0)
        return
    pre = scratch[:r]  # the inputs' part of every sum, once per tick
    v = scratch[r:2 * r]  # the sums of one update
    for i in range(r):
        acc = 0.0
        for j in range(n_in):
            acc += w[_U(w0 + j * r + i)] * x[_U(j)]
        pre[_U(i)] = acc
    for _ in range(N_UPDATES):
        _dense_rows_scalar(s, n, n_in, act, bias, w, w0, pre, v)
        for i in range(r):
            act[_U(s + n_in + i)] = min(max(v[_U(i)] - bias[_U(s + n_in + i)], 0.0), 1.0)


@kernel(fastmath=False, nogil=True)
def _sparse_step(s, x, xb, act, b0, b1, blk_ptr, lane_row, lane_bias, lane_src, lane_w,
                 scratch):
    """The 5 updates of sparse networks over their blocks of live rows ``b0:b1``
    (:func:`sparse_lanes`, :func:`group_lanes`), eight rows per vector register;
    ``s``: the first neuron the lanes' rows count from, ``x[xb:]``: the inputs
    the input steps' sources index.

    Scratch: the inputs' part of every lane's sum in ``[0:S]`` (``S`` = 8 per
    block; gathered from ``x`` once per tick, a prefix of the same sequential
    sum, so the same bits), then two buffers of ``S`` lane activations, read
    and written in turn by the updates: an update reads only the activations
    of the one before (synchronous). The other terms' sources are never
    inputs, so the buffers hold no inputs.
    """
    n_lanes = 8 * (b1 - b0)
    cur = n_lanes
    nxt = 2 * n_lanes
    for q in range(n_lanes):
        r = lane_row[_U(8 * b0 + q)]
        scratch[_U(cur + q)] = act[_U(s + r)] if r >= 0 else 0.0
    for b in range(b1 - b0):
        bb = 2 * (b0 + b)
        gather_sum8(lane_w, lane_src, blk_ptr[_U(bb)], blk_ptr[_U(bb + 1)], x, xb, scratch, 8 * b)
    for _ in range(N_UPDATES):
        for b in range(b1 - b0):
            bb = 2 * (b0 + b)
            gather_clip8(lane_w, lane_src, blk_ptr[_U(bb + 1)], blk_ptr[_U(bb + 2)], scratch, cur,
                         scratch, 8 * b, lane_bias, 8 * (b0 + b), scratch, nxt + 8 * b)
        cur, nxt = nxt, cur
    for q in range(n_lanes):
        r = lane_row[_U(8 * b0 + q)]
        if r >= 0:
            act[_U(s + r)] = scratch[_U(cur + q)]


@kernel(inline="always")
def _is_dense(k, n, n_in, w_start):
    """Network ``k`` (``n`` neurons) is stepped from its dense block (see :func:`pack`)."""
    return n > n_in and w_start[k + 1] - w_start[k] == n * (n - n_in)


@kernel(fastmath=False, nogil=True)
def net_step(k, inputs_row, out_row, node_start, bias, act, w_start, w, blk_start, blk_ptr,
             lane_row, lane_bias, lane_src, lane_w, scratch):
    """One tick of packed network ``k`` (docs/spec.md §2); allocation-free, callable from njit.

    Clamps ``inputs_row`` into the input neurons, runs 5 synchronous updates
    in ``act`` and writes ``2 * phi - 1`` of each output into ``out_row``.
    ``scratch`` is float64 with at least :func:`scratch_size` entries
    (three times the largest network's neuron count plus 24). Each sum adds its terms in
    the order of :class:`Network` (sources in local order, from 0), so the
    two agree bit for bit: in the motor commands and every activation a
    sparse network computes (its live rows, see :func:`live_rows`).
    """
    s = node_start[k]
    n = node_start[k + 1] - s
    n_in = inputs_row.shape[0]
    w0 = w_start[k]
    if _is_dense(k, n, n_in, w_start):
        _dense_step(s, n, n_in, inputs_row, act, bias, w, w0, scratch)
    else:
        for i in range(n_in):
            act[s + i] = inputs_row[i]
        _sparse_step(s, inputs_row, 0, act, blk_start[k], blk_start[k + 1], blk_ptr, lane_row,
                     lane_bias, lane_src, lane_w, scratch)
    for j in range(out_row.shape[0]):
        out_row[j] = 2.0 * act[s + n_in + j] - 1.0


@kernel(fastmath=False, nogil=True)
def group_step(g, inputs, out, node_start, bias, act, w_start, w, blk_start, blk_ptr, lane_row,
               lane_bias, lane_src, lane_w, scratch):
    """One tick of the networks of group ``g`` (``inputs.shape[0]`` consecutive
    networks from ``g * inputs.shape[0]``), stepped together (docs/spec.md §2).

    The lanes are :func:`group_lanes`' for that group size; ``inputs``
    (C-contiguous) and ``out`` hold one row per network of the group. The same
    bits as :func:`net_step` on each network in turn: a dense network takes its
    own dense step, and the sparse ones share the group's blocks, each sum in
    its row's order. ``scratch``: at least :func:`group_scratch_size` entries.
    """
    group = inputs.shape[0]
    n_in = inputs.shape[1]
    k0 = g * group
    k1 = min(k0 + group, node_start.shape[0] - 1)
    for k in range(k0, k1):
        s = node_start[k]
        n = node_start[k + 1] - s
        if _is_dense(k, n, n_in, w_start):
            _dense_step(s, n, n_in, inputs[k - k0], act, bias, w, w_start[k], scratch)
        else:
            for i in range(n_in):
                act[s + i] = inputs[k - k0, i]
    if blk_start[g + 1] > blk_start[g]:
        _sparse_step(node_start[k0], inputs.reshape(inputs.size), 0, act, blk_start[g],
                     blk_start[g + 1], blk_ptr, lane_row, lane_bias, lane_src, lane_w, scratch)
    for k in range(k0, k1):
        for j in range(out.shape[1]):
            out[k - k0, j] = 2.0 * act[node_start[k] + n_in + j] - 1.0


def group_scratch_size(node_start: np.ndarray, blk_start: np.ndarray) -> int:
    """Scratch length :func:`group_step` needs: a dense step's (:func:`scratch_size`)
    or three buffers of the largest group's lanes, whichever is more."""
    blocks = int(np.diff(blk_start).max()) if blk_start.shape[0] > 1 else 0
    return max(scratch_size(node_start), 3 * _LANES * blocks)


@njit(cache=True, fastmath=False, parallel=True)
def step_all(node_start, bias, act, w_start, w, blk_start, blk_ptr, lane_row, lane_bias,
             lane_src, lane_w, inputs, out):
    """One tick of every packed network, prange over chunks of networks.

    ``inputs`` is (n_nets, n_inputs), ``out`` (n_nets, n_outputs). One
    scratch array per chunk, not per network, keeps allocation out of the
    inner loop; a fixed chunk count (not numba.get_num_threads(), which would
    stop the cache) leaves the threading layer enough pieces to balance.
    """
    n_nets = node_start.shape[0] - 1
    if n_nets <= 0:
        return
    max_n = 1
    for k in range(n_nets):
        max_n = max(max_n, node_start[k + 1] - node_start[k])
    max_n = 3 * max_n + _SCRATCH_EXTRA  # scratch_size
    n_chunks = min(n_nets, _N_CHUNKS)
    for c in prange(n_chunks):
        scratch = np.empty(max_n, np.float64)
        for k in range(c * n_nets // n_chunks, (c + 1) * n_nets // n_chunks):
            net_step(k, inputs[k], out[k], node_start, bias, act, w_start, w, blk_start,
                     blk_ptr, lane_row, lane_bias, lane_src, lane_w, scratch)


@kernel(nogil=True)
def reset_net(k, node_start, act):
    """Activations of packed network ``k`` to 0 (docs/spec.md §2: as when built)."""
    for i in range(node_start[k], node_start[k + 1]):
        act[i] = 0.0
