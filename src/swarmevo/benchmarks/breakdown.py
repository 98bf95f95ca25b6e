"""Where the time of a robot-tick goes (`swarmevo bench`, the breakdown keys).

Each component is timed on one thread, in microseconds per robot-tick, in the
default docs/spec.md §4 arena with paper-size networks (``Genome.random`` "H",
5 hidden neurons, 133 links):

- ``network_us``: one tick (5 synchronous updates) of one network,
  ``PackedNetworks.step`` on many networks at once, with sensor values
  recorded from a real run as inputs;
- ``network_evolved_us``: the same with evolved networks, the ones the
  experiments actually run: the 40 genomes of the H population that the v2.1
  preparation selected (``benchmarks/data/evolved-H.json``, a copy of
  ``docs/results/v2.1-prepare/H.json``: 25 hidden neurons and 129 link genes
  on average, about half the hidden neurons without a path to an output);
- ``network_evolved_arena_us``: the evolved networks stepped as the arena
  kernel steps them: the four of an arena at once (``group_step``, their live
  rows sharing blocks of vector lanes, :func:`swarmevo.network.group_lanes`),
  per network tick;
- ``vision_us`` / ``proximity_us``: one call of
  :func:`swarmevo.arena.vision.vision` / :func:`swarmevo.arena.proximity.proximity`
  from a compiled loop over robot poses, stations and station colours
  recorded from a real :class:`~swarmevo.arena.batch.ArenaBatch` run (so the
  scene is the one the kernel sees: robots at walls, on stations, near each other);
- ``physics_stations_us``: a tick without sensors or networks (motion,
  collisions, stations, encounters): ``ArenaBatch.step_actions`` with the motor
  commands of the robots' own networks; the fixed Python cost of the call is
  removed by timing two batch sizes and taking the slope;
- ``python_overhead_us_per_evaluation``: the runner's Python work per robot
  and evaluation period: one island cycle (``next_offspring``: parent and mate
  selection, recombination, mutation; ``report``: fitness update and survivor
  selection) plus packing that robot's offspring (``swarmevo.network.pack`` of
  all islands' offspring at once, divided by their number).
  ``python_overhead_us_per_robot_tick`` spreads it over an evaluation period
  (``evaluation_ticks``, the experiments' default 2,500).

Only public interfaces are used (``ArenaBatch`` run/step_actions/observations/
array/scene, ``pack`` and ``PackedNetworks.step``, ``vision``, ``proximity``,
``Island``, ``group_lanes`` and ``group_step``), so the numbers stay comparable across kernel rewrites. Compile
time (or cache loading) happens in warm-up calls and is excluded.

Run: ``.venv/bin/python -m swarmevo.benchmarks.breakdown``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from swarmevo._jit import njit
from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import box_arrays
from swarmevo.arena.proximity import proximity, proximity_dirs
from swarmevo.arena.vision import vision, vision_scratch_size
from swarmevo.benchmarks.network import best_seconds
from swarmevo.network import group_step

__all__ = ["Recording", "bench_breakdown", "one_thread", "record_scenes"]

#: the experiments' default evaluation period (docs/spec.md §3), for the per-tick overhead
EVALUATION_TICKS = 2500


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Numba parallel regions run on one thread inside the block."""
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def _genomes(rng: np.random.Generator, n: int) -> list:
    from swarmevo.genome import Genome

    return [Genome.random(rng, "H", hidden=5) for _ in range(n)]


def _schedule() -> list:
    from swarmevo.experiment.registry import paper_schedule

    return paper_schedule("structural")


def _vision_scratch(n_discs: int, n_boxes: int) -> np.ndarray:
    return np.zeros(int(vision_scratch_size(n_discs, n_boxes)))


@dataclass(frozen=True)
class Recording:
    """Frames of a real run: ``poses[f, r]`` = (x, y, heading), ``discs[f]`` = stations
    then robots (x, y, r), ``disc_col[f]`` their colours, ``inputs[f, r]`` the 12 sensor
    values; plus the arena's fixed geometry."""

    config: ArenaConfig
    poses: np.ndarray
    discs: np.ndarray
    disc_col: np.ndarray
    inputs: np.ndarray
    boxes: np.ndarray
    box_col: np.ndarray
    wall_col: np.ndarray
    prox_dirs: np.ndarray

    @property
    def n_stations(self) -> int:
        return self.discs.shape[1] - self.poses.shape[1]


