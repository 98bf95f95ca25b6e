"""``swarmevo evolve``: online evolution on any env as an experiment with a folder (docs/design.md "evolve folders").

One command runs ``replicates`` replicates, seeds ``seed, seed + 1, ...``, of
three arms at the same budget (docs/spec.md §3):

- ``evolution``: :func:`~swarmevo.envs.online.evolve`;
- ``random``: :func:`~swarmevo.envs.online.random_controllers`, a fresh random
  network every evaluation;
- ``frozen``: :func:`~swarmevo.envs.online.frozen_population`, the initial
  population evolution starts from (same seed), never changed.

The folder::

    evolve.json            the resolved settings (what a rerun must match)
    manifest.json          finished runs, and where a run was resumed
    evaluations.parquet    every finished run, plan order (treatment = the arm)
    parts/<arm>/<replicate>.evaluations.parquet
    populations/<replicate>.json       evolution's final islands (one file per
                                       agent group: <replicate>.g<k>.json)
    checkpoints/<arm>-<replicate>.json the unfinished run (data only)
    logs/                  CSV logs (``--log csv``)
    .lock                  held while a command uses the folder

The same command resumes: finished runs are kept, an unfinished run goes on
from its checkpoint (written every ``checkpoint_seconds`` at a period
boundary, and at a clean Ctrl-C stop). Different settings on the same folder
are refused, naming the first that differs; a folder that is not an evolve
folder and not empty is refused. Every file is written atomically.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from swarmevo.algorithms.island import IslandParams
from swarmevo.envs.faults import EnvFault, call_env, check_observation, check_reset
from swarmevo.envs.online import (
    MODES,
    _check_int,
    _hooks,
    _Life,
    as_parallel_env,
    check_env,
    load_factory,
)
from swarmevo.errors import ExperimentInterrupted, OutputDirError, UsageError
from swarmevo.experiment.storage import AmortisedWrites

__all__ = ["SETTINGS_FORMAT", "evolve_experiment", "is_evolve_folder", "read_evolve_folder"]

SETTINGS_FORMAT = "swarmevo-evolve"
MANIFEST_FORMAT = "swarmevo-evolve-manifest"
SETTINGS = "evolve.json"
DEFAULT_CHECKPOINT_SECONDS = 60.0
# not part of what a rerun must match
_FREE = ("swarmevo", "checkpoint_seconds")


def is_evolve_folder(path: str | Path) -> bool:
    return (Path(path) / SETTINGS).is_file()


def _factory(env: str, kwargs: dict, copies: int, meet_every: int) -> Any:
    """A function making the env: ``MODULE:FACTORY(**kwargs)``, a Gymnasium env
    as ``copies`` copies when asked (docs/spec.md §3.4)."""
    from swarmevo.envs.adapters import Copies, is_gymnasium_env

    factory = load_factory(env)

    def make_one() -> Any:
        return call_env(f"the env factory {env}(**kwargs)", factory, **kwargs)

    def make() -> Any:
        first = make_one()
        if copies == 1:
            return first
        if not is_gymnasium_env(first):
            raise UsageError(f"--copies {copies} needs a Gymnasium env; {env} made a "
                             f"{type(first).__name__}")
        made = [first]
        return Copies(lambda: made.pop() if made else make_one(), copies, meet_every)

    return make


def _normal(d: Any) -> Any:
    return json.loads(json.dumps(d))


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    from swarmevo.experiment.runner import _first_difference as diff

    return diff(a, b, path)


def _claim(out: Path, settings: dict) -> None:
    from swarmevo.experiment.storage import atomic_write_json

    path = out / SETTINGS
    if path.exists():
        try:
            saved = json.loads(path.read_text("utf-8"))
            if not isinstance(saved, dict) or saved.get("format") != SETTINGS_FORMAT:
                raise ValueError("not an evolve settings file")
        except (OSError, ValueError) as err:
            raise OutputDirError(f"{path}: unreadable ({err}); use another --out") from None
        old = {k: v for k, v in saved.items() if k not in _FREE}
        new = {k: v for k, v in _normal(settings).items() if k not in _FREE}
        diff = _first_difference(old, new)
        if diff is not None:
            raise OutputDirError(f"{out} holds an evolve run with other settings ({diff!r} "
                                 "differs); use another --out, or delete the folder to start "
                                 "again")
        return
    if out.exists() and any(p.name != ".lock" for p in out.iterdir()):
        raise OutputDirError(f"{out} is not empty and holds no {SETTINGS}: not an evolve "
                             "folder; use another --out")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, settings)


def _read_manifest(out: Path) -> dict:
    path = out / "manifest.json"
    if not path.exists():
        return {"finished": [], "resumed": {}}
    try:
        doc = json.loads(path.read_text("utf-8"))
        finished = [(str(a), int(r)) for a, r in doc["finished"]]
        return {"finished": finished, "resumed": dict(doc.get("resumed") or {})}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise OutputDirError(f"{path}: damaged ({err}); use another --out") from None


def _write_manifest(out: Path, order: list, finished: set, resumed: dict) -> None:
    from swarmevo.experiment.storage import atomic_write_json

    atomic_write_json(out / "manifest.json", {
        "format": MANIFEST_FORMAT, "version": 1, "runs": len(order),
        "finished": [list(o) for o in order if o in finished], "resumed": resumed})


def _combine(out: Path, order: list, finished: set, rows: dict | None = None) -> int:
    """Rewrite ``evaluations.parquet`` from the parts of the finished runs, plan
    order; ``rows`` caches each part's frame (a finished part is never rewritten
    while the folder is locked), so each part is read once."""
    import pandas as pd

    from swarmevo.experiment.storage import EVALUATION_DTYPES, atomic_write_parquet, frame

    rows = {} if rows is None else rows
    parts = []
    for o in order:
        if o in finished:
            if o not in rows:
                rows[o] = frame(pd.read_parquet(_part(out, *o)), EVALUATION_DTYPES)
            parts.append(rows[o])
    df = frame(pd.concat(parts, ignore_index=True) if parts else {}, EVALUATION_DTYPES)
    atomic_write_parquet(out / "evaluations.parquet", df)
    return len(df)


class _Listing(AmortisedWrites):
    """Finished runs into the combined table and the manifest, amortised as the
    runner's (:class:`~swarmevo.experiment.storage.AmortisedWrites`). Table
    first, manifest second, then the listed runs' checkpoints go: a kill before
    leaves a finished run unlisted with its checkpoint, and the rerun redoes it
    from there (the same rows)."""

    def __init__(self, out: Path, order: list, finished: set, resumed: dict,
                 clock: Any = time.monotonic) -> None:
        super().__init__(clock)
        self.out, self.order, self.finished, self.resumed = out, order, finished, resumed
        self.rows: dict = {}

    def add(self, arm: str, replicate: int, checkpoint: Path) -> None:
        self.finished.add((arm, replicate))
        super().add(checkpoint)

    def all_done(self) -> bool:
        return len(self.finished) == len(self.order)

    def write_now(self, checkpoints: list) -> None:
        _combine(self.out, self.order, self.finished, self.rows)
        _write_manifest(self.out, self.order, self.finished, self.resumed)
        for path in checkpoints:
            path.unlink(missing_ok=True)  # listed now: its run is finished


def _part(out: Path, arm: str, replicate: int) -> Path:
    return out / "parts" / arm / f"{replicate}.evaluations.parquet"


def _checkpoint(out: Path, arm: str, replicate: int) -> Path:
    return out / "checkpoints" / f"{arm}-{replicate}.json"


def evolve_experiment(env: str, out: str | Path, *, evaluation_steps: int, evaluations: int,
                      seed: int, replicates: int = 1, kwargs: str | dict | None = None,
                      params: IslandParams | None = None, hidden: int = 5,
                      encounter: str | None = None, grace: int | None = None,
                      initial_score: float | None = None, copies: int = 1,
                      meet_every: int | None = None, arms: tuple[str, ...] = MODES,
                      migration_timing: str = "encounter",
                      checkpoint_seconds: float | None = None, loggers: Any = None,
                      log: tuple[str, ...] = (), quiet: bool = False, stream: Any = None,
                      should_stop: Any = None, algorithm: str = "paper") -> dict[str, Any]:
    """Run or resume ``swarmevo evolve`` into ``out`` (see the module docstring).

    ``env`` is ``MODULE:FACTORY`` (or ``file.py:FACTORY``), called with the JSON
    object ``kwargs``; its result a PettingZoo ``ParallelEnv`` or a Gymnasium
    ``Env`` (``copies`` copies of it, meeting every ``meet_every`` steps,
    default one evaluation period). ``encounter`` is an optional
    ``MODULE:FUNCTION``. ``loggers``: hook objects
    (:mod:`swarmevo.experiment.loggers`); ``log``: built-in loggers by name
    (``"stdout"``, ``"csv"``: ``out/logs``). ``algorithm``: the evolution arm's
    (:mod:`swarmevo.algorithms.registry`; the baselines run none).
    ``should_stop()`` (default: a first
    Ctrl-C) stops cleanly at the next period boundary with a checkpoint, then
    raises :class:`ExperimentInterrupted`. Returns a summary. Bad input, an env
    at fault or an unusable folder raise :class:`UsageError` (one line).
    """
    from swarmevo import __version__
    from swarmevo.experiment.runner import _exclusive

    if isinstance(kwargs, dict):
        kw = kwargs
    else:
        try:
            kw = {} if kwargs is None else json.loads(kwargs)
        except json.JSONDecodeError as err:
            raise UsageError(f"--kwargs is not valid JSON: {err}") from None
    if not isinstance(kw, dict):
        raise UsageError(f"--kwargs must be a JSON object, got {type(kw).__name__}")
    steps = _check_int(evaluation_steps, "--evaluation-steps", 1)
    n_evals = _check_int(evaluations, "--evaluations", 1)
    reps = _check_int(replicates, "--replicates", 1)
    seed = _check_int(seed, "--seed", 0)
    copies = _check_int(copies, "--copies", 1)
    meet = steps if meet_every is None else _check_int(meet_every, "--meet-every", 1)
    arms = tuple(arms)
    if not arms or "evolution" not in arms or any(a not in MODES for a in arms) or \
            len(set(arms)) != len(arms):
        raise UsageError(f"arms must include 'evolution' and be among {', '.join(MODES)}; "
                         f"got {', '.join(arms) or 'none'}")
    for name in log:
        if name not in ("stdout", "csv"):
            raise UsageError(f"--log must be stdout or csv, got {name!r}")
    ckpt = DEFAULT_CHECKPOINT_SECONDS if checkpoint_seconds is None else float(checkpoint_seconds)
    if not ckpt > 0:
        raise UsageError("checkpoint_seconds must be positive")
    params = IslandParams() if params is None else params
    from swarmevo.algorithms.registry import ALGORITHMS

    if algorithm not in ALGORITHMS:
        raise UsageError(f"--algorithm must be one of {', '.join(ALGORITHMS)}, "
                         f"got {str(algorithm)[:40]!r}")
    make = _factory(env, kw, copies, meet)
    meet_fn = None if encounter is None else load_factory(encounter)
    if meet_fn is None and copies > 1:
        from swarmevo.envs.adapters import copies_encounter

        meet_fn = copies_encounter
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{out} exists and is not a folder")
    if (out / "experiment.toml").exists():
        raise OutputDirError(f"{out} holds results of `swarmevo run`; use another --out")

    # the env once, before anything is written: a broken env leaves no folder
    probe = as_parallel_env(make())
    try:
        agents, groups = check_env(probe)
        first = check_reset(call_env("reset()", probe.reset, seed=seed))
        for a, o in first.items():
            if a not in agents:
                raise EnvFault(f"env fault in reset(): an observation for {a!r}, which is "
                               "not in possible_agents")
            check_observation("reset()", a, o, probe.observation_space(a))
    finally:
        close = getattr(probe, "close", None)
        if close is not None:
            call_env("close()", close)
    n_agents = len(agents)

    seeds = [seed + r for r in range(reps)]
    settings = {
        "format": SETTINGS_FORMAT, "version": 1, "env": env, "kwargs": kw, "copies": copies,
        "meet_every": meet if copies > 1 else None, "agents": [str(a) for a in agents],
        "groups": [[int(i) for i in g.members] for g in groups],
        "evaluation_steps": steps, "evaluations": n_evals, "seed": seed, "replicates": reps,
        "seeds": seeds, "arms": list(arms), "hidden": hidden, "encounter": encounter,
        "grace": steps if grace is None else grace, "initial_score": initial_score,
        "migration_timing": migration_timing, "params": params.to_dict(),
        "swarmevo": __version__, "checkpoint_seconds": ckpt,
    }
    if algorithm != "paper":  # no key for the paper: folders written without one match
        settings["algorithm"] = algorithm
    order = [(arm, r) for r in range(reps) for arm in arms]
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out):
        _claim(out, settings)
        return _run_all(out, settings, order, make, meet_fn, params, loggers, log, quiet,
                        stream, should_stop, n_agents, ckpt)


def _run_all(out: Path, settings: dict, order: list, make: Any, meet_fn: Any,
             params: IslandParams, loggers: Any, log: tuple, quiet: bool, stream: Any,
             should_stop: Any, n_agents: int, ckpt: float) -> dict[str, Any]:
    from swarmevo.experiment.local import StopFlag
    from swarmevo.experiment.loggers import CSVLogger, StdoutLogger
    from swarmevo.experiment.progress import Progress
    from swarmevo.experiment.storage import atomic_write_json, atomic_write_parquet
    from swarmevo.io import population_to_dict, read_document

    manifest = _read_manifest(out)
    finished = {o for o in manifest["finished"] if o in order and _part(out, *o).is_file()}
    resumed: dict = manifest["resumed"]
    steps, n_evals = settings["evaluation_steps"], settings["evaluations"]
    per_run = steps * n_evals * n_agents
    todo = [o for o in order if o not in finished]
    progress = Progress(f"evolve {settings['env']}", len(order), len(finished),
                        {f"{a}-{r}": n_agents for a, r in todo}, len(order) * per_run,
                        len(finished) * per_run, quiet=quiet, stream=stream, log_seconds=10.0)
    all_loggers = list(loggers or ())
    csv_logger = None
    if "stdout" in log:
        all_loggers.append(StdoutLogger(stream=stream))
    if "csv" in log:
        csv_logger = CSVLogger(out / "logs")
        all_loggers.append(csv_logger)
    hooks = _hooks(all_loggers, None)
    started = time.monotonic()
    ran_now = 0
    stopped: str | None = None
    listing = _Listing(out, order, finished, resumed)
    try:
        with StopFlag(quiet) as flag:
            stop = should_stop if should_stop is not None else flag.is_set
            for arm, r in todo:
                key = f"{arm}-{r}"
                life = _Life(make, mode=arm, evaluation_steps=steps, params=params,
                             seed=settings["seeds"][r], encounter=meet_fn, hooks=hooks,
                             grace=settings["grace"], transform=None, hidden=settings["hidden"],
                             initial_score=settings["initial_score"], treatment=arm,
                             replicate=r, migration_timing=settings["migration_timing"],
                             algorithm=settings.get("algorithm", "paper"))
                path = _checkpoint(out, arm, r)
                try:
                    if path.exists():
                        obs = life.resume(read_document(path, str(path)), str(path))
                    else:
                        obs = life.start()
                    progress.report(key, life.step)
                    last = [time.monotonic()]

                    def after(lf: _Life, path: Path = path, key: str = key,
                              last: list = last) -> bool:
                        progress.report(key, lf.step)
                        now = time.monotonic()
                        halt = bool(stop())
                        due = now - last[0] >= ckpt and (lf.boundary_reset
                                                        or now - last[0] >= 3 * ckpt)
                        if (halt or due) and lf.done < n_evals:
                            path.parent.mkdir(parents=True, exist_ok=True)
                            atomic_write_json(path, lf.state(), pretty=False)
                            last[0] = now
                        return halt

                    life.run(obs, n_evals, after)
                finally:
                    if life.env is not None:
                        life.close()
                if life.done < n_evals:
                    stopped = (f"{arm} #{r} at evaluation {life.done} of {n_evals} "
                               f"({path.relative_to(out)})")
                    break
                result = life.result()
                part = _part(out, arm, r)
                part.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_parquet(part, result.evaluations)
                if arm == "evolution":
                    _write_populations(out, r, result, settings, population_to_dict)
                if life.resumed:
                    resumed[key] = life.resumed
                listing.add(arm, r, path)
                ran_now += 1
                progress.runs_finished(1)
                hooks.call("run_finished", {
                    "treatment": arm, "replicate": r, "evaluations": life.done,
                    "steps": life.step,
                    "mean_score": float(result.evaluations.score.mean())})
                if stop():
                    if len(finished) < len(order):
                        stopped = f"after {arm} #{r}"
                    break
    finally:
        listing.close()
        progress.close()
        if csv_logger is not None:
            csv_logger.close()
    if not (out / "evaluations.parquet").exists() or not (out / "manifest.json").exists():
        _combine(out, order, finished)
        _write_manifest(out, order, finished, resumed)
    if stopped is not None:
        raise ExperimentInterrupted(
            f"stopped: {len(finished)}/{len(order)} runs finished, {stopped}; kept in {out}; "
            "run the same command again to resume")
    seconds = time.monotonic() - started
    return {"env": settings["env"], "out": str(out), "runs": len(order),
            "finished": len(finished), "ran_now": ran_now, "agents": n_agents,
            "seconds": round(seconds, 2),
            "report": f"swarmevo report {out}"}


def _write_populations(out: Path, r: int, result: Any, settings: dict, to_dict: Any) -> None:
    from swarmevo.experiment.storage import atomic_write_json

    groups = result.groups
    for g, grp in enumerate(groups):
        members = grp.members
        meta = {"env": settings["env"], "kwargs": settings["kwargs"],
                "seed": settings["seeds"][r], "replicate": r,
                "agents": [str(result.agents[i]) for i in members],
                "evaluations": settings["evaluations"],
                "evaluation_steps": settings["evaluation_steps"], "steps": result.steps}
        name = f"{r}.json" if len(groups) == 1 else f"{r}.g{g}.json"
        atomic_write_json(out / "populations" / name,
                          to_dict([result.islands[i] for i in members], meta, grp.layout),
                          pretty=False)


def read_evolve_folder(path: str | Path) -> tuple[dict, Any]:
    """``(settings, evaluations)`` of an evolve folder (a usage error if it is not one)."""
    import pandas as pd

    path = Path(path)
    try:
        settings = json.loads((path / SETTINGS).read_text("utf-8"))
        if settings.get("format") != SETTINGS_FORMAT:
            raise ValueError("not an evolve settings file")
    except (OSError, ValueError, AttributeError) as err:
        raise OutputDirError(f"{path / SETTINGS}: unreadable ({err})") from None
    table = path / "evaluations.parquet"
    if not table.is_file():
        raise OutputDirError(f"{path} has no finished run yet (no evaluations.parquet)")
    try:
        ev = pd.read_parquet(table)
    except Exception as err:  # noqa: BLE001 - a damaged file: one line
        raise OutputDirError(f"{table}: unreadable ({type(err).__name__})") from None
    return settings, ev

