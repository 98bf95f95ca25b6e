"""Two checkouts side by side on one large arena, alternating rounds (docs/speed.md).

``python -m tools.swarm_ab OLD NEW --robots 4 16 64 --rounds 3``:
each round times, for every N, one arena of N robots at the paper's density
(docs/spec.md §4.9) on one thread in a fresh process of each checkout in turn
(its ``src`` on PYTHONPATH), and prints one JSON line per measurement and,
at the end, a table of the medians with the machine's quietness. The arena is
built in the child from the same settings in both (for a checkout without
``scale_to_robots`` or with lower caps, by ``ArenaConfig.model_construct``), so
both run the same arena of the same seed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from swarmevo.benchmarks.machine import Quietness

# Run in the child: only what every version has (ArenaConfig, Box, ArenaBatch, Genome).
_CHILD = r"""
import json, math, sys, time
import numba, numpy as np
from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig, Box
from swarmevo.genome import Genome
n = int(sys.argv[1]); ticks = int(sys.argv[2]); repeats = int(sys.argv[3])
s = math.sqrt(n / 4); side = 2.0 * s; m = max(1, round(s)); tile = side / m
boxes = []
for ty in range(m):
    for tx in range(m):
        for b in ArenaConfig().boxes:
            cx = (b.x + 0.5 * b.width) / 2.0 * tile + tx * tile
            cy = (b.y + 0.5 * b.height) / 2.0 * tile + ty * tile
            boxes.append(Box(x=cx - 0.5 * b.width, y=cy - 0.5 * b.height, width=b.width,
                             height=b.height, color=b.color))
fields = dict(width=side, height=side, n_robots=n, n_stations=round(2.5 * n), boxes=tuple(boxes))
config = ArenaConfig.model_construct(**{**ArenaConfig().__dict__, **fields})
b = ArenaBatch(config, [0])
rng = np.random.default_rng(0)
b.set_genomes([[Genome.random(rng, "H", hidden=5) for _ in range(n)]])
numba.set_num_threads(1)
b.run(1)
best = float("inf")
for _ in range(repeats):
    t0 = time.process_time(); b.run(ticks); best = min(best, time.process_time() - t0)
print(json.dumps({"robots": n, "us_per_robot_tick": best / (ticks * n) * 1e6}))
"""


def _measure(checkout: Path, n: int, ticks: int, repeats: int) -> float:
    env = dict(os.environ, PYTHONPATH=str(Path(checkout) / "src"), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", _CHILD, str(n), str(ticks), str(repeats)],
                         env=env, capture_output=True, text=True, check=True, timeout=3600)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["us_per_robot_tick"])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64, 256, 1024])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robot-ticks", type=int, default=100_000,
                    help="robot-ticks per timing (new code; the old one gets fewer at large N)")
    ap.add_argument("--old-max-us", type=float, default=4e6,
                    help="skip the old code at an N where one timing would take longer (us)")
    a = ap.parse_args(argv)
    times: dict[tuple[str, int], list[float]] = {}
    with Quietness() as quiet:
        for rnd in range(a.rounds):
            for n in a.robots:
                ticks = max(10, a.robot_ticks // n)
                for name, path in (("old", a.old), ("new", a.new)):
                    t = ticks
                    if name == "old":
                        # the old cost grew about as N^1.75 from 0.47 us at N = 4
                        prev = times.get(("old", n))
                        est = prev[0] if prev else 0.47 * (n / 4) ** 1.75
                        if est * ticks * n > a.old_max_us:
                            t = max(2, int(a.old_max_us / (est * n)))
                    us = _measure(path, n, t, a.repeats)
                    times.setdefault((name, n), []).append(us)
                    print(json.dumps({"round": rnd, "code": name, "robots": n, "ticks": t,
                                      "us_per_robot_tick": us}), flush=True)
    q = quiet.result()
    print(f"machine_others_busy_fraction {q.get('machine_others_busy_fraction', float('nan')):.2f}")
    print("| robots | old (us/robot-tick) | new (us/robot-tick) | old / new | new / new at N=4 |")
    print("|---|---|---|---|---|")
    base = statistics.median(times[("new", a.robots[0])])
    for n in a.robots:
        o = statistics.median(times[("old", n)])
        w = statistics.median(times[("new", n)])
        print(f"| {n} | {o:.3g} | {w:.3g} | {o / w:.3g} | {w / base:.3g} |")


if __name__ == "__main__":
    main()