def record_scenes(n_arenas: int = 8, frames: int = 250, stride: int = 20, seed: int = 0) -> Recording:
    """Run ``n_arenas`` arenas (structural schedule, random H networks) and keep every
    arena's scene each ``stride`` ticks: ``n_arenas * frames`` frames."""
    config = ArenaConfig()
    ss = np.random.SeedSequence(seed)
    batch = ArenaBatch(config, ss.spawn(n_arenas), _schedule())
    rng = np.random.default_rng(ss.spawn(1)[0])
    batch.set_genomes([_genomes(rng, config.n_robots) for _ in range(n_arenas)])
    S, R = batch.n_stations, batch.n_robots
    n = n_arenas * frames
    poses = np.zeros((n, R, 3))
    discs = np.zeros((n, S + R, 3))
    disc_col = np.zeros((n, S + R, 3))
    inputs = np.zeros((n, R, 12))
    discs[:, :S, 2] = config.station_radius
    discs[:, S:, 2] = config.robot_radius
    disc_col[:, S:] = config.robot_color
    for f in range(frames):
        batch.run(stride)
        pose, stations, obs = batch.array("pose"), batch.array("stations"), batch.observations()
        for a in range(n_arenas):
            i = f * n_arenas + a
            poses[i] = pose[a]
            discs[i, :S, :2] = stations[a]
            discs[i, S:, :2] = pose[a, :, :2]
            disc_col[i, :S] = [s["color"] for s in batch.scene(a)["stations"]]
            inputs[i] = obs[a]
    boxes, box_col = box_arrays(config)
    return Recording(config, poses, discs, disc_col, inputs, boxes, box_col,
                     np.array(config.stripe_colors, dtype=np.float64),
                     proximity_dirs(config.proximity_angles))


@njit(cache=True)
def _loop_vision(poses, discs, disc_col, n_st, width, height, stripe, wall_col, boxes,
                 box_col, fov, out, scratch):
    acc = 0.0
    for f in range(poses.shape[0]):
        for r in range(poses.shape[1]):
            vision(poses[f, r, 0], poses[f, r, 1], poses[f, r, 2], n_st + r, width, height,
                   stripe, wall_col, boxes, box_col, discs[f], disc_col[f], fov, out, scratch)
            acc += out[4]
    return acc


@njit(cache=True)
def _loop_proximity(poses, discs, n_st, radius, width, height, boxes, dirs, prox_range, out):
    acc = 0.0
    for f in range(poses.shape[0]):
        for r in range(poses.shape[1]):
            proximity(poses[f, r, 0], poses[f, r, 1], poses[f, r, 2], radius, n_st + r,
                      width, height, boxes, discs[f], dirs, prox_range, out)
            acc += out[1]
    return acc


def bench_sensors_recorded(rec: Recording, repeats: int = 3) -> dict[str, float]:
    """``vision_us`` and ``proximity_us``: microseconds per call over the recorded frames."""
    c = rec.config
    out = np.zeros(12)
    scratch = _vision_scratch(rec.discs.shape[1], rec.boxes.shape[0])
    vis = (rec.poses, rec.discs, rec.disc_col, rec.n_stations, c.width, c.height,
           c.stripe_length, rec.wall_col, rec.boxes, rec.box_col, c.vision_fov, out, scratch)
    prox = (rec.poses, rec.discs, rec.n_stations, c.robot_radius, c.width, c.height,
            rec.boxes, rec.prox_dirs, c.proximity_range, out)
    _loop_vision(rec.poses[:1], *vis[1:])  # compiles or loads the cache
    _loop_proximity(rec.poses[:1], *prox[1:])
    calls = rec.poses.shape[0] * rec.poses.shape[1]
    return {"vision_us": best_seconds(lambda: _loop_vision(*vis), repeats) / calls * 1e6,
            "proximity_us": best_seconds(lambda: _loop_proximity(*prox), repeats) / calls * 1e6}


def evolved_genomes() -> list:
    """The genomes of an evolved H population (see ``network_evolved_us``)."""
    from importlib import resources

    from swarmevo.io import parse_json, population_from_dict

    text = resources.files("swarmevo.benchmarks").joinpath("data/evolved-H.json").read_text()
    pop = population_from_dict(parse_json(text, "evolved-H.json"))
    return [g for i in range(len(pop.islands)) for g in pop.genomes(i)]


