"""Run single structural runs through swarmevo's BatchRunner, recording diagnostics.

usage: python drive.py OUTDIR TREATMENT:REPLICATE [...]

The loop is BatchRunner.run() (same calls, same order, so the same bits), except
that the arena is advanced in chunks of SAMPLE ticks (chunking does not change the
bits: the kernel is tick-by-tick, windows/evals already chunk it) and after each
chunk a sample of the state is taken. Per evaluation period the islands' fitness,
the scores and whether the offspring was accepted are recorded.
"""
import sys
import time
from pathlib import Path

import numpy as np

from swarmevo.experiment.plan import BatchSpec, RunSpec
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.worker import BatchRunner

SAMPLE = 250
EXP = "/tmp/zerodiag/exp.toml"


def drive(outdir: Path, treatment: str, rep: int) -> None:
    exp = load_experiment(EXP)
    spec = RunSpec("main", treatment, rep)
    batch = BatchSpec(f"diag-{treatment}-{rep}", (spec,))
    res = ResultsDir(outdir / "scratch" / f"{treatment}-{rep}")
    br = BatchRunner(exp, batch, res)
    arena = br.arena
    E, W, T = exp.ea.evaluation_ticks, exp.window_ticks, exp.ticks
    S = {k: [] for k in ("tick", "pose", "motors", "inputs", "supply", "occupant", "mode",
                         "charge", "recharge", "dispensed")}
    P = {k: [] for k in ("tick", "score", "fit", "replaced", "nmig", "hidden", "glen")}
    t_start = time.time()
    while arena.tick < T:
        t0 = arena.tick
        t_end = min((t0 // E + 1) * E, T)
        full = t_end - t0 == E
        active = [[isl.next_offspring() for isl in run] for run in br.islands] if full else None
        if active is not None:
            arena.set_genomes(active, exp.ea.output_bias)
        encounters = []
        while arena.tick < t_end:
            stop = min(t_end, (arena.tick // W + 1) * W, (arena.tick // SAMPLE + 1) * SAMPLE)
            encounters.append(arena.run(stop - arena.tick))
            if arena.tick % SAMPLE == 0:
                S["tick"].append(arena.tick)
                S["pose"].append(arena.array("pose")[0].astype(np.float32))
                S["motors"].append(arena._motors[0].astype(np.float32).copy())
                S["inputs"].append(arena._inputs[0].astype(np.float32).copy())
                for k in ("supply", "occupant", "mode", "charge", "recharge"):
                    S[k].append(arena.array(k)[0].astype(np.int16))
                S["dispensed"].append(int(arena.dispensed[0]))
            if arena.tick % W == 0 or arena.tick == T:
                br._close_window()
        if active is not None:
            scores = arena.scores[0].copy()
            br._finish_evaluation(t0, active, encounters)
            P["tick"].append(t0)
            P["score"].append(scores)
            P["fit"].append(np.array([isl.fitness for isl in br.islands[0]], np.float32))
            P["replaced"].append(np.array([-1 if isl.last_offspring.replaced is None
                                           else isl.last_offspring.replaced
                                           for isl in br.islands[0]], np.int8))
            P["nmig"].append(np.array([isl.migrations for isl in br.islands[0]]))
            P["hidden"].append(np.array([g.n_nodes for g in active[0]]))
            P["glen"].append(np.array([len(g) for g in active[0]]))
        arena.reset_scores()
    perf = np.array(br.rows[0].windows["performance"])
    np.savez_compressed(outdir / f"{treatment}-{rep}.npz", windows=perf,
                        stations=arena.array("stations")[0], phase=arena.array("phase")[0],
                        **{"s_" + k: np.array(v) for k, v in S.items()},
                        **{"p_" + k: np.array(v) for k, v in P.items()})
    print(f"{treatment} {rep}: {time.time() - t_start:.0f}s windows {perf.tolist()}", flush=True)


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for arg in sys.argv[2:]:
        t, r = arg.rsplit(":", 1)
        if (out / f"{t}-{r}.npz").exists():
            continue
        drive(out, t, int(r))
