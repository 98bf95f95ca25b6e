"""Side-by-side comparison of two versions of the grid's vision (a developer's tool).

The grid path (:mod:`swarmevo.arena.vision_grid`, arenas of
``GRID_MIN_OBJECTS`` discs and boxes or more) as :mod:`tools.vision_ab` does it
for the full sweep: another checkout's ``swarmevo/arena/vision_grid.py`` is
loaded next to the installed one, both compiled afresh, and both run on the
same recorded views, in one process, in alternating rounds (on a shared
machine only such figures compare). The views are those of real runs: one
arena of ``scale_to_robots = N`` per seed (random H networks, docs/spec.md
§4.9), its stations and robots every ``stride`` ticks. It says

- the largest difference between the two over every output of every view, 3
  and 9 bins (the grid path's sums agree to rounding, not bit for bit), and how
  many views differ by more than 1e-12;
- the microseconds per view of each, the best of ``rounds`` rounds, and their
  ratio, per seed and over all of them (a change that pays under one seed's
  geometry only is no gain).

Run: ``python -m tools.vision_grid_ab /path/to/other/checkout [--robots 64]
[--seeds 0 1 2] [--rounds 7]`` (the checkout's root, its ``src`` folder, or the
file itself; it must take the arguments of the installed ``vision_grid_bins``
and ``vision_grid_scratch_size``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numba import njit

import swarmevo.arena
from tools.ab import find_module_file, load_copy

__all__ = ["compare", "main", "record_swarm"]


def record_swarm(n_robots: int, seed: int, frames: int, stride: int) -> dict[str, Any]:
    """One arena of ``scale_to_robots = n_robots``: its disc list (stations, then robots)
    and headings every ``stride`` ticks, its boxes and its grid's shape."""
    from swarmevo.arena.batch import ArenaBatch
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.arena.layout import box_arrays
    from swarmevo.genome import Genome

    config = ArenaConfig(scale_to_robots=n_robots)
    batch = ArenaBatch(config, [seed])
    rng = np.random.default_rng(seed)
    batch.set_genomes([[Genome.random(rng, "H", hidden=5) for _ in range(n_robots)]])
    n_st = batch.n_stations
    discs = np.zeros((frames, n_st + n_robots, 3))
    disc_col = np.zeros_like(discs)
    heading = np.zeros((frames, n_robots))
    discs[:, :n_st, 2] = config.station_radius
    discs[:, n_st:, 2] = config.robot_radius
    disc_col[:, n_st:] = config.robot_color
    for f in range(frames):
        batch.run(stride)
        pose = batch.array("pose")[0]
        discs[f, :n_st, :2] = batch.array("stations")[0]
        discs[f, n_st:, :2] = pose[:, :2]
        disc_col[f, :n_st] = [s["color"] for s in batch.scene(0)["stations"]]
        heading[f] = pose[:, 2]
    boxes, box_col = box_arrays(config)
    p = batch._params
    return {"discs": discs, "disc_col": disc_col, "heading": heading, "n_st": n_st,
            "boxes": boxes, "box_col": box_col, "grid": (p.grid_h, p.grid_nx, p.grid_ny, p.r_max),
            "geo": (config.width, config.height, config.stripe_length,
                    np.array(config.stripe_colors, dtype=np.float64))}


def _loop(vision_grid_bins):
    from swarmevo.arena.grid import build_disc_grid

    @njit(cache=False)
    def views(discs, disc_col, heading, n_st, width, height, stripe, wall_col, boxes, box_col,
              fov, n_bins, res, scratch, h, nx, ny, r_max, cs, ci, bs, bi):
        for f in range(discs.shape[0]):
            build_disc_grid(discs[f], h, nx, ny, cs, ci)
            for r in range(heading.shape[1]):
                i = n_st + r
                vision_grid_bins(discs[f, i, 0], discs[f, i, 1], heading[f, r], i, width, height,
                                 stripe, wall_col, boxes, box_col, discs[f], disc_col[f], fov,
                                 n_bins, res[f, r], scratch, h, nx, ny, r_max, cs, ci, bs, bi)
    return views


