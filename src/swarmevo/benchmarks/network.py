"""Throughput of the packed network kernels (docs/spec.md §2, design.md "Packed networks").

``bench_networks`` times what the arena kernel does with networks: 1,600
paper-size networks (5 hidden neurons, 133 links, docs/spec.md §2 last bullet) stepped
tick after tick, once in one thread and once with ``step_all``'s prange.
``bench_dense_vs_sparse`` compares the link-list kernel (the default in
``swarmevo.network``) with a dense per-network matrix form kept here only for
that comparison. Compile time is measured apart from the timed runs.

Run: ``.venv/bin/python -m swarmevo.benchmarks.network``.
"""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any

import numba
import numpy as np
from numba import prange

from swarmevo._jit import njit
from swarmevo.genome import Genome
from swarmevo.network import N_UPDATES, PackedNetworks, net_step, pack, step_all

__all__ = ["bench_dense_vs_sparse", "bench_networks"]


@njit(cache=True)
def _run_serial(ticks, inputs, out, nets, max_n):
    # the arena kernel's pattern: one scratch, net_step per network per tick
    # (nets: PackedNetworks.arrays())
    scratch = np.empty(max_n)
    for _ in range(ticks):
        for k in range(nets[0].shape[0] - 1):
            net_step(k, inputs[k], out[k], *nets, scratch)


