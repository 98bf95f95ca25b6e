"""``--dry-run``: how big an experiment is and how long it will take here.

Counts runs, ticks, arena-ticks and robot-ticks of every stage, then measures
the real thing briefly: one batch of the experiment's own runs (its arena,
treatments and schedules; in place of prepared populations, an evolved one
for H and random ones for P) runs a few evaluation periods through the same
:class:`~swarmevo.experiment.worker.BatchRunner` as a real run, evolution and
result rows included, after a warm-up that pays for compilation, in as many processes at
once as the run would use. Expected time of a stage = the runs of its
busiest worker process x robot-ticks per run / measured robot-ticks per
second of one process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from swarmevo.experiment.config import Experiment
from swarmevo.experiment.plan import (
    default_batch_size,
    default_batch_sizes,
    make_batches,
    plan_runs,
)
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


def _probe_runs(exp: Experiment) -> tuple[int, list]:
    """The evaluation period of the first planned run and the runs of that period
    (a batch holds runs of one period, docs/spec.md §3.8)."""
    treatments = {t.name: t for t in exp.treatments}
    runs = plan_runs(exp, "main")
    E = exp.period(treatments[runs[0].treatment])
    return E, [r for r in runs if exp.period(treatments[r.treatment]) == E]


def _measurable(exp: Experiment, ticks: int, period: int | None = None) -> Experiment:
    treatments = tuple(t.model_copy(update={"population": _stand_in(exp, t.network)})
                       if t.population.startswith("prepared:") else
                       t.model_copy(update={"population": "random"})
                       if t.population != "random" else t for t in exp.treatments)
    return exp.model_copy(update={"ticks": ticks,
                                  "window_ticks": period or exp.ea.evaluation_ticks,
                                  "treatments": treatments, "preparation": None,
                                  "select_prepared": False})


def _probe(exp: Experiment, size: int, periods: int, repeats: int, threads: int,
           barrier=None) -> float:
    """Seconds of the fastest of ``repeats`` timed runs of one batch of ``size`` runs
    for ``periods`` evaluation periods, after a warm-up that pays for compilation.
    With a ``barrier`` (several processes measuring together) every timed run
    starts when all processes are ready, so they share the cores as a run's
    worker processes do."""
    import numba

    E, runs = _probe_runs(exp)
    before = numba.get_num_threads()
    stamps: list[float] = []
    with tempfile.TemporaryDirectory(prefix="swarmevo-dry-run-") as tmp:
        numba.set_num_threads(threads)
        try:
            warm = _measurable(exp, E, E)
            BatchRunner(warm, make_batches(runs[:1], 1, "warmup")[0],
                        ResultsDir(Path(tmp) / "warm")).run(checkpoint_seconds=float("inf"))
            probe = _measurable(exp, periods * E, E)
            batch = make_batches(runs[:size], size, "probe")[0]
            durations = []
            for k in range(repeats):  # the fastest: a shared machine only ever slows it
                if barrier is not None:
                    barrier.wait(timeout=_BARRIER_SECONDS)
                stamps.clear()
                BatchRunner(probe, batch, ResultsDir(Path(tmp) / f"probe{k}")).run(
                    progress=lambda _b, _t: stamps.append(time.perf_counter()),
                    checkpoint_seconds=float("inf"))
                durations.append(stamps[-1] - stamps[0])  # first offspring to last report
        finally:
            numba.set_num_threads(before)
    return min(durations)


# A probe process that has not reached the start within this time has failed.
_BARRIER_SECONDS = 600.0
_PROBE_BARRIER = None


def _init_probe(barrier) -> None:
    global _PROBE_BARRIER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the parent only
    _PROBE_BARRIER = barrier


def _probe_in_worker(exp: Experiment, size: int, periods: int, repeats: int,
                     threads: int) -> float:
    return _probe(exp, size, periods, repeats, threads, _PROBE_BARRIER)


def measure(exp: Experiment, workers: int, periods: int = 3, repeats: int = 2) -> dict:
    """Robot-ticks per second of ``exp`` run the way ``run_experiment`` would run it.

    One batch of the planned size per worker process, with the threads one
    worker gets (cores / worker processes). With several worker processes they
    are measured together, each in a spawned process of its own and timed from
    a common start, since processes that share the cores (and their caches and
    memory bandwidth) run slower together than one alone; the rate is the sum
    of theirs. Building the batch, compiling and writing results are left out:
    at full length they are a negligible part of a run. A line on stderr says
    it has begun: the first measurement after the kernels changed compiles
    them in every process first, which takes minutes.
    """
    import sys

    import numba

    runs = plan_runs(exp, "main")
    E, same = _probe_runs(exp)
    size = min(len(same), default_batch_size(len(runs), workers))
    procs = max(1, min(workers, -(-len(runs) // size)))
    threads = max(1, min(numba.config.NUMBA_NUM_THREADS, (os.cpu_count() or 1) // procs))
    print(f"measuring this machine's speed: {procs} process(es) x {size} arena(s) for "
          f"{periods * E:,} ticks (minutes if the kernels must be compiled first) ...",
          file=sys.stderr, flush=True)
    if procs == 1:
        seconds_each = [_probe(exp, size, periods, repeats, threads)]
    else:
        ctx = mp.get_context("spawn")  # as the runner's workers (see experiment/local.py)
        barrier = ctx.Barrier(procs)
        with ProcessPoolExecutor(procs, mp_context=ctx, initializer=_init_probe,
                                 initargs=(barrier,)) as pool:
            futures = [pool.submit(_probe_in_worker, exp, size, periods, repeats, threads)
                       for _ in range(procs)]
            seconds_each = [f.result() for f in futures]
    ticks = size * periods * E * exp.arena_config.n_robots
    rates = [ticks / s for s in seconds_each]
    return {"batch_arenas": size, "ticks": periods * E, "seconds": max(seconds_each),
            "threads": threads, "processes": procs,
            "robot_ticks_per_s_per_process": sum(rates) / procs,
            "robot_ticks_per_s": sum(rates)}


def _busiest_worker_runs(n_runs: int, workers: int) -> int:
    """Runs done by the worker that finishes last: the runner hands the batches
    (of :func:`default_batch_sizes`, in order) to whichever worker is free, so with
    equal-speed runs the loads are this greedy assignment's, and the stage lasts
    as long as the largest."""
    sizes = default_batch_sizes(n_runs, workers)
    loads = [0] * max(1, min(workers, len(sizes)))
    for size in sizes:
        k = loads.index(min(loads))
        loads[k] += size
    return max(loads)


def estimate(config: Experiment, workers: int | None = None, measure_speed: bool = True,
             measurement: dict | None = None) -> dict:
    """Sizes of every stage, and (``measure_speed``) the expected time on this machine;
    ``measurement``: one of :func:`measure` to use instead of measuring again (the
    variants of a sweep)."""
    workers = int(workers) if workers else (os.cpu_count() or 1)
    n_robots = config.arena_config.n_robots
    stages = []
    for name, exp in _stages(config):
        runs = len(exp.treatments) * exp.runs_per_treatment
        stages.append({"stage": name, "experiment": exp.name, "runs": runs,
                       "ticks_per_run": exp.ticks, "arena_ticks": runs * exp.ticks,
                       "robot_ticks": runs * exp.ticks * n_robots,
                       "evaluations": exp.runs_per_treatment * n_robots * sum(
                           exp.ticks // exp.period(t) for t in exp.treatments)})
    out = {"name": config.name, "scale": config.scale, "workers": workers,
           "cores": os.cpu_count(), "stages": stages, "missing": _missing_preparation(config),
           "runs": sum(s["runs"] for s in stages),
           "arena_ticks": sum(s["arena_ticks"] for s in stages),
           "robot_ticks": sum(s["robot_ticks"] for s in stages)}
    if measure_speed:
        m = measurement or measure(config, workers)
        out["measurement"] = m
        per_run = m["robot_ticks_per_s_per_process"]
        for s, (_, exp) in zip(stages, _stages(config), strict=True):
            busiest = _busiest_worker_runs(s["runs"], workers)
            s["expected_seconds"] = busiest * exp.ticks * n_robots / per_run
        out["expected_seconds"] = sum(s["expected_seconds"] for s in stages)
    return out


def _missing_preparation(config: Experiment) -> str | None:
    """The stage a run would refuse to start without (prepared populations not made
    yet), as the run's own error says it; None when nothing is missing."""
    from swarmevo.errors import MissingPreparedError
    from swarmevo.experiment.populations import check_prepared

    if config.preparation is not None or not config.needs_prepared():
        return None
    networks = {t.network for t in config.treatments if t.population.startswith("prepared:")}
    try:
        check_prepared(Path(config.prepared_dir), networks, config.scale, False)
    except MissingPreparedError as err:
        return str(err)
    return None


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
        together = ("" if m["processes"] == 1 else
                    f" each, {m['processes']} worker processes measured together")
        lines.append(
            f"measured {fmt_rate(m['robot_ticks_per_s_per_process'])} robot-ticks/s per "
            f"process ({m['threads']} thread(s)){together}: a batch of {m['batch_arenas']} "
            f"arenas for {m['ticks']:,} ticks in {m['seconds']:.1f} s, evolution included; "
            f"in all {fmt_rate(m['robot_ticks_per_s'])} robot-ticks/s")
    if est.get("missing"):
        lines.append(f"missing stage, not counted above: {est['missing']}")
    return "\n".join(lines)


def dry_run(config: Experiment, workers: int | None = None, measure_speed: bool = True,
            as_dict: bool = False) -> str | dict:
    """What ``swarmevo run --dry-run`` prints: the estimate as text (or the dict)."""
    est = estimate(config, workers, measure_speed)
    return est if as_dict else format_estimate(est)