def bench_network_step(rec: Recording, n_nets: int = 1024, ticks: int = 200, seed: int = 0,
                       repeats: int = 3) -> dict[str, float]:
    """``network_us`` (paper-size random networks) and ``network_evolved_us`` (an
    evolved population, repeated): one network tick, ``PackedNetworks.step`` on
    ``n_nets`` networks."""
    genomes = _genomes(np.random.default_rng(seed), n_nets)
    evolved = evolved_genomes()
    evolved = [evolved[i % len(evolved)] for i in range(n_nets)]
    return {"network_us": _network_us(rec, genomes, ticks, repeats),
            "network_evolved_us": _network_us(rec, evolved, ticks, repeats),
            "network_evolved_arena_us": _group_us(rec, evolved, ticks, repeats)}


@njit(cache=True)
def _group_ticks(group, ticks, xs, out, node_start, bias, act, w_start, w, blk_start, blk_ptr,
                 lane_row, lane_bias, lane_src, lane_w, scratch):
    n_groups = out.shape[0] // group
    for t in range(ticks):
        x = xs[t % xs.shape[0]]
        for g in range(n_groups):
            group_step(g, x[g * group:(g + 1) * group], out[g * group:(g + 1) * group],
                       node_start, bias, act, w_start, w, blk_start, blk_ptr, lane_row,
                       lane_bias, lane_src, lane_w, scratch)


