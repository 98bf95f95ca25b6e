"""Classify the robots of every zero window recorded by drive.py.

usage: python analyse.py DIR [--all]
"""
import sys
from pathlib import Path

import numpy as np

W = 100_000
STATION_R, ROBOT_R, EXTRA = 0.05, 0.03, 0.03
CR = STATION_R + ROBOT_R + EXTRA
BOXES = [(0.4, 0.4), (1.3, 0.5), (0.8, 1.3)]  # lower-left? checked below via layout
MODES = {0: "red_shining", 1: "red_blinking", 2: "blue_blinking"}


def robot_states(d, w):
    t = d["s_tick"]
    sel = (t > w * W) & (t <= (w + 1) * W)
    pose, st, sup = d["s_pose"][sel], d["stations"], d["s_supply"][sel]
    mot, inp, occ = d["s_motors"][sel], d["s_inputs"][sel], d["s_occupant"][sel]
    n, R = pose.shape[:2]
    dist = np.linalg.norm(pose[:, :, None, :2] - st[None, None, :, :], axis=-1)  # n,R,S
    near = dist.argmin(-1)
    dmin = dist.min(-1)
    inrange = dmin <= CR
    sup_near = np.take_along_axis(sup[:, None, :].repeat(R, 1), near[..., None], -1)[..., 0]
    disp = np.r_[np.zeros((1, R)), np.linalg.norm(np.diff(pose[:, :, :2], axis=0), axis=-1)]
    spread = pose[:, :, :2].std(0).sum(-1)  # per robot over the window
    prox = inp[:, :, 9:12].max(-1)
    out = []
    for r in range(R):
        out.append(dict(
            in_range=inrange[:, r].mean(), in_range_empty=(inrange[:, r] & (sup_near[:, r] == 0)).mean(),
            in_range_supplied=(inrange[:, r] & (sup_near[:, r] > 0)).mean(),
            occupant=(occ == r).any(-1).mean(),
            still=(disp[1:, r] < 0.01).mean(), prox=(prox[:, r] > 0).mean(),
            spread=spread[r], dmin_med=np.median(dmin[:, r]),
            motors=np.abs(mot[:, r]).mean(0), motor_mean=mot[:, r].mean(0),
            blue_in=inp[:, r, [2, 5, 8]].max(-1).mean(), red_in=inp[:, r, [0, 3, 6]].max(-1).mean(),
            inputs_mean=inp[:, r].mean(0)))
    return out, sup, occ


def classify(s):
    if s["in_range_empty"] > 0.9:
        return "a:parked-at-empty"
    if s["in_range"] > 0.5:
        return "in-range-mixed"
    if s["still"] > 0.9 and s["prox"] > 0.9:
        return "c:stuck-at-obstacle"
    if s["still"] > 0.9:
        return "still-in-open"
    if s["spread"] < 0.05:
        return "local-circling"
    return "moving"


def main():
    root = Path(sys.argv[1])
    show_all = "--all" in sys.argv
    tally = {}
    for f in sorted(root.glob("*.npz")):
        d = np.load(f)
        perf = d["windows"]
        zw = [w for w in range(len(perf)) if perf[w] == 0]
        if not zw:
            continue
        print(f"== {f.stem}: windows {perf.tolist()}")
        for w in zw:
            out, sup, occ = robot_states(d, w)
            pt = d["p_tick"]
            psel = (pt >= w * W) & (pt < (w + 1) * W)
            fit, rep, score = d["p_fit"][psel], d["p_replaced"][psel], d["p_score"][psel]
            mode = d["s_mode"][(d["s_tick"] > w * W) & (d["s_tick"] <= (w + 1) * W)]
            print(f" window {w}: station supply min/mean/max over window {sup.min()}/{sup.mean():.1f}/{sup.max()}"
                  f", stations supply 0 at end: {(sup[-1] == 0).sum()}, modes at end {np.bincount(mode[-1], minlength=3)}")
            for r, s in enumerate(out):
                c = classify(s)
                tally[c] = tally.get(c, 0) + 1
                f0 = fit[0, r]
                print(f"  r{r} {c:22s} inR {s['in_range']:.2f} inR_empty {s['in_range_empty']:.2f} "
                      f"occ {s['occupant']:.2f} still {s['still']:.2f} prox {s['prox']:.2f} "
                      f"spread {s['spread']:.3f} dmin {s['dmin_med']:.3f} |m| {s['motors'].round(2)} "
                      f"m {s['motor_mean'].round(2)} blue_in {s['blue_in']:.2f} red_in {s['red_in']:.2f} "
                      f"| fit min/max {fit[:, r].min():.2f}/{fit[:, r].max():.2f} "
                      f"accepted {(rep[:, r] >= 0).sum()}/{len(rep)} scores>0 {(score[:, r] > 0).sum()}")
                if show_all:
                    print("     inputs mean", s["inputs_mean"].round(2))
    print("tally", tally)


if __name__ == "__main__":
    main()
