"""Speed of the full compiled arena tick (`swarmevo bench`).

Measures robot-ticks per second for the whole tick (sensors, paper-size
networks: Genome.random "H", 5 hidden neurons, 133 links; motion, collisions,
stations, encounters) in the default docs/spec.md §4 arena with the structural
experiment's schedule: one arena on one thread, and a batch on all threads;
and the batch again with evolved networks (``batch_evolved_robot_ticks_per_s``:
the H population of the v2.1 preparation, see
:func:`swarmevo.benchmarks.breakdown.evolved_genomes`), which is what the
experiments run once evolution has shaped the networks. Compile time is measured apart (the first, tiny call) and excluded; the
batch is warmed up by one untimed call of the timed size (which compiles the
parallel kernel) before it is timed.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.benchmarks.network import best_seconds
from swarmevo.experiment.registry import paper_schedule


def _batch(n_arenas: int, seed: int, evolved: bool = False) -> ArenaBatch:
    from swarmevo.benchmarks.breakdown import evolved_genomes
    from swarmevo.genome import Genome

    config = ArenaConfig()
    ss = np.random.SeedSequence(seed)
    seeds = ss.spawn(n_arenas)
    batch = ArenaBatch(config, seeds, paper_schedule("structural"))
    R = config.n_robots
    if evolved:
        pool = evolved_genomes()
        batch.set_genomes([[pool[(a * R + r) % len(pool)] for r in range(R)]
                           for a in range(n_arenas)])
    else:
        rng = np.random.default_rng(ss.spawn(1)[0])
        batch.set_genomes([[Genome.random(rng, "H", hidden=5) for _ in range(R)]
                           for _ in range(n_arenas)])
    return batch


def _rate(batch: ArenaBatch, ticks: int, repeats: int) -> float:
    """Best of ``repeats`` timings (the machine may be shared), robot-ticks/s."""
    return batch.n_arenas * batch.n_robots * ticks / best_seconds(lambda: batch.run(ticks),
                                                                   repeats)


def bench_arena(batch_arenas: int = 64, ticks: int = 5000, seed: int = 0,
                repeats: int = 3) -> dict:
    """Robot-ticks per second: one arena on one thread, and ``batch_arenas`` on all.

    Returns a dict with ``single_arena_robot_ticks_per_s``,
    ``batch_robot_ticks_per_s``, ``batch_evolved_robot_ticks_per_s``, ``batch_arenas``, ``compile_seconds``,
    ``threads`` and the settings used. The figures are the best of
    ``repeats`` runs of ``ticks`` ticks each (single arena: 10 x ``ticks``).
    """
    threads = numba.config.NUMBA_NUM_THREADS
    t0 = time.perf_counter()
    single = _batch(1, seed)
    single.run(1)  # compiles (or loads the cache): excluded from the rates
    compile_seconds = time.perf_counter() - t0
    previous = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single_rate = _rate(single, 10 * ticks, repeats)
    finally:
        numba.set_num_threads(previous)
    batch = _batch(batch_arenas, seed + 1)
    # warm-up of the timed call's own size: a big enough batch runs the parallel
    # kernel, which run(1) (serial, on the calling thread) would not compile
    batch.run(ticks)
    batch_rate = _rate(batch, ticks, repeats)
    evolved = _batch(batch_arenas, seed + 2, evolved=True)
    evolved.run(ticks)
    evolved_rate = _rate(evolved, ticks, repeats)
    return {
        "single_arena_robot_ticks_per_s": float(single_rate),
        "batch_robot_ticks_per_s": float(batch_rate),
        "batch_evolved_robot_ticks_per_s": float(evolved_rate),
        "batch_arenas": int(batch_arenas),
        "robots_per_arena": int(batch.n_robots),
        "ticks": int(ticks),
        "repeats": int(repeats),
        "compile_seconds": float(compile_seconds),
        "threads": int(previous if previous else threads),
    }
