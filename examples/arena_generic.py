"""swarmevo's own arena through the generic PettingZoo path, against the compiled runner.

    .venv/bin/python examples/arena_generic.py     # ~4 minutes on one core

The same settings on both sides: the default arena (docs/spec.md §4,
4 robots, actuator noise on), stations red shining throughout, islands with
the defaults (mu = 10, H networks from random genomes, structural mutation and
recombination on), evaluation periods of 2500 ticks, migration within 0.25 m
with a grace of 2500 ticks, initial members unevaluated with score 0 (the
runner's rule, docs/spec.md §3).

- generic: ``swarmevo.envs.online.evolve`` on ``swarmevo.envs.parallel_env`` (one
  env step = one tick; ``max_ticks`` past the run's end, so the env is never
  reset), ``swarmevo.envs.online.arena_encounter`` for the migrations;
- compiled: ``swarmevo.experiment.run_experiment`` on the same experiment
  (the whole tick, networks included, in one Numba kernel, all replicates in
  one batch), ``workers=1``.

Both use their own seeds, so runs differ: the comparison is statistical. For
each run the mean score per robot and evaluation over the run's evaluations;
the two samples (one value per run) are compared with the Wilcoxon rank-sum
test. Speed is robot-ticks per second of wall time, each side timed on its
own, after a warm-up run of each (so that Numba compilation is not timed).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

EVAL = 2500
MODE = "red_shining"


def generic(seed: int, evaluations: int) -> tuple[pd.DataFrame, float]:
    from swarmevo.algorithms.island import IslandParams
    from swarmevo.arena.schedule import Change
    from swarmevo.envs import parallel_env
    from swarmevo.envs.online import arena_encounter, evolve

    def make():
        return parallel_env(max_ticks=evaluations * EVAL + 1,
                            schedule=[Change(tick=0, mode=MODE)])

    result = evolve(make, evaluation_steps=EVAL, evaluations=evaluations, params=IslandParams(),
                    seed=seed, encounter=arena_encounter, grace=EVAL, initial_score=0.0,
                    treatment="generic", replicate=seed)
    assert result.resets == 1
    return result.evaluations, result.robot_steps_per_second


def compiled(seeds: int, evaluations: int, seed: int = 1) -> tuple[pd.DataFrame, float]:
    from swarmevo.experiment.config import parse_experiment
    from swarmevo.experiment.runner import run_experiment

    exp = parse_experiment({
        "name": "arena-compare", "seed": seed, "replicates": seeds,
        "ticks": evaluations * EVAL, "window_ticks": evaluations * EVAL,
        "treatments": [{"name": "compiled", "network": "H", "structural": True,
                        "recombination": True, "population": "random",
                        "schedule": [{"kind": "change", "tick": 0, "mode": MODE}]}],
    }, "arena-compare")
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        run_experiment(exp, Path(tmp) / "out", workers=1, quiet=True)
        seconds = time.perf_counter() - t
        ev = pd.read_parquet(Path(tmp) / "out" / "evaluations.parquet")
    return ev, seeds * evaluations * EVAL * 4 / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="runs per side")
    ap.add_argument("--evaluations", type=int, default=16, help="evaluations per robot per run")
    args = ap.parse_args()
    from scipy import stats

    compiled(args.seeds, 1, seed=99)  # warm-up: the same batch size, so the same kernel
    t = time.perf_counter()
    ev_c, speed_c = compiled(args.seeds, args.evaluations)
    print(f"compiled runner: {args.seeds} runs in {time.perf_counter() - t:.1f} s, "
          f"{speed_c:,.0f} robot-ticks/s", flush=True)
    generic(99, 1)  # warm-up
    ev_g, speeds = [], []
    t = time.perf_counter()
    for s in range(args.seeds):
        ev, v = generic(s, args.evaluations)
        ev_g.append(ev)
        speeds.append(v)
    print(f"generic path: {args.seeds} runs in {time.perf_counter() - t:.1f} s, "
          f"{np.mean(speeds):,.0f} robot-ticks/s", flush=True)
    ev_g = pd.concat(ev_g, ignore_index=True)

    per_run_c = ev_c.groupby("replicate").score.mean()
    per_run_g = ev_g.groupby("replicate").score.mean()
    test = stats.ranksums(per_run_g, per_run_c)
    print(f"\nmean score per robot and evaluation over the first {args.evaluations} "
          f"evaluations ({args.seeds} runs each):")
    print("| path | mean (sd over runs) | runs | migrations per robot | robot-ticks/s |")
    print("| --- | --- | --- | --- | --- |")
    for name, per_run, ev, speed in (("generic (`online.evolve` + PettingZoo env)", per_run_g,
                                      ev_g, np.mean(speeds)),
                                     ("compiled runner", per_run_c, ev_c, speed_c)):
        last = ev[ev.tick == ev.tick.max()]
        print(f"| {name} | {per_run.mean():.2f} ({per_run.std(ddof=1):.2f}) | {len(per_run)} | "
              f"{last.migrations.mean():.1f} | {speed:,.0f} |")
    print(f"\nrank-sum test, generic vs compiled: z = {test.statistic:.2f}, "
          f"p = {test.pvalue:.2f}; compiled / generic speed = {speed_c / np.mean(speeds):.0f}x")
    for name, ev in (("generic", ev_g), ("compiled", ev_c)):
        curve = ev.groupby(ev.tick // EVAL).score.mean()
        print(f"{name:8s} by evaluation: " + " ".join(f"{v:.1f}" for v in curve))


if __name__ == "__main__":
    main()
