"""Per-period view of a window: scores, stations in range, robot-robot distances (from drive.py samples).

usage: python episode.py NPZ WINDOW
"""
import sys
import numpy as np
d = np.load(sys.argv[1]); w = int(sys.argv[2]); W = 100_000
t = d["s_tick"]; st = d["stations"]
pt = d["p_tick"]; ps = d["p_score"]
for k in np.nonzero((pt >= w * W) & (pt < (w + 1) * W))[0]:
    i = np.searchsorted(t, pt[k] + 2500)  # sample at the period's end
    p = d["s_pose"][i, :, :2]
    ds = np.linalg.norm(p[:, None] - st[None], axis=-1)
    near = ds.argmin(1); inr = ds.min(1) <= 0.11
    rr = np.linalg.norm(p[:, None] - p[None], axis=-1); rr = rr[np.triu_indices(4, 1)]
    sup = d["s_supply"][i]
    print(f"t {pt[k]}: scores {ps[k].tolist()} inrange {[int(near[r]) if inr[r] else -1 for r in range(4)]} "
          f"supply@near {[int(sup[near[r]]) for r in range(4)]} robot pairs <0.07m {(rr < 0.07).sum()} "
          f"accepted {(d['p_replaced'][k] >= 0).sum()}")
