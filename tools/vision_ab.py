"""Side-by-side comparison of two versions of the vision sensor (a developer's tool).

On a shared machine whole-benchmark figures move by 10-30% from one minute to
the next, far more than most changes to a kernel gain; only versions timed in
the same process, in alternating rounds, compare. This loads another
checkout's ``swarmevo/arena/vision.py`` next to the installed one, runs both on
the same recorded scenes (:func:`swarmevo.benchmarks.breakdown.record_scenes`:
robots at walls, on stations, near each other) and on random poses, and says

- whether they give the same bits (every output of every call, 3 and 9 bins);
- the microseconds per call of each, the best of ``rounds`` alternating rounds,
  and their ratio.

Run: ``python -m tools.vision_ab /path/to/other/checkout [--rounds 15]``
(the checkout's root, its ``src`` folder, or the file itself). Both copies are
compiled afresh, without Numba's cache, so nothing stale is compared; that
takes a few seconds. The other file must take the same arguments as the
installed ``vision_bins`` and ``vision_scratch_size``.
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
from swarmevo.benchmarks.breakdown import Recording, record_scenes
from tools.ab import find_module_file, load_copy

__all__ = ["compare", "load_vision", "main"]


def load_vision(path: Path | str, name: str, folder: Path) -> ModuleType:
    """The vision module in ``path`` (a file, a ``src`` folder or a checkout), compiled
    without the on-disk cache, as the module ``name`` (its patched copy in ``folder``)."""
    return load_copy(find_module_file(path, "arena/vision.py"), name, folder)


def _loop(vision_bins):
    @njit(cache=False)
    def views(poses, discs, disc_col, n_st, width, height, stripe, wall_col, boxes, box_col,
              fov, n_bins, res, scratch):
        for f in range(poses.shape[0]):
            for r in range(poses.shape[1]):
                vision_bins(poses[f, r, 0], poses[f, r, 1], poses[f, r, 2], n_st + r, width,
                            height, stripe, wall_col, boxes, box_col, discs[f], disc_col[f],
                            fov, n_bins, res[f, r], scratch)
    return views


def _random_scenes(rec: Recording, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """``n`` frames with the robots and stations anywhere (overlaps allowed)."""
    rng = np.random.default_rng(seed)
    c, s = rec.config, rec.n_stations
    poses = np.repeat(rec.poses[:1], n, 0)
    discs = np.repeat(rec.discs[:1], n, 0)
    r = c.robot_radius
    poses[:, :, 0] = rng.uniform(r, c.width - r, poses.shape[:2])
    poses[:, :, 1] = rng.uniform(r, c.height - r, poses.shape[:2])
    poses[:, :, 2] = rng.uniform(-np.pi, np.pi, poses.shape[:2])
    discs[:, s:, :2] = poses[:, :, :2]
    discs[:, :s, 0] = rng.uniform(0.0, c.width, (n, s))
    discs[:, :s, 1] = rng.uniform(0.0, c.height, (n, s))
    return poses, discs, np.repeat(rec.disc_col[:1], n, 0)


def compare(other: Path | str, rounds: int = 15, frames: int = 250, random_frames: int = 2000,
            seed: int = 0) -> dict[str, Any]:
    """Bits and speed of the installed vision against ``other``'s (see the module)."""
    here = Path(swarmevo.arena.__file__).resolve().parent / "vision.py"
    with tempfile.TemporaryDirectory(prefix="swarmevo-vision-ab-") as folder:
        mods = [load_vision(other, "swarmevo_vision_other", Path(folder)),
                load_vision(here, "swarmevo_vision_here", Path(folder))]
        return _compare(mods, rounds, frames, random_frames, seed)


def _compare(mods: list[ModuleType], rounds: int, frames: int, random_frames: int,
             seed: int) -> dict[str, Any]:
    loops = [_loop(m.vision_bins) for m in mods]
    rec = record_scenes(frames=frames, seed=seed)
    c = rec.config
    geo = (c.width, c.height, c.stripe_length, rec.wall_col, rec.boxes, rec.box_col, c.vision_fov)
    n_discs, n_boxes = rec.discs.shape[1], rec.boxes.shape[0]
    scratch = [np.zeros(int(m.vision_scratch_size(n_discs, n_boxes))) for m in mods]
    differing = calls = 0
    for poses, discs, cols in ((rec.poses, rec.discs, rec.disc_col),
                               _random_scenes(rec, random_frames, seed + 1)):
        for n_bins in (3, 9):
            res = [np.zeros(poses.shape[:2] + (3 * n_bins,)) for _ in mods]
            for k in (0, 1):
                loops[k](poses, discs, cols, rec.n_stations, *geo, n_bins, res[k], scratch[k])
            differing += int((res[0] != res[1]).any(axis=2).sum())
            calls += poses.shape[0] * poses.shape[1]
    best = [float("inf"), float("inf")]
    out = [np.zeros(rec.poses.shape[:2] + (9,)) for _ in mods]
    for _ in range(rounds):
        for k in (0, 1):
            t0 = time.perf_counter()
            loops[k](rec.poses, rec.discs, rec.disc_col, rec.n_stations, *geo, 3, out[k],
                     scratch[k])
            best[k] = min(best[k], time.perf_counter() - t0)
    per_call = rec.poses.shape[0] * rec.poses.shape[1]
    return {"calls_compared": calls, "calls_differing": differing,
            "other_vision_us": best[0] / per_call * 1e6, "this_vision_us": best[1] / per_call * 1e6,
            "ratio_this_over_other": best[1] / best[0], "rounds": rounds}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.vision_ab",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("other", help="another checkout (its root or src folder) or its vision.py")
    parser.add_argument("--rounds", type=int, default=15, help="alternating timing rounds")
    args = parser.parse_args(argv)
    try:
        result = compare(args.other, rounds=max(1, args.rounds))
    except (FileNotFoundError, ImportError) as err:
        print(f"vision_ab: {err}", file=sys.stderr)
        return 2
    print(f"bits: {result['calls_differing']} of {result['calls_compared']} calls differ")
    print(f"other {result['other_vision_us']:.3f} us, this {result['this_vision_us']:.3f} us per "
          f"call, ratio {result['ratio_this_over_other']:.3f} (best of {result['rounds']} "
          "alternating rounds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
