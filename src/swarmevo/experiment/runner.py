"""``run_experiment``: every run of an experiment, resumable, locally or on Dask.

Stages: an embedded ``[preparation]`` first (into ``OUT/preparation``, its best
populations selected as docs/spec.md §5 says), then the experiment itself. Each stage's
runs are cut into batches once (kept in ``plan.json``, so a resume with other
``--workers`` finds its checkpoints); finished runs are skipped, unfinished
batches continue from their checkpoints. As batches finish, the combined
Parquet files and then the manifest are rewritten in plan order (so the files
never depend on which worker finished first), at most as often as keeps that
rewriting within ``storage.COMBINE_SHARE`` of the time, and always at the end
(:class:`_Merge`; docs/design.md "Results").
"""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from swarmevo.errors import ExperimentInterrupted, OutputDirError, UsageError
from swarmevo.experiment.compact import refuse_compacted
from swarmevo.experiment.config import Experiment, read_toml, with_added_settings
from swarmevo.experiment.local import StopFlag, execute_in_process, execute_pool
from swarmevo.experiment.plan import BatchSpec, default_batch_sizes, make_batches, plan_runs
from swarmevo.experiment.populations import check_prepared, select_prepared
from swarmevo.experiment.progress import Progress, fmt_duration, fmt_rate
from swarmevo.experiment.storage import (
    AmortisedWrites,
    DamagedFileError,
    ResultsDir,
    atomic_write_json,
    atomic_write_text,
    clean_temporaries,
)
from swarmevo.experiment.worker import check_checkpoints, check_populations

DEFAULT_CHECKPOINT_SECONDS = 180.0  # "a few minutes of work"


@dataclass
class RunSummary:
    """What ``run_experiment`` did; ``str()`` is the line the CLI prints."""

    name: str
    out_dir: Path
    runs: int
    finished: int
    ran_now: int
    seconds: float
    robot_ticks: int
    prepared: dict = field(default_factory=dict)

    @property
    def robot_ticks_per_s(self) -> float:
        return self.robot_ticks / self.seconds if self.seconds > 0 else 0.0

    def __str__(self) -> str:
        speed = f", {fmt_rate(self.robot_ticks_per_s)} robot-ticks/s" if self.ran_now else ""
        return (f"{self.name}: {self.finished}/{self.runs} runs finished ({self.ran_now} now, "
                f"{fmt_duration(self.seconds)}{speed}); results in {self.out_dir}")


def _normal(d):
    return json.loads(json.dumps(d))


