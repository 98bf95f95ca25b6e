"""Speed of the compiled sensors (docs/spec.md §4.6) in the default arena.

``bench_sensors(seed=0) -> dict``: vision, proximity and full 12-input sensor
calls per second on one thread, in the default docs/spec.md §4 scene (2 x 2 m, 3 boxes
of 0.3 m, 10 stations r = 0.05, 4 robots r = 0.03), over many random robot
poses placed as at the start of a run. Compile time (or cache load) is
measured apart and excluded from the rates.

Run: ``.venv/bin/python -m swarmevo.benchmarks.sensors``.
"""

from __future__ import annotations

import time

import numpy as np

from swarmevo._jit import njit
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import box_arrays, place_robots, place_stations
from swarmevo.arena.proximity import proximity, proximity_dirs
from swarmevo.arena.sensors import sensor_scratch_size, sensors
from swarmevo.arena.vision import vision


@njit(cache=True)
def _loop_vision(poses, n_st, width, height, stripe, wall_col, boxes, box_col, discs,
                 disc_col, fov, out, scratch):
    acc = 0.0
    for p in range(poses.shape[0]):
        for r in range(poses.shape[1]):
            discs[n_st + r, 0] = poses[p, r, 0]
            discs[n_st + r, 1] = poses[p, r, 1]
        for r in range(poses.shape[1]):
            vision(poses[p, r, 0], poses[p, r, 1], poses[p, r, 2], n_st + r, width, height,
                   stripe, wall_col, boxes, box_col, discs, disc_col, fov, out, scratch)
            acc += out[4]
    return acc


@njit(cache=True)
def _loop_proximity(poses, n_st, radius, width, height, boxes, discs, dirs, rng_, out):
    acc = 0.0
    for p in range(poses.shape[0]):
        for r in range(poses.shape[1]):
            discs[n_st + r, 0] = poses[p, r, 0]
            discs[n_st + r, 1] = poses[p, r, 1]
        for r in range(poses.shape[1]):
            proximity(poses[p, r, 0], poses[p, r, 1], poses[p, r, 2], radius, n_st + r,
                      width, height, boxes, discs, dirs, rng_, out)
            acc += out[1]
    return acc


@njit(cache=True)
def _loop_sensors(poses, n_st, radius, width, height, stripe, wall_col, boxes, box_col,
                  discs, disc_col, fov, dirs, rng_, out, scratch):
    acc = 0.0
    for p in range(poses.shape[0]):
        for r in range(poses.shape[1]):
            discs[n_st + r, 0] = poses[p, r, 0]
            discs[n_st + r, 1] = poses[p, r, 1]
        for r in range(poses.shape[1]):
            sensors(poses[p, r, 0], poses[p, r, 1], poses[p, r, 2], radius, n_st + r,
                    width, height, stripe, wall_col, boxes, box_col, discs, disc_col, fov,
                    dirs, rng_, out, scratch)
            acc += out[4] + out[10]
    return acc


def default_scene(seed: int = 0, n_poses: int = 2000):
    """Default docs/spec.md §4 arena: (config, arrays dict, poses[n_poses, n_robots, 3])."""
    config = ArenaConfig()
    rng = np.random.default_rng(seed)
    stations = place_stations(config, rng)
    poses = np.stack([place_robots(config, rng, stations) for _ in range(n_poses)])
    boxes, box_col = box_arrays(config)
    n_st, n_r = len(stations), config.n_robots
    discs = np.zeros((n_st + n_r, 3))
    discs[:n_st, :2] = stations
    discs[:n_st, 2] = config.station_radius
    discs[n_st:, 2] = config.robot_radius
    disc_col = np.zeros((n_st + n_r, 3))
    disc_col[:n_st] = config.red  # half of the blinking cycle; colours do not change speed
    disc_col[n_st:] = config.robot_color
    arrays = {
        "n_st": n_st, "width": config.width, "height": config.height,
        "stripe": config.stripe_length,
        "wall_col": np.array(config.stripe_colors, dtype=np.float64),
        "boxes": boxes, "box_col": box_col, "discs": discs, "disc_col": disc_col,
        "fov": config.vision_fov, "dirs": proximity_dirs(config.proximity_angles),
        "range": config.proximity_range, "radius": config.robot_radius,
    }
    return config, arrays, poses


def bench_sensors(seed: int = 0, n_poses: int = 2000, repeats: int = 5) -> dict:
    """Calls per CPU second of vision, proximity and sensors (one thread, best of ``repeats``).

    CPU time of the calling thread (``time.thread_time``), so that a shared
    machine does not count other processes' time against the sensors.

    Returns ``vision_calls_per_s``, ``proximity_calls_per_s``,
    ``sensors_calls_per_s``, the matching ``*_ns_per_call``, ``compile_seconds``
    (first calls, excluded from the rates) and ``calls`` per timing.
    """
    _, s, poses = default_scene(seed, n_poses)
    out = np.zeros(12)
    scratch = np.zeros(sensor_scratch_size(len(s["discs"]), len(s["boxes"])))
    vis_args = (s["n_st"], s["width"], s["height"], s["stripe"], s["wall_col"], s["boxes"],
                s["box_col"], s["discs"], s["disc_col"], s["fov"], out, scratch)
    prox_args = (s["n_st"], s["radius"], s["width"], s["height"], s["boxes"], s["discs"],
                 s["dirs"], s["range"], out)
    sens_args = (s["n_st"], s["radius"], s["width"], s["height"], s["stripe"], s["wall_col"],
                 s["boxes"], s["box_col"], s["discs"], s["disc_col"], s["fov"], s["dirs"],
                 s["range"], out, scratch)
    loops = {"vision": (_loop_vision, vis_args), "proximity": (_loop_proximity, prox_args),
             "sensors": (_loop_sensors, sens_args)}
    t0 = time.perf_counter()
    for fn, args in loops.values():
        fn(poses[:1], *args)
    result: dict = {"compile_seconds": time.perf_counter() - t0}
    calls = poses.shape[0] * poses.shape[1]
    for name, (fn, args) in loops.items():
        best = float("inf")
        for _ in range(repeats):
            t1 = time.thread_time()
            fn(poses, *args)
            best = min(best, time.thread_time() - t1)
        result[f"{name}_calls_per_s"] = calls / best
        result[f"{name}_ns_per_call"] = best / calls * 1e9
    result["calls"] = calls
    result["seed"] = seed
    return result


if __name__ == "__main__":
    for key, value in bench_sensors().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
