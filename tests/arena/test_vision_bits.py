"""The vision kernel's exact bits over many seeded random scenes (docs/spec.md §4.6).

Speed work on the vision kernel (culling, the event sweep, inlining) must not
change a single bit of its output: the hash below was computed with the code
before such work (commits 0cc5f81 and d57a3d1 give it) and must stay. Scenes are varied on
purpose: observers inside or touching discs, zero-radius discs, overlapping
boxes, 1 to 16 bins, fields of view up to 172 degrees, several stripe colours.
A change that is meant to change vision's output updates the hash and says so.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit
from tools.ab import load_copy

import swarmevo.arena.vision as vision_module
from swarmevo.arena.vision import vision_bins, vision_scratch_size

EXPECTED = "6dab9861bd59f2f392a1cd2511a0c83d67c3af9336dff28d6b9ef22f2f2c52d2"


def _views_of(vision_bins, cache=True):
    @njit(cache=cache)
    def views(poses, discs, disc_col, boxes, box_col, wall_col, stripe, fov, n_bins, res,
              scratch):
        for k in range(poses.shape[0]):
            vision_bins(poses[k, 0], poses[k, 1], poses[k, 2], 0, 2.0, 2.0, stripe, wall_col,
                        boxes, box_col, discs[k], disc_col[k], fov, n_bins, res[k], scratch)
    return views


_views = _views_of(vision_bins)


def scene_outputs(seed: int = 5, trials: int = 40, n: int = 500, views=None) -> np.ndarray:
    rng = np.random.default_rng(seed)
    outs = []
    for _ in range(trials):
        nd = int(rng.integers(1, 16))
        nb = int(rng.integers(0, 4))
        poses = np.column_stack([rng.uniform(0.05, 1.95, n), rng.uniform(0.05, 1.95, n),
                                 rng.uniform(-4, 4, n)])
        discs = np.zeros((n, nd, 3))
        discs[:, :, 0] = rng.uniform(0, 2, (n, nd))
        discs[:, :, 1] = rng.uniform(0, 2, (n, nd))
        discs[:, :, 2] = rng.choice([0.03, 0.1, 0.0, 0.5], (n, nd))
        near = rng.random((n, nd)) < 0.3  # discs around the observer, some around it
        discs[:, :, 0] = np.where(near, poses[:, None, 0] + rng.normal(0, 0.1, (n, nd)),
                                  discs[:, :, 0])
        discs[:, :, 1] = np.where(near, poses[:, None, 1] + rng.normal(0, 0.1, (n, nd)),
                                  discs[:, :, 1])
        discs[:, 0, :2] = poses[:, :2]
        discs[:, 0, 2] = 0.03
        disc_col = rng.random((n, nd, 3))
        corner = rng.uniform(0, 1.7, (nb, 2))
        boxes = (np.column_stack([corner, corner + rng.uniform(0.05, 0.4, (nb, 2))])
                 if nb else np.zeros((0, 4)))
        box_col = rng.random((nb, 3))
        wall_col = rng.random((int(rng.integers(1, 4)), 3))
        n_bins = int(rng.choice([3, 9, 1, 16]))
        fov = float(rng.uniform(0.2, 3.0))
        res = np.zeros((n, 3 * n_bins))
        scratch = np.zeros(vision_scratch_size(nd, nb))
        (views or _views)(poses, discs, disc_col, boxes, box_col, wall_col,
                          float(rng.choice([0.25, 0.1, 1.0])), fov, n_bins, res, scratch)
        outs.append(res.ravel())
    return np.concatenate(outs)


def digest(values: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def test_vision_bits_are_those_of_the_reference_commit():
    values = scene_outputs()
    assert np.all(np.isfinite(values)) and values.min() >= 0.0 and values.max() <= 1.0 + 1e-12
    assert digest(values) == EXPECTED


def test_covering_candidates_as_bits_give_the_bits_of_the_scan(tmp_path: Path):
    """The sweep finds the candidates covering an interval from the bits of a word
    (at most 64 candidates) or, beyond that, by scanning every candidate's state. A
    copy of the module with the word switched off (``_MASK_BITS = 0``: the scan
    always) must give the same bits on the same scenes (up to 18 candidates; over 64,
    where the scan is what runs, test_vision holds it to the reference)."""
    src = Path(vision_module.__file__).read_text()
    assert src.count("_MASK_BITS = 64\n") == 1
    patched = tmp_path / "vision_scan.py"
    patched.write_text(src.replace("_MASK_BITS = 64\n", "_MASK_BITS = 0\n"))
    scan = load_copy(patched, "swarmevo_vision_scan_only", tmp_path)
    scan_views = _views_of(scan.vision_bins, cache=False)
    for seed in (5, 6):
        here = scene_outputs(seed=seed, trials=12, n=300)
        there = scene_outputs(seed=seed, trials=12, n=300, views=scan_views)
        assert digest(here) == digest(there)


if __name__ == "__main__":  # print the hash of the code on the path
    print(digest(scene_outputs()))