def _first_difference(a, b, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if k not in a or k not in b:
                return f"{path}{k}"
            diff = _first_difference(a[k], b[k], f"{path}{k}.")
            if diff:
                return diff
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            diff = _first_difference(x, y, f"{path.rstrip('.')}[{i}].")
            if diff:
                return diff
        return None
    return None if a == b else path.rstrip(".")


def claim_output(results: ResultsDir, exp: Experiment) -> None:
    """Write the resolved config, or check that the folder holds this experiment."""
    resolved = _normal(exp.resolved())
    if results.config.exists():
        try:
            saved = read_toml(results.config.read_text("utf-8"), str(results.config))
            old = _normal(with_added_settings(saved))
        except (OSError, ValueError) as err:
            raise OutputDirError(f"{results.config}: unreadable ({err}); use another --out") from None
        # A reworded description is not another experiment.
        diff = _first_difference({**old, "description": ""}, {**resolved, "description": ""})
        if diff is not None:
            raise OutputDirError(
                f"{results.root} holds results of a different experiment ({diff!r} differs); "
                "use another --out, or delete the folder to start again")
        return
    results.root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(results.config, tomli_w.dumps(resolved))


def _read_plan(results: ResultsDir) -> list[BatchSpec] | None:
    """The batches of plan.json; None when it is damaged and nothing depends on it
    (no checkpoints: the unfinished runs are simply planned again)."""
    try:
        data = json.loads(results.plan.read_text("utf-8"))
        return [BatchSpec.from_dict(b) for b in data["batches"]]
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as err:
        damaged = DamagedFileError(results.plan, err)
    folder = results.root / "checkpoints"
    if any(folder.glob("*.npz")):  # checkpoints are of the old plan's batches
        raise OutputDirError(f"{damaged}; delete it and {folder} to plan the unfinished runs "
                             "again (finished runs are kept)")
    return None


def _batches(results: ResultsDir, exp: Experiment, stage: str,
             batch_size: int | list[int]) -> list[BatchSpec]:
    runs = plan_runs(exp, stage)
    batches = _read_plan(results) if results.plan.exists() else None
    if batches is not None:
        if sorted(r for b in batches for r in b.runs) != sorted(runs):
            raise OutputDirError(f"{results.plan} lists other runs than the experiment; "
                                 "use another --out")
        return batches
    treatments = {t.name: t for t in exp.treatments}
    batches = make_batches(runs, batch_size, stage,
                           period=lambda r: exp.period(treatments[r.treatment]))
    atomic_write_json(results.plan, {"format": "swarmevo-plan", "version": 1,
                                     "batches": [b.to_dict() for b in batches]})
    return batches


@dataclass
class _Stage:
    exp: Experiment
    results: ResultsDir
    stage: str
    prepared_root: Path | None


def run_experiment(config: Experiment, out_dir: str | Path, workers: int | None = None,
                   scheduler=None, quiet: bool = False, checkpoint_seconds: float | None = None,
                   batch_size: int | None = None, loggers=None) -> RunSummary:
    """Run or resume ``config`` into ``out_dir``; see the module docstring.

    ``workers``: local processes (default: all cores; 1 runs in this process).
    ``scheduler``: a Dask scheduler address (or a ``distributed`` Client or
    cluster object) to run the batches on instead. ``checkpoint_seconds``:
    work between checkpoints (default 180 s). ``batch_size``: runs per compiled
    batch, fixed when the folder is first used. ``loggers``: objects with the
    hooks of :mod:`swarmevo.experiment.loggers`, called here as each batch's
    runs are written (from their files, in plan order).
    Raises :class:`UsageError` subclasses for user errors and
    :class:`ExperimentInterrupted` after a clean Ctrl-C stop.
    """
    if not isinstance(config, Experiment):
        raise UsageError("run_experiment needs an Experiment (see load_experiment)")
    if workers is not None and int(workers) < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    from swarmevo.experiment.loggers import Hooks

    hooks = Hooks(loggers)
    if workers:
        workers = int(workers)
    elif scheduler is not None:
        from swarmevo.experiment.cluster import cluster_threads

        workers = cluster_threads(scheduler)  # batches sized for the cluster
    else:
        workers = os.cpu_count() or 1
    ckpt = DEFAULT_CHECKPOINT_SECONDS if checkpoint_seconds is None else float(checkpoint_seconds)
    out = Path(out_dir)
    main = ResultsDir(out)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{out} exists and is not a folder")
    refuse_compacted(out)
    stages = []
    if config.preparation is not None:
        stages.append(_Stage(config.preparation, ResultsDir(out / "preparation"), "preparation",
                             None))
        stages.append(_Stage(config, main, "main", out / "preparation"))
    else:
        root = Path(config.prepared_dir)
        if config.needs_prepared():
            check_prepared(root, {t.network for t in config.treatments
                                  if t.population.startswith("prepared:")}, config.scale, False)
        stages.append(_Stage(config, main, "main", root))
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out):
        claim_output(main, config)
        return _run_stages(config, out, main, stages, workers, scheduler, quiet, ckpt,
                           batch_size, hooks)


@contextmanager
def _exclusive(out: Path):
    """One ``swarmevo run`` per results folder at a time (the lock dies with its process)."""
    fh = open(out / ".lock", "a+")  # noqa: SIM115 - held for the whole run
    try:
        try:
            import fcntl

            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX: no locking
            pass
        except OSError:
            raise OutputDirError(f"another swarmevo run is using {out}; wait for it or "
                                 "use another --out") from None
        yield
    finally:
        fh.close()


