"""``--dry-run``: how big an experiment is and how long it will take here.

Counts runs, ticks, arena-ticks and robot-ticks of every stage, then measures
the real thing briefly: one batch of the experiment's own runs (its arena,
treatments and schedules; in place of prepared populations, an evolved one
for H and random ones for P) runs a few evaluation periods through the same
:class:`~swarmevo.experiment.worker.BatchRunner` as a real run, evolution and
result rows included, after a warm-up that pays for compilation. Expected
time = robot-ticks / measured robot-ticks per second.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from swarmevo.experiment.config import Experiment
from swarmevo.experiment.plan import default_batch_size, make_batches, plan_runs
from swarmevo.experiment.progress import fmt_duration, fmt_rate
from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.worker import BatchRunner


def _stages(exp: Experiment) -> list[tuple[str, Experiment]]:
    out = [("preparation", exp.preparation)] if exp.preparation is not None else []
    return out + [("main", exp)]


def _stand_in(exp: Experiment, network: str) -> str:
    """The starting population a measurement uses for a prepared one (which may not
    exist yet). Evolved H networks are sparse and take about twice the time of
    random ones (docs/design.md "Packed networks"), so for H, in the paper's
    setting (4 robots, mu 10), the evolved population the benchmark uses
    (:func:`swarmevo.benchmarks.breakdown.evolved_genomes`); random otherwise."""
    if network == "H" and exp.ea.mu == 10 and exp.arena_config.n_robots == 4:
        from importlib import resources

        path = resources.files("swarmevo.benchmarks").joinpath("data/evolved-H.json")
        if isinstance(path, Path) and path.is_file():
            return str(path)
    return "random"


def _measurable(exp: Experiment, ticks: int) -> Experiment:
    treatments = tuple(t.model_copy(update={"population": _stand_in(exp, t.network)})
                       if t.population.startswith("prepared:") else
                       t.model_copy(update={"population": "random"})
                       if t.population != "random" else t for t in exp.treatments)
    return exp.model_copy(update={"ticks": ticks, "window_ticks": exp.ea.evaluation_ticks,
                                  "treatments": treatments, "preparation": None,
                                  "select_prepared": False})


def measure(exp: Experiment, workers: int, periods: int = 3, repeats: int = 2) -> dict:
    """Robot-ticks per second of ``exp`` run the way ``run_experiment`` would run it.

    One batch of the planned size is measured in this process with the threads
    one worker would get (cores / worker processes); with several worker
    processes the total is that rate times their number (they share nothing
    but the cores). Building the batch, compiling and writing results are
    left out: at full length they are a negligible part of a run.
    """
    import numba

    E = exp.ea.evaluation_ticks
    runs = plan_runs(exp, "main")
    size = min(len(runs), default_batch_size(len(runs), workers))
    procs = max(1, min(workers, -(-len(runs) // size)))
    threads = max(1, min(numba.config.NUMBA_NUM_THREADS, (os.cpu_count() or 1) // procs))
    before = numba.get_num_threads()
    stamps: list[float] = []
    with tempfile.TemporaryDirectory(prefix="swarmevo-dry-run-") as tmp:
        numba.set_num_threads(threads)
        try:
            warm = _measurable(exp, E)
            BatchRunner(warm, make_batches(runs[:1], 1, "warmup")[0],
                        ResultsDir(Path(tmp) / "warm")).run(checkpoint_seconds=float("inf"))
            probe = _measurable(exp, periods * E)
            batch = make_batches(runs[:size], size, "probe")[0]
            durations = []
            for k in range(repeats):  # the fastest: a shared machine only ever slows it
                stamps.clear()
                BatchRunner(probe, batch, ResultsDir(Path(tmp) / f"probe{k}")).run(
                    progress=lambda _b, _t: stamps.append(time.perf_counter()),
                    checkpoint_seconds=float("inf"))
                durations.append(stamps[-1] - stamps[0])  # first offspring to last report
        finally:
            numba.set_num_threads(before)
    seconds = min(durations)
    per_process = size * periods * E * exp.arena_config.n_robots / seconds
    return {"batch_arenas": size, "ticks": periods * E, "seconds": seconds,
            "threads": threads, "processes": procs,
            "robot_ticks_per_s_per_process": per_process,
            "robot_ticks_per_s": per_process * procs}


def estimate(config: Experiment, workers: int | None = None, measure_speed: bool = True) -> dict:
    """Sizes of every stage, and (``measure_speed``) the expected time on this machine."""
    workers = int(workers) if workers else (os.cpu_count() or 1)
    n_robots = config.arena_config.n_robots
    stages = []
    for name, exp in _stages(config):
        runs = len(exp.treatments) * exp.replicates
        stages.append({"stage": name, "experiment": exp.name, "runs": runs,
                       "ticks_per_run": exp.ticks, "arena_ticks": runs * exp.ticks,
                       "robot_ticks": runs * exp.ticks * n_robots,
                       "evaluations": runs * n_robots * (exp.ticks // exp.ea.evaluation_ticks)})
    out = {"name": config.name, "scale": config.scale, "workers": workers,
           "cores": os.cpu_count(), "stages": stages,
           "runs": sum(s["runs"] for s in stages),
           "arena_ticks": sum(s["arena_ticks"] for s in stages),
           "robot_ticks": sum(s["robot_ticks"] for s in stages)}
    if measure_speed:
        m = measure(config, workers)
        out["measurement"] = m
        for s in stages:
            s["expected_seconds"] = s["robot_ticks"] / m["robot_ticks_per_s"]
        out["expected_seconds"] = out["robot_ticks"] / m["robot_ticks_per_s"]
    return out


def format_estimate(est: dict) -> str:
    lines = [f"experiment {est['name']} (scale {est['scale']:g}), {est['workers']} workers "
             f"on {est['cores']} cores"]
    lines.append(f"  {'stage':<12}{'runs':>6}{'ticks/run':>13}{'arena-ticks':>16}"
                 f"{'robot-ticks':>17}{'expected':>12}")
    rows = est["stages"] + [{"stage": "total", "runs": est["runs"], "ticks_per_run": None,
                             "arena_ticks": est["arena_ticks"], "robot_ticks": est["robot_ticks"],
                             "expected_seconds": est.get("expected_seconds")}]
    for s in rows:
        per = f"{s['ticks_per_run']:,}" if s["ticks_per_run"] is not None else ""
        exp = s.get("expected_seconds")
        lines.append(f"  {s['stage']:<12}{s['runs']:>6}{per:>13}{s['arena_ticks']:>16,}"
                     f"{s['robot_ticks']:>17,}{fmt_duration(exp) if exp is not None else '-':>12}")
    m = est.get("measurement")
    if m:
        lines.append(
            f"measured {fmt_rate(m['robot_ticks_per_s_per_process'])} robot-ticks/s in one "
            f"process ({m['threads']} thread(s)): a batch of {m['batch_arenas']} arenas for "
            f"{m['ticks']:,} ticks in {m['seconds']:.1f} s, evolution included; x "
            f"{m['processes']} worker process(es) = {fmt_rate(m['robot_ticks_per_s'])} "
            "robot-ticks/s")
    return "\n".join(lines)


def dry_run(config: Experiment, workers: int | None = None, measure_speed: bool = True,
            as_dict: bool = False) -> str | dict:
    """What ``swarmevo run --dry-run`` prints: the estimate as text (or the dict)."""
    est = estimate(config, workers, measure_speed)
    return est if as_dict else format_estimate(est)
