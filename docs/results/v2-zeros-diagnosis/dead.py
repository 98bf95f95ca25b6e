"""Evaluation periods (from window 10 on) in which all 4 robots scored 0 ("dead periods"):
state of each robot at the period's end (drive.py samples), per treatment.

usage: python dead.py DIR
"""
import sys
from pathlib import Path
import numpy as np
W = 100_000
root = Path(sys.argv[1])
res = {}
for f in sorted(root.glob("*.npz")):
    tr = f.stem.rsplit("-", 1)[0]
    d = np.load(f); t = d["s_tick"]; st = d["stations"]
    a = res.setdefault(tr, dict(runs=0, periods=0, dead=0, robots=0, A_empty=0, A_full=0, touching=0,
                                A_or_touch=0, blocked=0, jam=0, stations_full=0))
    a["runs"] += 1
    for k in np.nonzero(d["p_tick"] >= 10 * W)[0]:
        a["periods"] += 1
        if d["p_score"][k].sum() != 0:
            continue
        a["dead"] += 1
        i = np.searchsorted(t, d["p_tick"][k] + 2500)
        p = d["s_pose"][i, :, :2]; p0 = d["s_pose"][i - 1, :, :2]
        ds = np.linalg.norm(p[:, None] - st[None], axis=-1); near = ds.argmin(1)
        sup = d["s_supply"][i]
        rr = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(4)
        touch = rr.min(1) < 0.065
        inr = ds.min(1) <= 0.11
        still = np.linalg.norm(p - p0, axis=1) < 0.005
        push = d["s_motors"][i].mean(1) > 0.2
        a["robots"] += 4
        a["A_empty"] += int((inr & (sup[near] == 0)).sum())
        a["A_full"] += int((inr & (sup[near] > 0)).sum())
        a["touching"] += int(touch.sum())
        a["A_or_touch"] += int((inr | touch).sum())
        a["blocked"] += int((still & push).sum())
        a["jam"] += int(((inr | touch).sum() == 4) and (still & push).sum() >= 3)
        a["stations_full"] += int((sup == 20).all())
for tr, a in res.items():
    R = max(a["robots"], 1); D = max(a["dead"], 1)
    print(f"{tr}: {a['runs']} runs, {a['dead']}/{a['periods']} dead periods (w>=10); robots at end of dead periods:"
          f" in range of empty station {a['A_empty'] / R:.0%}, in range of supplied {a['A_full'] / R:.0%},"
          f" touching another robot {a['touching'] / R:.0%}, in range or touching {a['A_or_touch'] / R:.0%},"
          f" blocked (still <5mm/250 ticks while commanding forward >0.2) {a['blocked'] / R:.0%};"
          f" periods that are a jam (all 4 in range or touching, >=3 blocked) {a['jam'] / D:.0%};"
          f" periods with every station full {a['stations_full'] / D:.0%}")
