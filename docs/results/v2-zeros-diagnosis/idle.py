"""For P zero windows: of the 'idle' samples (both |motor| < 0.1), how many have all 12 inputs ~ 0?"""
import sys
from pathlib import Path
import numpy as np
W = 100_000
root = Path(sys.argv[1])
tot = idle = blank = blank_all = 0
for f in sorted(root.glob("P-*.npz")):
    d = np.load(f)
    perf = d["windows"]
    for w in range(10, len(perf)):
        if perf[w] != 0:
            continue
        t = d["s_tick"]; sel = (t > w * W) & (t <= (w + 1) * W)
        m = d["s_motors"][sel]; x = d["s_inputs"][sel]
        isidle = np.abs(m).max(-1) < 0.1
        isblank = x.max(-1) < 0.02
        tot += isidle.size; idle += isidle.sum(); blank += (isidle & isblank).sum(); blank_all += isblank.sum()
print(f"samples {tot}: idle {idle / tot:.1%}; idle with all inputs < 0.02: {blank / max(idle, 1):.1%} of idle; all-blank samples {blank_all / tot:.1%}")