def _run_stages(config: Experiment, out: Path, main: ResultsDir, stages: list, workers: int,
                scheduler, quiet: bool, ckpt: float, batch_size: int | None,
                hooks=None) -> RunSummary:
    start = time.monotonic()
    summary = RunSummary(config.name, out, config.n_runs, 0, 0, 0.0, 0)
    with StopFlag(quiet) as stop:
        for st in stages:
            if st.results is not main:
                claim_output(st.results, st.exp)
            clean_temporaries(st.results.root)
            _run_stage(st, summary, workers, scheduler, quiet, ckpt, batch_size, stop, hooks)
            if stop.is_set():
                break
    summary.seconds = time.monotonic() - start
    if stop.is_set() and summary.finished < summary.runs:
        raise ExperimentInterrupted(
            f"stopped: {summary.finished}/{summary.runs} runs finished, checkpoints kept in "
            f"{out}; run the same command again to resume")
    return summary


def _intact_finished(results: ResultsDir, order: list) -> tuple[set, bool]:
    """Finished runs whose files are all intact, and whether the manifest needs a
    rewrite. A run the manifest lists whose parts or population are missing or
    damaged is not finished: its batch runs again (runs are deterministic, so
    it comes back identical). A run whose files are readable but not the ones
    the manifest's digests list (edited, swapped) is a :class:`ChangedFileError`:
    redoing it would hide the change. A damaged manifest is derived data: every
    run whose files are complete is finished (write_run writes them only at the
    end of a run), and a manifest without digests (an older one) gets them."""
    try:
        listed, damaged = results.finished() & set(order), False
        digests = results.digests()
    except DamagedFileError:
        listed, damaged, digests = set(order), True, None
    intact = {o for o in listed if results.run_intact(*o)}
    if digests is not None:
        for o in order:
            if o in intact:
                results.verify(results.run_files(*o), digests)
    return intact, damaged or intact != listed or digests is None


def _verify_prepared(root: Path, networks: set[str]) -> None:
    """The prepared populations a stage starts from are the ones their folder's
    manifest lists (when it lists digests; a hand-made folder has none)."""
    prepared = ResultsDir(root)
    try:
        digests = prepared.digests()
    except DamagedFileError:
        return  # check_populations reads the files themselves and says what is wrong
    if digests is not None:
        prepared.verify([f"prepared/{n}.json" for n in sorted(networks)], digests)


def _tell_loggers(hooks, results: ResultsDir, runs: list, stage: str) -> None:
    """The hooks of every finished run of a batch, from its parts' rows."""
    for t, r in runs:
        for hook, what in (("evaluation_finished", "evaluations"),
                           ("window_finished", "windows"), ("migration", "migrations")):
            if hooks.wants(hook):
                for rec in results.run_rows(t, r, what).to_dict("records"):
                    hooks.call(hook, rec)
        hooks.call("run_finished", {"treatment": t, "replicate": r, "stage": stage})


class _Merge(AmortisedWrites):
    """Finished batches into the combined tables and the manifest (docs/design.md
    "Results"), amortised (:class:`~swarmevo.experiment.storage.AmortisedWrites`).

    ``finished`` holds every finished run (the stage's set, updated here). A
    write combines the tables of all finished runs (plan order), then writes
    the manifest listing them, then deletes the pending batches' checkpoints;
    the loggers are told after. So the manifest never lists a run the combined
    tables lack, and a finished batch keeps its checkpoint until it is listed:
    a kill before that leaves it unlisted, and a resume runs it again from its
    checkpoint (the same rows)."""

    def __init__(self, st: _Stage, order: list, finished: set, hooks,
                 clock=time.monotonic) -> None:
        super().__init__(clock)
        self.results, self.name, self.stage = st.results, st.exp.name, st.stage
        self.order, self.finished, self.hooks = order, finished, hooks

    def add(self, batch: BatchSpec) -> None:
        self.finished.update((r.treatment, r.replicate) for r in batch.runs)
        super().add(batch)

    def all_done(self) -> bool:
        return len(self.finished) == len(self.order)

    def write_now(self, batches: list) -> None:
        kept = [o for o in self.order if o in self.finished]
        # Combined files first, manifest second: a kill in between leaves the
        # pending batches unlisted (redone from their checkpoints), never
        # listed as finished while the combined files lack their runs.
        self.results.combine(kept)
        self.results.write_manifest(self.name, kept, len(self.order))
        for b in batches:
            self.results.checkpoint(b.batch_id).unlink(missing_ok=True)

    def after_write(self, batches: list) -> None:
        if self.hooks:
            for b in batches:
                new = {(r.treatment, r.replicate) for r in b.runs}
                _tell_loggers(self.hooks, self.results, [o for o in self.order if o in new],
                              self.stage)


