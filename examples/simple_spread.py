"""Online evolution on a task nobody tuned it for: MPE2's simple_spread (continuous actions).

    .venv/bin/pip install "swarmevo[tasks]"        # mpe2
    .venv/bin/python examples/simple_spread.py     # ~3-5 minutes on one core

Three agents must cover three landmarks without colliding; every agent gets
the same mix of the global reward (minus the sum of landmark-to-nearest-agent
distances) and its own collision penalty at every step (mpe2 defaults:
``N=3, local_ratio=0.5, max_cycles=25``). Each agent is a robot with its own
island (swarmevo.envs.online.evolve, docs/spec.md §3) with the library's
defaults (mu = 10, H networks with 5 hidden neurons, structural mutation and
recombination on); an evaluation period is 50 steps (two 25-step episodes: the
env is reset after each and the life goes on). Observations are unbounded, so
they reach the network through the logistic squash (the default for infinite
bounds); the five motor outputs in [-1, 1] are scaled to the action box
[0, 1]. Nothing else is set for the task.

The baseline is random controllers at the same budget: every evaluation every
agent runs a fresh random network drawn as evolution's initial ones are
(swarmevo.envs.online.random_controllers). The script writes the learning curve to
``--figure`` (default: ``online-simple-spread.png`` in the system's temporary
folder, never into the repository; the README's figure is made with
``--figure docs/online-simple-spread.png``) and prints a Markdown table (the README's).
A reference line shows agents that never move (all actions 0.5): on this task
standing still is a strong policy that random networks, and within this budget
evolution too, do not reach.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from swarmevo.algorithms.island import IslandParams
from swarmevo.envs.online import evolve, random_controllers


def make_env():
    try:
        from mpe2 import simple_spread_v4 as spread
    except ImportError:  # mpe2 < 1.2 names the same task simple_spread_v3
        from mpe2 import simple_spread_v3 as spread
    return spread.parallel_env(continuous_actions=True)


def per_evaluation(ev) -> np.ndarray:
    """Mean score over the agents of every evaluation period, in order."""
    return ev.groupby("tick").score.mean().to_numpy()


def standstill(evaluations: int, steps: int, seed: int) -> np.ndarray:
    """Mean score per agent of a controller that never moves (every action 0.5, as a
    network whose outputs are all 0 commands), over the same number of steps."""
    env = make_env()
    rng = np.random.default_rng(seed)
    agents = env.possible_agents
    still = {a: np.full(env.action_space(a).shape, 0.5, env.action_space(a).dtype)
             for a in agents}
    env.reset(seed=int(rng.integers(2**31 - 1)))
    out = np.zeros(evaluations)
    for e in range(evaluations):
        for _ in range(steps):
            _, rewards, terms, truncs, _ = env.step(dict(still))
            out[e] += np.mean([rewards[a] for a in agents])
            if any(terms.values()) or any(truncs.values()):
                env.reset(seed=int(rng.integers(2**31 - 1)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--evaluations", type=int, default=400)
    ap.add_argument("--evaluation-steps", type=int, default=50)
    ap.add_argument("--block", type=int, default=50, help="evaluations per table row")
    ap.add_argument("--smooth", type=int, default=25, help="running mean of the figure")
    ap.add_argument("--figure", type=Path,
                    default=Path(tempfile.gettempdir()) / "online-simple-spread.png")
    ap.add_argument("--json", type=Path, default=None, help="also write the curves here")
    args = ap.parse_args()

    curves: dict[str, list[np.ndarray]] = {"evolution": [], "random": []}
    speed = []
    for seed in range(args.seeds):
        for name, fn in (("evolution", evolve), ("random", random_controllers)):
            t = time.perf_counter()
            result = fn(make_env, evaluation_steps=args.evaluation_steps,
                        evaluations=args.evaluations, params=IslandParams(), seed=seed)
            curves[name].append(per_evaluation(result.evaluations))
            speed.append(result.robot_steps_per_second)
            print(f"seed {seed} {name:9s}: mean score {curves[name][-1].mean():8.2f}, "
                  f"last {args.block}: {curves[name][-1][-args.block:].mean():8.2f} "
                  f"({time.perf_counter() - t:.0f} s, "
                  f"{result.robot_steps_per_second:,.0f} robot-steps/s)", flush=True)

    evo, rnd = np.array(curves["evolution"]), np.array(curves["random"])
    still = np.concatenate([standstill(args.evaluations, args.evaluation_steps, 1000 + s)
                            for s in range(args.seeds)])
    from scipy import stats

    b = args.block
    print(f"\n{args.seeds} seeds, {args.evaluations} evaluations of {args.evaluation_steps} "
          f"steps, mean score per agent and evaluation (sd over seeds)\n")
    print("| evaluations | evolution | random controllers |")
    print("| --- | --- | --- |")
    def sd(v: np.ndarray) -> float:
        return float(v.std(ddof=1)) if len(v) > 1 else 0.0

    for k in range(0, args.evaluations, b):
        e, r = evo[:, k:k + b].mean(axis=1), rnd[:, k:k + b].mean(axis=1)
        print(f"| {k + 1}-{min(k + b, args.evaluations)} | {e.mean():.1f} ({sd(e):.1f}) "
              f"| {r.mean():.1f} ({sd(r):.1f}) |")
    last_e, last_r = evo[:, -b:].ravel(), rnd[:, -b:].ravel()
    test = stats.ranksums(last_e, last_r)
    print(f"\nlast {b} evaluations, all seeds: evolution {last_e.mean():.2f}, random "
          f"{last_r.mean():.2f}; rank-sum z = {test.statistic:.2f}, p = {test.pvalue:.2g}")
    print(f"reference, agents that never move: {still.mean():.2f} per evaluation")
    print(f"speed: {np.mean(speed):,.0f} robot-steps/s (env included)")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(1, args.evaluations + 1)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for data, label, colour in ((evo, "online evolution (swarmevo.envs.online.evolve)", "C0"),
                                (rnd, "random controllers, same budget", "C7")):
        w = args.smooth
        smooth = np.array([np.convolve(c, np.ones(w) / w, mode="valid") for c in data])
        xs = x[w - 1:]
        ax.plot(xs, smooth.mean(axis=0), color=colour, label=label)
        if len(smooth) > 1:
            ax.fill_between(xs, smooth.min(axis=0), smooth.max(axis=0), color=colour,
                            alpha=0.2, lw=0)
    ax.axhline(still.mean(), color="C3", lw=1, ls="--",
               label="reference: agents that never move")
    ax.set_xlabel(f"evaluation ({args.evaluation_steps} steps each; the first 10 evaluate "
                  "the initial members)")
    ax.set_ylabel(f"score per agent and evaluation\n(running mean of {args.smooth})")
    ax.set_title(f"mpe2 simple_spread, 3 agents, continuous actions ({args.seeds} seeds: "
                 "mean, range)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure)
    print(f"wrote {args.figure}")
    if args.json is not None:
        args.json.write_text(json.dumps({"evolution": evo.tolist(), "random": rnd.tolist(),
                                         "standstill": float(still.mean())}))


if __name__ == "__main__":
    main()
