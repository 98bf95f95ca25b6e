"""``swarmevo bench`` of two checkouts side by side, in alternating rounds.

``python -m tools.bench_ab OLD [NEW] --rounds 3``

Each round runs ``python -m swarmevo bench --json`` once with the code of
checkout OLD and once with NEW (default: this one), each in a fresh process with
that checkout's ``src`` first on the path, the order of the two swapped every
round (so neither always runs on a machine warmed by the other). At the end it
prints, for the figures both report, the median over the rounds of each code,
new over old, and the range of the rounds' ratios, as a Markdown table, with
how much of the CPU others took meanwhile. Only figures measured this way, in
one run, compare: on a shared machine they move by 10-30% from one minute to
the next.

Expected run time: 3 rounds took 4 minutes on a quiet 2-core machine with both
checkouts' kernels already cached (a first run compiles them: a minute or two
more per checkout).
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

# the figures compared (higher is better for rates, lower for microseconds)
FIGURES = ("single_arena_robot_ticks_per_s", "batch_robot_ticks_per_s",
           "batch_evolved_robot_ticks_per_s", "network_us", "vision_us", "proximity_us",
           "physics_stations_us", "step_actions_call_us", "python_overhead_us_per_robot_tick",
           "island_cycle_us_per_evaluation", "pack_us_per_evaluation")


def _bench(checkout: Path, extra: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout / "src"))
    # the console script's entry point: swarmevo.__main__:main, or swarmevo.cli:main before
    main = "__main__" if (checkout / "src/swarmevo/__main__.py").is_file() else "cli"
    code = f"import sys; sys.argv[0] = 'swarmevo'; from swarmevo.{main} import main; main()"
    out = subprocess.run([sys.executable, "-c", code, "bench", "--json", *extra],
                         env=env, capture_output=True, text=True, timeout=3600,
                         cwd=checkout)
    if out.returncode != 0:
        raise SystemExit(f"bench in {checkout} failed: {out.stderr.strip()[-500:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path, nargs="?", default=Path("."))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("bench_args", nargs="*", help="passed to swarmevo bench (after --)")
    a = ap.parse_args(argv)
    codes = {"old": a.old.resolve(), "new": a.new.resolve()}
    got: dict[str, list[dict]] = {"old": [], "new": []}
    with Quietness() as quiet:
        for rnd in range(a.rounds):
            order = ("old", "new") if rnd % 2 == 0 else ("new", "old")
            for name in order:
                r = _bench(codes[name], a.bench_args)
                got[name].append(r)
                print(json.dumps({"round": rnd, "code": name,
                                  **{k: r.get(k) for k in FIGURES if k in r}}), flush=True)
    q = quiet.result()
    print(f"machine_others_busy_fraction {q.get('machine_others_busy_fraction', float('nan')):.3f}")
    print("| figure | old (median) | new (median) | new / old | range of the rounds' ratios |")
    print("|---|---|---|---|---|")
    for k in FIGURES:
        if not all(k in r for rs in got.values() for r in rs):
            continue
        old = [float(r[k]) for r in got["old"]]
        new = [float(r[k]) for r in got["new"]]
        ratios = [n / o for n, o in zip(new, old, strict=True) if o]
        if not ratios:
            continue
        print(f"| {k} | {statistics.median(old):.4g} | {statistics.median(new):.4g} | "
              f"{statistics.median(new) / statistics.median(old):.3f} | "
              f"{min(ratios):.3f}-{max(ratios):.3f} |")


if __name__ == "__main__":
    main()
