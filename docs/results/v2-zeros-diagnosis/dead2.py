"""Dead periods (all 4 scores 0, window >= 10) split by whether some station was empty at the
period's end; robots touching another robot, blocked, and in a 'cluster' (all 4 within 0.3 m of their centroid)."""
import sys
from pathlib import Path
import numpy as np
W = 100_000
for tr in ("H", "H-Rec"):
    out = {}
    for f in [g for g in sorted(Path(sys.argv[1]).glob("*.npz")) if g.stem.rsplit("-", 1)[0] == tr]:
        d = np.load(f); t = d["s_tick"]; st = d["stations"]
        for k in np.nonzero(d["p_tick"] >= 10 * W)[0]:
            if d["p_score"][k].sum():
                continue
            i = np.searchsorted(t, d["p_tick"][k] + 2500)
            p = d["s_pose"][i, :, :2]; p0 = d["s_pose"][i - 1, :, :2]; sup = d["s_supply"][i]
            rr = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(4)
            key = "some station empty" if (sup == 0).any() else "all stations full"
            o = out.setdefault(key, [0, 0, 0, 0, 0, set()])
            o[0] += 1; o[1] += int((rr.min(1) < 0.065).sum())
            o[2] += int(((np.linalg.norm(p - p0, axis=1) < 0.005) & (d["s_motors"][i].mean(1) > 0.2)).sum())
            o[3] += int(np.linalg.norm(p - p.mean(0), axis=1).max() < 0.3)
            o[4] += int((np.linalg.norm(p - p0, axis=1) < 0.005).sum()); o[5].add(f.stem)
    for key, o in out.items():
        print(f"{tr} {key}: {o[0]} periods in {len(o[5])} runs; robots touching another {o[1] / 4 / o[0]:.0%}, "
              f"still {o[4] / 4 / o[0]:.0%}, still while driving forward {o[2] / 4 / o[0]:.0%}, all 4 clustered {o[3] / o[0]:.0%}")