def _run_stage(st: _Stage, summary: RunSummary, workers: int, scheduler, quiet: bool,
               ckpt: float, batch_size: int | None, stop: StopFlag, hooks=None) -> None:
    exp, results = st.exp, st.results
    if st.prepared_root is not None:
        _verify_prepared(st.prepared_root, {t.population[-1] for t in exp.treatments
                                            if t.population.startswith("prepared:")})
    check_populations(exp, st.prepared_root)  # a clear error now, not in a worker later
    runs = plan_runs(exp, st.stage)
    order = [(r.treatment, r.replicate) for r in runs]
    size = batch_size or default_batch_sizes(len(runs), workers)
    batches = _batches(results, exp, st.stage, size)
    finished, repair = _intact_finished(results, order)
    for b in batches:  # a batch whose runs are all finished needs no checkpoint
        if all((r.treatment, r.replicate) in finished for r in b.runs):
            results.checkpoint(b.batch_id).unlink(missing_ok=True)
    todo = [b for b in batches if not all((r.treatment, r.replicate) in finished
                                          for r in b.runs)]
    check_checkpoints(exp, todo, results, st.prepared_root)  # nothing runs on a bad one
    n_robots = exp.arena_config.n_robots
    progress = Progress(
        exp.name, len(order), len(finished), {b.batch_id: len(b.runs) * n_robots for b in todo},
        total_robot_ticks=len(order) * exp.ticks * n_robots,
        done_robot_ticks=len(finished) * exp.ticks * n_robots, quiet=quiet)
    summary.finished += len(finished)

    merge = _Merge(st, order, finished, hooks)

    def on_done(job: dict, done: bool) -> None:
        if not done:
            return
        batch: BatchSpec = job["batch"]
        n = len(batch.runs)
        summary.finished += n
        summary.ran_now += n
        summary.robot_ticks += n * exp.ticks * n_robots
        progress.runs_finished(n)
        merge.add(batch)

    def report(batch_id: str, tick: int) -> None:
        progress.report(batch_id, tick)
        merge.poll()

    jobs = [{"exp": exp, "batch": b, "root": str(results.root),
             "prepared_root": str(st.prepared_root) if st.prepared_root else None,
             "checkpoint_seconds": ckpt} for b in todo]
    try:
        if not jobs:
            pass
        elif scheduler is not None:
            from swarmevo.experiment.cluster import execute_dask

            execute_dask(jobs, scheduler, stop, on_done, report, idle=merge.poll)
        elif workers == 1 or len(jobs) == 1:
            execute_in_process(jobs, stop, on_done, report)
        else:
            execute_pool(jobs, workers, stop, on_done, report, idle=merge.poll)
    finally:
        try:
            merge.close()  # what finished stays finished, also on a stop or an error
        finally:
            progress.close()
    repair = repair and not merge.wrote
    kept = [o for o in order if o in finished]
    # Rebuilt from the parts when missing, damaged (a cut windows.parquet) or
    # out of date; the manifest too when it was damaged or listed lost runs.
    # A combined table that is not the one the manifest lists is rebuilt too
    # (it is derived from the parts, which are verified).
    try:
        digests = results.digests()
    except DamagedFileError:
        digests, repair = None, True
    if repair or digests is None or not results.combined_intact(kept, digests):
        results.combine(kept)
        results.write_manifest(exp.name, kept, len(order))
    if len(kept) == len(order) and exp.select_prepared:
        summary.prepared.update(select_prepared(results, exp.treatments, order,
                                                   exp.window_ticks, exp.selection, exp.pairs))
        results.write_manifest(exp.name, kept, len(order))  # with the prepared pair


def dry_run(config: Experiment, workers: int | None = None, measure_speed: bool = True,
            as_dict: bool = False):
    """See :func:`swarmevo.experiment.estimate.dry_run` (re-exported for the CLI)."""
    from swarmevo.experiment.estimate import dry_run as _dry_run

    return _dry_run(config, workers=workers, measure_speed=measure_speed, as_dict=as_dict)
