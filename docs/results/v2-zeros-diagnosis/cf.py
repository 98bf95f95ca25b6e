"""Counterfactuals from the start of a zero window.

usage: python cf.py TREATMENT REPLICATE WINDOW [N_WINDOWS]

Runs the run exactly as BatchRunner.run() does up to tick WINDOW*100000, then for
each variant deep-copies the whole runner (arena state, islands with their
generators) and continues N_WINDOWS windows (default 1) with one setting changed
from that tick on. Prints the points of each continued window and the number of
accepted offspring. 'base' must reproduce the zero.
"""
import copy
import dataclasses
import sys

import numpy as np

from swarmevo.experiment.plan import BatchSpec, RunSpec
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.worker import BatchRunner

EXP = "/tmp/zerodiag/exp.toml"


def period(br, bias=None, on_tick=None):
    exp, arena = br.exp, br.arena
    E, W = exp.ea.evaluation_ticks, exp.window_ticks
    t0 = arena.tick
    t_end = t0 + E
    active = [[isl.next_offspring() for isl in run] for run in br.islands]
    arena.set_genomes(active, exp.ea.output_bias if bias is None else bias)
    encounters = []
    while arena.tick < t_end:
        stop = min(t_end, (arena.tick // W + 1) * W)
        encounters.append(arena.run(stop - arena.tick))
        if arena.tick % W == 0:
            br._close_window()
    scores = arena.scores[0].copy()
    br._finish_evaluation(t0, active, encounters)
    acc = sum(isl.last_offspring.replaced is not None for isl in br.islands[0])
    arena.reset_scores()
    return scores, acc


def variant(br, name):
    bias = None
    a = br.arena
    if name == "recharge_nobody_charging":
        a._params = a._params._replace(recharge_rule=1)
    elif name == "survivor_ties_replace":
        for isl in br.islands[0]:
            isl._params = dataclasses.replace(isl._params, survivor_ties="replace")
    elif name == "output_bias_0":
        bias = 0.0
    elif name == "actuator_noise_0.1":
        a._params = a._params._replace(act_noise=0.1)
    elif name == "single_station_false":
        a._params = a._params._replace(single_station=False)
    elif name == "charge_range_extra_0.01":
        a._params = a._params._replace(charge_range=0.05 + 0.03 + 0.01)
    elif name == "eject_from_empty":  # diagnostic only, not a setting: move parked robots out
        pose, st, sup = a._st["pose"][0], a._st["stations"][0], a._st["supply"][0]
        for r in range(pose.shape[0]):
            d = np.linalg.norm(st - pose[r, :2], axis=1)
            s = d.argmin()
            if d[s] <= 0.11 and sup[s] == 0:
                v = (pose[r, :2] - st[s]) / max(d[s], 1e-9)
                pose[r, :2] = st[s] + v * 0.13
    return bias


def main():
    tr, rep, win = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    nw = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    names = sys.argv[5].split(",") if len(sys.argv) > 5 else [
        "base", "recharge_nobody_charging", "survivor_ties_replace", "output_bias_0",
        "actuator_noise_0.1", "single_station_false", "charge_range_extra_0.01",
        "eject_from_empty"]
    exp = load_experiment(EXP)
    spec = RunSpec("main", tr, rep)
    br = BatchRunner(exp, BatchSpec(f"cf-{tr}-{rep}", (spec,)), ResultsDir(f"/tmp/zerodiag/cfscratch/{tr}-{rep}"))
    E = exp.ea.evaluation_ticks
    while br.arena.tick < win * exp.window_ticks:
        period(br)
    print(f"{tr} {rep}: at tick {br.arena.tick}, window {win - 1} = {br.rows[0].windows['performance'][-1]}")
    for name in names:
        b = copy.deepcopy(br)
        bias = variant(b, name)
        per_w, accs = [], []
        for k in range(nw * exp.window_ticks // E):
            _, acc = period(b, bias)
            accs.append(acc)
        per_w = b.rows[0].windows["performance"][win:win + nw]
        print(f"  {name:26s} windows {win}..: {per_w}  accepted offspring {sum(accs)}", flush=True)


if __name__ == "__main__":
    main()
