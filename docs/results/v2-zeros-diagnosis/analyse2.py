"""Per-sample behaviour of robots in zero windows (and, for contrast, nonzero late windows).

usage: python analyse2.py DIR
Sample = every 250 ticks (drive.py). Categories, first that applies:
  A_empty   centre within charging range (0.11 m) of a station with supply 0
  A_full    within range of a station with supply > 0 (should not happen in a 0 window)
  blocked   moved < 1 cm since the last sample, a proximity ray sees something, forward command > 0.2
  idle      both wheel commands |m| < 0.1 (standing; inputs ~ 0 give motor 0, docs/spec.md §2)
  spin      turning radius < 5 cm (one wheel, or opposite wheels)
  drive     anything else (driving around without reaching a station)
"""
import sys
from pathlib import Path
import numpy as np

W, CR, AXLE = 100_000, 0.11, 0.05
CATS = ["A_empty", "A_full", "blocked", "idle", "spin", "drive"]


def cats(d, w):
    t = d["s_tick"]
    sel = (t > w * W) & (t <= (w + 1) * W)
    idx = np.nonzero(sel)[0]
    pose, st, sup = d["s_pose"], d["stations"], d["s_supply"]
    mot, inp = d["s_motors"], d["s_inputs"]
    out = np.empty((len(idx), pose.shape[1]), object)
    for k, i in enumerate(idx):
        for r in range(pose.shape[1]):
            dist = np.linalg.norm(st - pose[i, r, :2], axis=1)
            s = dist.argmin()
            m0, m1 = mot[i, r]
            disp = np.linalg.norm(pose[i, r, :2] - pose[i - 1, r, :2])
            if dist[s] <= CR:
                c = "A_empty" if sup[i, s] == 0 else "A_full"
            elif disp < 0.01 and inp[i, r, 9:12].max() > 0 and (m0 + m1) / 2 > 0.2:
                c = "blocked"
            elif max(abs(m0), abs(m1)) < 0.1:
                c = "idle"
            elif abs(m0 - m1) > 1e-9 and abs(AXLE / 2 * (m0 + m1) / (m0 - m1)) < 0.05:
                c = "spin"
            else:
                c = "drive"
            out[k, r] = c
    return out


def main():
    root = Path(sys.argv[1])
    agg = {}
    for f in sorted(root.glob("*.npz")):
        d = np.load(f)
        tr = f.stem.rsplit("-", 1)[0]
        perf = d["windows"]
        for w in range(10, len(perf)):
            key = (tr, "zero" if perf[w] == 0 else "nonzero")
            c = cats(d, w)
            a = agg.setdefault(key, {k: 0 for k in CATS} | {"n_windows": 0, "robot_windows": {}})
            a["n_windows"] += 1
            for k in CATS:
                a[k] += int((c == k).sum())
            if perf[w] == 0:
                # dominant state of each robot over the window
                for r in range(c.shape[1]):
                    vals, cnt = np.unique(c[:, r], return_counts=True)
                    dom = vals[cnt.argmax()] if cnt.max() / cnt.sum() > 0.5 else "mixed"
                    a["robot_windows"][dom] = a["robot_windows"].get(dom, 0) + 1
    for key, a in sorted(agg.items()):
        tot = sum(a[k] for k in CATS)
        print(key, "windows", a["n_windows"], " ".join(f"{k} {a[k] / tot:.1%}" for k in CATS))
        if a["robot_windows"]:
            print("    robot-windows by dominant (>50% of samples) state:", a["robot_windows"])


if __name__ == "__main__":
    main()
