"""Streaks of consecutive dead periods (all 4 robots 0) from window 10 on: length and whether
the state in the streak's middle is a jam (all 4 robots within 0.3 m of their centroid and some station empty)."""
import sys
from pathlib import Path
import numpy as np
W = 100_000
rows = []
for f in sorted(Path(sys.argv[1]).glob("*.npz")):
    tr = f.stem.rsplit("-", 1)[0]
    d = np.load(f); t = d["s_tick"]; st = d["stations"]
    dead = (d["p_score"].sum(1) == 0) & (d["p_tick"] >= 10 * W)
    k = 0
    while k < len(dead):
        if not dead[k]:
            k += 1; continue
        j = k
        while j < len(dead) and dead[j]:
            j += 1
        m = (k + j) // 2
        i = np.searchsorted(t, d["p_tick"][m] + 2500)
        p = d["s_pose"][i, :, :2]; sup = d["s_supply"][i]
        ds = np.linalg.norm(p[:, None] - st[None], axis=-1)
        jam = np.linalg.norm(p - p.mean(0), axis=1).max() < 0.3 and (sup == 0).any()
        rows.append((tr, f.stem, j - k, jam, int((ds.min(1) <= 0.11).sum())))
        k = j
for tr in ("P", "H", "H-Rec"):
    r = [x for x in rows if x[0] == tr]
    for lo, hi in ((1, 4), (4, 20), (20, 10000)):
        s = [x for x in r if lo <= x[2] < hi]
        if s:
            print(f"{tr} streaks of {lo}-{hi - 1} periods: {len(s)}, jams {sum(x[3] for x in s)}, "
                  f"total periods {sum(x[2] for x in s)}, runs {sorted({x[1] for x in s})[:8]}")
    long = [x for x in r if x[2] >= 20]
    for x in long:
        print("   long:", x)