def compare(other: Path | str, robots: int = 64, seeds: tuple[int, ...] = (0, 1, 2),
            rounds: int = 7, frames: int = 40, stride: int = 50) -> dict[str, Any]:
    """Agreement and speed of the installed grid vision against ``other``'s (the module)."""
    here = Path(swarmevo.arena.__file__).resolve().parent / "vision_grid.py"
    with tempfile.TemporaryDirectory(prefix="swarmevo-vision-grid-ab-") as folder:
        mods = [load_copy(find_module_file(other, "arena/vision_grid.py"),
                          "swarmevo_vision_grid_other", Path(folder)),
                load_copy(here, "swarmevo_vision_grid_here", Path(folder))]
        return _compare(mods, robots, seeds, rounds, frames, stride)


def _compare(mods: list[ModuleType], robots: int, seeds: tuple[int, ...], rounds: int,
             frames: int, stride: int) -> dict[str, Any]:
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.arena.grid import box_grid

    fov = ArenaConfig().vision_fov
    loops = [_loop(m.vision_grid_bins) for m in mods]
    worst = 0.0
    differing = calls = 0
    per_seed = []
    for seed in seeds:
        rec = record_swarm(robots, seed, frames, stride)
        h, nx, ny, r_max = rec["grid"]
        bs, bi = box_grid(rec["boxes"], h, nx, ny)
        cs = np.zeros(nx * ny + 1, np.int64)
        ci = np.zeros(rec["discs"].shape[1], np.int64)
        n_d, n_b = rec["discs"].shape[1], rec["boxes"].shape[0]
        scratch = [np.zeros(int(m.vision_grid_scratch_size(n_d, n_b))) for m in mods]
        args = (rec["discs"], rec["disc_col"], rec["heading"], rec["n_st"], *rec["geo"],
                rec["boxes"], rec["box_col"], fov)
        grid = (h, nx, ny, r_max, cs, ci, bs, bi)
        for n_bins in (3, 9):
            res = [np.zeros(rec["heading"].shape + (3 * n_bins,)) for _ in mods]
            for k in (0, 1):
                loops[k](*args, n_bins, res[k], scratch[k], *grid)
            diff = np.abs(res[0] - res[1]).max(axis=2)
            worst = max(worst, float(diff.max()))
            differing += int((diff > 1e-12).sum())
            calls += diff.size
        best = [float("inf"), float("inf")]
        out = [np.zeros(rec["heading"].shape + (9,)) for _ in mods]
        for _ in range(rounds):
            for k in (0, 1):
                t0 = time.process_time()
                loops[k](*args, 3, out[k], scratch[k], *grid)
                best[k] = min(best[k], time.process_time() - t0)
        views = rec["heading"].size
        per_seed.append({"seed": seed, "other_us": best[0] / views * 1e6,
                         "this_us": best[1] / views * 1e6, "ratio": best[1] / best[0]})
    return {"robots": robots, "views_compared": calls, "views_differing": differing,
            "max_difference": worst, "seeds": per_seed, "rounds": rounds,
            "ratio_this_over_other": sum(s["this_us"] for s in per_seed)
            / sum(s["other_us"] for s in per_seed)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.vision_grid_ab",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("other", help="another checkout (its root or src folder) or its "
                        "vision_grid.py")
    parser.add_argument("--robots", type=int, default=64, help="robots of the arena (>= 32)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--rounds", type=int, default=7, help="alternating timing rounds")
    parser.add_argument("--frames", type=int, default=40, help="recorded frames per seed")
    args = parser.parse_args(argv)
    if args.robots < 32 or args.frames < 1:
        print("vision_grid_ab: --robots must be at least 32 (the grid's arenas) and "
              "--frames at least 1", file=sys.stderr)
        return 2
    try:
        result = compare(args.other, robots=args.robots, seeds=tuple(args.seeds),
                         rounds=max(1, args.rounds), frames=args.frames)
    except (FileNotFoundError, ImportError) as err:
        print(f"vision_grid_ab: {err}", file=sys.stderr)
        return 2
    print(f"agreement: {result['views_differing']} of {result['views_compared']} views differ "
          f"by more than 1e-12 (largest difference {result['max_difference']:.3g})")
    for s in result["seeds"]:
        print(f"seed {s['seed']}: other {s['other_us']:.3f} us, this {s['this_us']:.3f} us per "
              f"view, ratio {s['ratio']:.3f}")
    print(f"all seeds: ratio {result['ratio_this_over_other']:.3f} (best of "
          f"{result['rounds']} alternating rounds, CPU time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
