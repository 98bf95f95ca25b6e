"""Tick-by-tick look at the first evaluation period of a zero window.

usage: python ticks.py TREATMENT REPLICATE WINDOW
Runs exactly as BatchRunner to tick WINDOW*100000 (cf.period), then steps the
arena one tick at a time for one evaluation period (2500 ticks) with the
offspring the islands choose, recording poses, motor commands, occupants,
supplies and recharge counters.
"""
import sys
import numpy as np
from cf import EXP, period
from swarmevo.experiment.plan import BatchSpec, RunSpec
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.worker import BatchRunner

tr, rep, win = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
exp = load_experiment(EXP)
br = BatchRunner(exp, BatchSpec(f"tk-{tr}-{rep}", (RunSpec("main", tr, rep),)),
                 ResultsDir(f"/tmp/zerodiag/cfscratch/tk-{tr}-{rep}"))
while br.arena.tick < win * exp.window_ticks:
    period(br)
a = br.arena
active = [[isl.next_offspring() for isl in run] for run in br.islands]
a.set_genomes(active, exp.ea.output_bias)
poses, mots, occ, sup, rch = [], [], [], [], []
for k in range(exp.ea.evaluation_ticks):
    a.run(1)
    poses.append(a.array("pose")[0]); mots.append(a._motors[0].copy())
    occ.append(a.array("occupant")[0]); sup.append(a.array("supply")[0]); rch.append(a.array("recharge")[0])
poses, mots, occ, sup, rch = map(np.array, (poses, mots, occ, sup, rch))
st = a.array("stations")[0]
print(f"{tr} {rep} window {win}, period ticks {win * exp.window_ticks}..+2500, scores {a.scores[0].tolist()}")
for r in range(poses.shape[1]):
    path = np.linalg.norm(np.diff(poses[:, r, :2], axis=0), axis=1).sum()
    span = np.ptp(poses[:, r, :2], axis=0)
    dh = np.abs(np.diff(np.unwrap(poses[:, r, 2]))).sum()
    dmin = np.linalg.norm(st[None] - poses[:, r, None, :2], axis=-1).min(-1)
    print(f" robot {r}: path {path * 1000:.2f} mm, bbox {span.round(4)} m, total turning {np.degrees(dh):.1f} deg,"
          f" motors mean {mots[:, r].mean(0).round(3)} sd {mots[:, r].std(0).round(3)},"
          f" nearest-station dist {dmin.min():.4f}..{dmin.max():.4f}, commanded path {np.abs(mots[:, r].mean(1)).sum() * 0.1 * 0.02:.2f} m")
print(" occupants at start/end:", occ[0].tolist(), occ[-1].tolist())
print(" supply start/end:", sup[0].tolist(), sup[-1].tolist())
print(" max recharge counter during period per station:", rch.max(0).tolist())