@njit(cache=True, parallel=True)
def _run_batched(ticks, inputs, out, nets, max_n):
    # the arena kernel's shape: prange over independent pieces, all ticks inside
    # one parallel region (no per-tick fork/join as with step_all from Python)
    n_nets = nets[0].shape[0] - 1
    n_chunks = min(n_nets, 64)
    for c in prange(n_chunks):
        scratch = np.empty(max_n)
        for _ in range(ticks):
            for k in range(c * n_nets // n_chunks, (c + 1) * n_nets // n_chunks):
                net_step(k, inputs[k], out[k], *nets, scratch)


@njit(cache=True)
def _dense_step(k, inputs_row, out_row, node_start, bias, act, mat_start, mat, scratch):
    # Same behaviour as net_step with a row-major (n - n_in) x n weight matrix;
    # sums run in source-index order, so results differ from net_step by rounding.
    s = node_start[k]
    n = node_start[k + 1] - s
    n_in = inputs_row.shape[0]
    for i in range(n_in):
        act[s + i] = inputs_row[i]
    for _ in range(N_UPDATES):
        for i in range(n_in, n):
            row = mat_start[k] + (i - n_in) * n
            v = 0.0
            for j in range(n):
                v += mat[row + j] * act[s + j]
            v -= bias[s + i]
            scratch[i] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
        for i in range(n_in, n):
            act[s + i] = scratch[i]
    for j in range(out_row.shape[0]):
        out_row[j] = 2.0 * act[s + n_in + j] - 1.0


@njit(cache=True)
def _run_dense(ticks, inputs, out, node_start, bias, act, mat_start, mat, max_n):
    scratch = np.empty(max_n)
    for _ in range(ticks):
        for k in range(node_start.shape[0] - 1):
            _dense_step(k, inputs[k], out[k], node_start, bias, act, mat_start, mat, scratch)


def _dense_matrices(p: PackedNetworks) -> tuple[np.ndarray, np.ndarray]:
    """(mat_start, mat): each network's links summed into a dense matrix."""
    sizes = np.diff(p.node_start)
    mat_start = np.zeros(p.n_nets + 1, np.int64)
    np.cumsum((sizes - p.n_inputs) * sizes, out=mat_start[1:])
    net = np.repeat(np.arange(p.n_nets), np.diff(p.link_start))
    idx = mat_start[net] + (p.link_dst - p.n_inputs) * sizes[net] + p.link_src
    mat = np.zeros(int(mat_start[-1]))
    np.add.at(mat, idx, p.link_w)
    return mat_start, mat


def _random_structures(rng: np.random.Generator, n: int, hidden: int, density: float) -> list:
    """Networks with ``hidden`` neurons, each possible link present with p = density."""
    fixed = np.arange(1000, 1014)
    out = []
    for _ in range(n):
        ids = rng.choice(1000, size=hidden, replace=False)
        src = np.repeat(np.concatenate([fixed, ids]), 2 + hidden)
        dst = np.tile(np.concatenate([fixed[12:], ids]), 14 + hidden)
        keep = rng.random(src.shape[0]) < density
        out.append(SimpleNamespace(
            node_ids=ids, node_bias=rng.uniform(-1, 1, hidden), link_src=src[keep],
            link_dst=dst[keep], link_weight=rng.uniform(-1, 1, int(keep.sum()))))
    return out


def best_seconds(fn, repeats: int) -> float:
    """The fastest of ``repeats`` calls of ``fn`` (the machine may be shared), seconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_networks(n: int = 1600, ticks: int = 500, seed: int = 0, repeats: int = 3) -> dict[str, Any]:
    """Network-ticks per second for ``n`` paper-size networks (Genome.random).

    Keys: ``pack_s`` (best packing time), ``compile_s`` (first calls of both
    kernels, cache misses included), ``serial_net_ticks_per_s`` (one thread,
    net_step in a compiled loop), ``prange_net_ticks_per_s`` (step_all per tick
    from Python, ``threads`` threads), ``prange_1thread_net_ticks_per_s``
    (the same in one thread), ``batched_prange_net_ticks_per_s`` (one prange
    region with every tick inside, the arena kernel's shape).
    """
    rng = np.random.default_rng(seed)
    genomes = [Genome.random(rng) for _ in range(n)]
    pack_s = best_seconds(lambda: pack(genomes), repeats)
    p = pack(genomes)
    x = rng.uniform(0.0, 1.0, (n, p.n_inputs))
    out = np.empty((n, p.n_outputs))
    t0 = time.perf_counter()
    _run_serial(1, x, out, p.arrays(), p.max_neurons)
    _run_batched(1, x, out, p.arrays(), p.max_neurons)
    step_all(*p.arrays(), x, out)
    compile_s = time.perf_counter() - t0

    def serial():
        _run_serial(ticks, x, out, p.arrays(), p.max_neurons)

    def parallel():
        for _ in range(ticks):
            step_all(*p.arrays(), x, out)

    def batched():
        _run_batched(ticks, x, out, p.arrays(), p.max_neurons)

    threads = numba.get_num_threads()
    result = {"n": n, "ticks": ticks, "links_per_net": int(p.link_start[1] - p.link_start[0]),
              "pack_s": pack_s, "compile_s": compile_s, "threads": threads}
    result["serial_net_ticks_per_s"] = n * ticks / best_seconds(serial, repeats)
    result["prange_net_ticks_per_s"] = n * ticks / best_seconds(parallel, repeats)
    result["batched_prange_net_ticks_per_s"] = n * ticks / best_seconds(batched, repeats)
    numba.set_num_threads(1)
    try:
        result["prange_1thread_net_ticks_per_s"] = n * ticks / best_seconds(parallel, repeats)
    finally:
        numba.set_num_threads(threads)
    return result


def bench_dense_vs_sparse(
    n: int = 1600,
    ticks: int = 200,
    seed: int = 0,
    cases: tuple[tuple[int, float], ...] = ((5, 1.0), (5, 0.5), (20, 0.3), (50, 0.1)),
    repeats: int = 3,
) -> list[dict[str, Any]]:
    """Single-thread network-ticks/s of link lists vs dense matrices.

    ``cases``: (hidden neurons, link density) pairs; (5, 1.0) is the paper's
    initial network, the others stand for what structural evolution grows.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for hidden, density in cases:
        p = pack(_random_structures(rng, n, hidden, density))
        mat_start, mat = _dense_matrices(p)
        x = rng.uniform(0.0, 1.0, (n, p.n_inputs))
        out_s, out_d = np.empty((n, p.n_outputs)), np.empty((n, p.n_outputs))
        act_d = p.act.copy()
        _run_serial(1, x, out_s, p.arrays(), p.max_neurons)
        _run_dense(1, x, out_d, p.node_start, p.bias, act_d, mat_start, mat, p.max_neurons)
        # one tick from the same state: the forms agree to rounding
        diff = float(np.abs(out_s - out_d).max())
        sparse_s = best_seconds(lambda p=p, x=x, o=out_s: _run_serial(
            ticks, x, o, p.arrays(), p.max_neurons), repeats)
        dense_s = best_seconds(lambda p=p, x=x, o=out_d, a=act_d, ms=mat_start, m=mat: _run_dense(
            ticks, x, o, p.node_start, p.bias, a, ms, m, p.max_neurons), repeats)
        rows.append({"hidden": hidden, "density": density,
                     "links_per_net": p.link_w.shape[0] / n,
                     "sparse_net_ticks_per_s": n * ticks / sparse_s,
                     "dense_net_ticks_per_s": n * ticks / dense_s,
                     "first_tick_max_diff": diff})
    return rows


def main() -> None:
    res = bench_networks()
    print(f"{res['n']} networks x {res['ticks']} ticks, {res['links_per_net']} links each")
    print(f"  pack          {res['pack_s'] * 1e3:8.1f} ms")
    print(f"  compile       {res['compile_s']:8.2f} s")
    for key in ("serial", "prange_1thread", "prange", "batched_prange"):
        print(f"  {key:14s}{res[key + '_net_ticks_per_s'] / 1e6:8.3f} M network-ticks/s")
    print(f"  (prange with {res['threads']} threads)")
    print("dense vs sparse, one thread, M network-ticks/s:")
    for r in bench_dense_vs_sparse():
        print(f"  hidden {r['hidden']:3d} density {r['density']:.1f} "
              f"({r['links_per_net']:6.1f} links): sparse {r['sparse_net_ticks_per_s'] / 1e6:6.3f}"
              f"  dense {r['dense_net_ticks_per_s'] / 1e6:6.3f}  (diff {r['first_tick_max_diff']:.1e})")


if __name__ == "__main__":
    main()