def _group_us(rec: Recording, genomes: list, ticks: int, repeats: int) -> float:
    """One network tick, the networks stepped in groups of an arena's robots."""
    from swarmevo.network import group_lanes, group_scratch_size, pack

    group = ArenaConfig().n_robots
    genomes = genomes[:len(genomes) // group * group]
    p = pack(genomes)
    lanes = group_lanes(p.node_start, p.w_start, p.row_start, p.link_src, p.link_w, p.bias,
                        group)
    rows = rec.inputs.reshape(-1, p.n_inputs)
    k = max(1, min(8, rows.shape[0] // p.n_nets))
    xs = np.ascontiguousarray(np.stack([np.resize(rows[i * p.n_nets:], (p.n_nets, p.n_inputs))
                                        for i in range(k)]))
    out = np.empty((p.n_nets, p.n_outputs))
    scratch = np.zeros(group_scratch_size(p.node_start, lanes[0]))
    args = (p.node_start, p.bias, p.act, p.w_start, p.w, *lanes, scratch)
    _group_ticks(group, 1, xs, out, *args)  # compiles or loads the cache
    seconds = best_seconds(lambda: _group_ticks(group, ticks, xs, out, *args), repeats)
    return seconds / (ticks * p.n_nets) * 1e6


def _network_us(rec: Recording, genomes: list, ticks: int, repeats: int) -> float:
    from swarmevo.network import pack

    p = pack(genomes)
    n_nets = p.n_nets
    rows = rec.inputs.reshape(-1, p.n_inputs)
    k = max(1, rows.shape[0] // n_nets)
    xs = [np.ascontiguousarray(np.resize(rows[i * n_nets:], (n_nets, p.n_inputs)))
          for i in range(min(k, 8))]
    out = np.empty((p.n_nets, p.n_outputs))
    p.step(xs[0], out)  # compiles or loads the cache

    def run() -> None:
        for t in range(ticks):
            p.step(xs[t % len(xs)], out)

    return best_seconds(run, repeats) / (ticks * n_nets) * 1e6


def _step_actions_median(n_arenas: int, ticks: int, seed: int) -> float:
    """Median seconds of one ``step_actions`` call (calls without encounters), robots
    driven by their own networks."""
    from swarmevo.network import pack

    config = ArenaConfig()
    ss = np.random.SeedSequence(seed)
    batch = ArenaBatch(config, ss.spawn(n_arenas), _schedule())
    R = batch.n_robots
    nets = pack(_genomes(np.random.default_rng(ss.spawn(1)[0]), n_arenas * R))
    motors = np.empty((nets.n_nets, nets.n_outputs))
    times = []
    warmup = 20
    for t in range(warmup + ticks):
        nets.step(batch.observations().reshape(n_arenas * R, -1), motors)
        actions = motors.reshape(n_arenas, R, 2)
        t0 = time.perf_counter()
        enc = batch.step_actions(actions)
        dt = time.perf_counter() - t0
        if t >= warmup and len(enc) == 0:  # with encounters the call also gathers them in Python
            times.append(dt)
    return float(np.median(times)) if times else dt


def bench_physics(small: int = 1, large: int = 128, ticks: int = 300, seed: int = 0) -> dict[str, float]:
    """``physics_stations_us``: per robot-tick cost of ``step_actions`` (motion,
    collisions, stations, encounters), slope between ``small`` and ``large`` arenas."""
    t_small = _step_actions_median(small, ticks, seed)
    t_large = _step_actions_median(large, ticks, seed + 1)
    R = ArenaConfig().n_robots
    slope = (t_large - t_small) / ((large - small) * R)
    if not slope > 0:  # a noisy machine: the whole call per robot, an upper bound
        slope = t_large / (large * R)
    return {"physics_stations_us": slope * 1e6,
            "step_actions_call_us": t_small * 1e6}


def bench_python_overhead(n_islands: int = 64, cycles: int = 10, seed: int = 0) -> dict[str, float]:
    """The runner's Python work per robot and evaluation: island cycle + packing.

    ``n_islands`` islands (default ``IslandParams``: mu 10, recombination,
    structural mutation, H networks of 5 hidden neurons) each do ``cycles``
    cycles; every cycle packs all offspring at once, as the runner does. The
    figure is the median cycle (the first, warm-up cycle excluded).
    """
    from swarmevo.algorithms.island import Island, IslandParams
    from swarmevo.network import pack

    ss = np.random.SeedSequence(seed)
    params = IslandParams()
    islands = [Island.random(params, child) for child in ss.spawn(n_islands)]
    scores = np.random.default_rng(ss.spawn(1)[0]).uniform(0.0, 20.0, (cycles + 1, n_islands))
    island_s, pack_s = [], []
    for c in range(cycles + 1):
        t0 = time.perf_counter()
        offspring = [isl.next_offspring() for isl in islands]
        t1 = time.perf_counter()
        pack(offspring)
        t2 = time.perf_counter()
        for isl, score in zip(islands, scores[c], strict=True):
            isl.report(float(score))
        t3 = time.perf_counter()
        if c:
            island_s.append((t1 - t0) + (t3 - t2))
            pack_s.append(t2 - t1)
    island_us = float(np.median(island_s)) / n_islands * 1e6
    pack_us = float(np.median(pack_s)) / n_islands * 1e6
    total = island_us + pack_us
    return {"python_overhead_us_per_evaluation": total,
            "island_cycle_us_per_evaluation": island_us,
            "pack_us_per_evaluation": pack_us,
            "evaluation_ticks": EVALUATION_TICKS,
            "python_overhead_us_per_robot_tick": total / EVALUATION_TICKS}


def bench_breakdown(quick: bool = False, seed: int = 0, repeats: int = 3) -> dict[str, Any]:
    """All breakdown keys (see the module docstring), on one thread.

    ``quick``: tiny sizes (a few seconds after compilation), for tests; the
    numbers are then rough.
    """
    if quick:
        sizes = {"arenas": 2, "frames": 20, "nets": 64, "net_ticks": 20, "large": 8,
                 "phys_ticks": 30, "islands": 8, "cycles": 2}
        repeats = 1
    else:
        sizes = {"arenas": 8, "frames": 250, "nets": 1024, "net_ticks": 200, "large": 128,
                 "phys_ticks": 300, "islands": 64, "cycles": 10}
    t0 = time.perf_counter()
    rec = record_scenes(sizes["arenas"], sizes["frames"], seed=seed)
    result: dict[str, Any] = {}
    with one_thread():
        result.update(bench_network_step(rec, sizes["nets"], sizes["net_ticks"], seed, repeats))
        result.update(bench_sensors_recorded(rec, repeats))
        result.update(bench_physics(1, sizes["large"], sizes["phys_ticks"], seed))
    result.update(bench_python_overhead(sizes["islands"], sizes["cycles"], seed))
    result["sum_of_components_us"] = (result["network_us"] + result["vision_us"]
                                      + result["proximity_us"] + result["physics_stations_us"])
    result["recorded_robot_poses"] = int(rec.poses.shape[0] * rec.poses.shape[1])
    result["breakdown_seconds"] = time.perf_counter() - t0
    return result


def main() -> None:
    for key, value in bench_breakdown().items():
        print(f"{key:36s} {value:.4g}" if isinstance(value, float) else f"{key:36s} {value}")


if __name__ == "__main__":
    main()
