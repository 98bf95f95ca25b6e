"""The benchmark: on-board algorithms tuned alike, compared across changes and swarm sizes
(docs/spec.md §5.5 "The benchmark").

A benchmark definition (TOML; the built-in ``benchmark-v2`` in
``builtin/benchmarks/``) names the conditions (the treatments of a built-in
experiment, ``changes``), the swarm sizes, the algorithms and floors, each
algorithm's grid of configurations, the tuning protocol and the reduced length.
:func:`run_benchmark` runs it into one folder, each step resumable:

1. ``prepare/``: the built-in ``prepare`` with ``pairs`` prepared populations,
   on the preparation seed; every algorithm that can start from them does;
2. ``tuning/<algorithm>/<configuration>/``: every configuration of the
   algorithm's grid, at the tuning size, ``tuning.replicates`` replicates per
   condition, on the tuning seed;
3. ``tuning/choice.json``: every configuration's score by the declared
   criterion, read from the tuning folders only, and the chosen one;
4. ``evaluation/<algorithm>-n<N>/``: the chosen configuration (floors: their
   defaults) at every size, ``replicates`` per condition, on the evaluation seed.

Each stage's seed is :func:`swarmevo.seeding.benchmark_seed` of the
definition's seed: one per stage, so no tuning run shares a stream with an
evaluation run. ``benchmark.json`` records the definition, the options and the
seeds; a folder holding another benchmark is refused.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, model_validator

from swarmevo.algorithms.settings import SBool, SFloat, SInt, SStr, StrictModel
from swarmevo.errors import ConfigError, OutputDirError
from swarmevo.experiment.config import (
    MAX_REPLICATES,
    MAX_SCALE,
    Experiment,
    format_validation_error,
    parse_experiment,
    read_toml_file,
)
from swarmevo.seeding import benchmark_seed

__all__ = ["Definition", "Plan", "builtin_benchmarks", "choose", "estimate_benchmark",
           "format_plan", "is_benchmark", "load_definition", "make_plan", "run_benchmark",
           "tuning_scores"]

BENCHMARK_FORMAT = "swarmevo-benchmark"
BENCHMARK_VERSION = 1
#: ``swarmevo run benchmark`` names the newest built-in benchmark
ALIASES = {"benchmark": "benchmark-v2"}
CRITERIA = ("mean_over_conditions_of_median_run_mean",)
MAX_SIZES = 16


class AlgorithmEntry(StrictModel):
    """``[algorithm.NAME]``: the treatment factors, the start and the tuning grid."""

    network: Literal["P", "H"] = "H"
    structural: SBool = True
    recombination: SBool = True
    #: ``prepared``: the benchmark's prepared populations; ``random``: random genomes
    population: Literal["prepared", "random"] = "prepared"
    #: sweep keys (``arena.KEY``, ``ea.KEY``, ``ea.TABLE.KEY``) and their values;
    #: the configurations are the grid's product, in key order
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    #: why each key and its values (published with the results)
    reasons: dict[str, SStr] = Field(default_factory=dict)


class Tuning(StrictModel):
    size: SInt = Field(default=16, ge=1)
    replicates: SInt = Field(default=3, ge=1, le=MAX_REPLICATES)
    configurations: SInt = Field(default=8, ge=1, le=1000)
    criterion: Literal["mean_over_conditions_of_median_run_mean"] = CRITERIA[0]


class Preparation(StrictModel):
    experiment: SStr = "prepare"
    pairs: SInt = Field(default=3, ge=1, le=100)
    #: runs per network type and pair (absent: the preparation experiment's own)
    replicates: SInt | None = Field(default=None, ge=1, le=MAX_REPLICATES)


class Definition(StrictModel):
    """A benchmark definition file (see the module docstring)."""

    name: SStr
    description: SStr = ""
    seed: SInt = Field(default=0, ge=0, le=2**63 - 1)
    conditions: SStr = "changes"
    sizes: tuple[SInt, ...] = Field(min_length=1, max_length=MAX_SIZES)
    replicates: SInt = Field(default=20, ge=1, le=MAX_REPLICATES)
    scale: SFloat = Field(default=1.0, gt=0.0, le=MAX_SCALE)
    algorithms: tuple[SStr, ...] = Field(min_length=1)
    floors: tuple[SStr, ...] = ()
    preparation: Preparation = Field(default_factory=Preparation)
    tuning: Tuning = Field(default_factory=Tuning)
    #: microseconds per robot-tick by swarm size, for the estimate
    costs: dict[str, SFloat] = Field(default_factory=dict)
    algorithm: dict[str, AlgorithmEntry]

    @model_validator(mode="after")
    def _check(self) -> Definition:
        from swarmevo.experiment.sweep import _KEY, check_name

        names = list(self.algorithms) + list(self.floors)
        if len(set(names)) != len(names):
            raise ValueError("algorithms and floors must name each algorithm once")
        for n in names:
            check_name(n, "algorithm name", "benchmark")
            if n not in self.algorithm:
                raise ValueError(f"no [algorithm.{n}] table")
        if sorted(set(self.sizes)) != list(self.sizes):
            raise ValueError("sizes must be increasing and distinct")
        if self.tuning.size not in self.sizes:
            raise ValueError(f"tuning.size {self.tuning.size} is not one of sizes "
                             f"{list(self.sizes)}")
        for n in self.algorithms:
            grid = self.algorithm[n].grid
            for key, values in grid.items():
                if not _KEY.match(key) or key.startswith("preparation."):
                    raise ValueError(f"algorithm.{n}.grid: cannot vary {key[:80]!r}: use "
                                     "arena.KEY, ea.KEY or ea.TABLE.KEY")
                if not isinstance(values, list) or not values:
                    raise ValueError(f"algorithm.{n}.grid.{key}: a non-empty list of values")
                if key not in self.algorithm[n].reasons:
                    raise ValueError(f"algorithm.{n}.reasons: say why {key!r} is tuned")
            size = math.prod(len(v) for v in grid.values())
            if size != self.tuning.configurations:
                raise ValueError(f"algorithm.{n}.grid makes {size} configurations; every "
                                 f"algorithm gets tuning.configurations = "
                                 f"{self.tuning.configurations}")
        for n in self.floors:
            if self.algorithm[n].grid:
                raise ValueError(f"algorithm.{n}: a floor is not tuned (no grid)")
        for k in self.costs:
            if not k.isdigit():
                raise ValueError(f"costs: key {k!r} must be a swarm size")
        return self


# -- loading -----------------------------------------------------------------------

def _folder():
    return resources.files("swarmevo.experiment").joinpath("builtin", "benchmarks")


def builtin_benchmarks() -> list[str]:
    return sorted(p.name[:-5] for p in _folder().iterdir() if p.name.endswith(".toml"))


def _builtin_name(text: str) -> str | None:
    text = ALIASES.get(text, text)
    return text if text in builtin_benchmarks() else None


def is_benchmark(name_or_path: str) -> bool:
    """Whether ``swarmevo run NAME`` names a benchmark (built-in, or a TOML file whose
    top level has ``algorithms`` and ``[algorithm.*]`` tables)."""
    if _builtin_name(str(name_or_path)) and not Path(str(name_or_path)).suffix:
        return True
    path = Path(str(name_or_path)).expanduser()
    if path.suffix != ".toml" or not path.is_file():
        return False
    data = read_toml_file(path, str(path))
    return "algorithm" in data and "algorithms" in data and "treatments" not in data


def load_definition(name_or_path: str) -> Definition:
    """A built-in benchmark by name (``benchmark`` is the newest) or a TOML file."""
    text = str(name_or_path)
    builtin = _builtin_name(text) if not Path(text).suffix else None
    if builtin:
        with resources.as_file(_folder().joinpath(f"{builtin}.toml")) as p:
            data = read_toml_file(p, f"built-in benchmark {builtin!r}", what="benchmark")
        source = f"built-in benchmark {builtin!r}"
    else:
        data = read_toml_file(Path(text).expanduser(), text, what="benchmark")
        source = text
    try:
        return Definition.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"{source}: {format_validation_error(err)}") from None


# -- the plan ----------------------------------------------------------------------

@dataclass(frozen=True)
class Job:
    """One experiment of the benchmark: its stage, folder and what it is."""

    stage: str  # preparation | tuning | evaluation
    folder: str  # relative to the benchmark folder
    algorithm: str | None
    size: int
    config: str | None  # the tuning configuration's name
    settings: dict[str, Any]
    experiment: Experiment


@dataclass(frozen=True)
class Plan:
    definition: Definition
    scale: float
    replicates: int
    tuning_replicates: int
    algorithms: tuple[str, ...]
    floors: tuple[str, ...]
    seeds: dict[str, int]
    preparation: Job
    tuning: tuple[Job, ...]
    #: for an estimate only: the algorithms this build cannot run, each with the
    #: reason, sized by a stand-in experiment of the same runs and ticks
    stand_ins: dict[str, str] | None = None

    @property
    def tuned(self) -> tuple[str, ...]:
        return self.algorithms

    def record(self) -> dict[str, Any]:
        d = self.definition
        return {"format": BENCHMARK_FORMAT, "version": BENCHMARK_VERSION,
                "definition": d.model_dump(mode="json"), "scale": self.scale,
                "replicates": self.replicates, "tuning_replicates": self.tuning_replicates,
                "algorithms": list(self.algorithms), "floors": list(self.floors),
                "sizes": list(d.sizes), "seeds": self.seeds, "pairs": d.preparation.pairs,
                "grids": {a: {"keys": d.algorithm[a].grid, "reasons": d.algorithm[a].reasons,
                              "configurations": [j.config for j in self.tuning
                                                 if j.algorithm == a]}
                          for a in self.algorithms}}


def configurations(entry: AlgorithmEntry) -> list[tuple[str, dict[str, Any]]]:
    """The grid's product in key order: (folder name, settings) each."""
    from swarmevo.experiment.sweep import _value_text, check_name

    keys = list(entry.grid)
    out = []
    for vals in itertools.product(*(entry.grid[k] for k in keys)):
        settings = dict(zip(keys, vals, strict=True))
        name = "+".join(f"{k.removeprefix('ea.')}={_value_text(v)}"
                        for k, v in settings.items()) or "defaults"
        check_name(name, "configuration name", "benchmark")
        out.append((name, settings))
    return out


def _tile_relocations(schedule: list[dict], n_robots: int) -> list[dict]:
    """The relocations of the paper's 2 m arena repeated in every tile of the arena
    grown to ``n_robots`` (docs/spec.md §4.1 "Larger swarms"): station ``t * 10 + s``
    of tile ``t`` goes where station ``s`` goes in the paper's arena, scaled to the
    tile; the other entries stay."""
    from swarmevo.arena.config import scaled_arena

    if not any(e.get("kind") == "relocate" for e in schedule):
        return schedule
    arena = scaled_arena(n_robots)
    m = max(1, round(math.sqrt(n_robots / 4)))
    per_tile = 10
    if arena["n_stations"] != per_tile * m * m:
        raise ConfigError(f"benchmark: {n_robots} robots: the relocation layout tiles only "
                          "arenas of 4 k^2 robots (4, 16, 64, ...)")
    tile = arena["width"] / m
    out = [e for e in schedule if e.get("kind") != "relocate"]
    for e in (e for e in schedule if e.get("kind") == "relocate"):
        for j in range(m):
            for i in range(m):
                out.append({**e, "station": (j * m + i) * per_tile + int(e["station"]),
                            "x": i * tile + float(e["x"]) * tile / 2.0,
                            "y": j * tile + float(e["y"]) * tile / 2.0})
    return out


def _experiment(d: Definition, base: dict[str, Any], algorithm: str, size: int,
                settings: dict[str, Any], seed: int, replicates: int, prepared: Path,
                name: str, scale: float, stand_ins: dict[str, str] | None = None
                ) -> Experiment:
    """The experiment of ``algorithm`` at ``size`` robots with ``settings``; with
    ``stand_ins`` (an estimate) an algorithm this build cannot run is replaced by
    the paper's with its defaults (the same runs and ticks), the reason kept there."""
    if stand_ins is not None:
        try:
            return _experiment(d, base, algorithm, size, settings, seed, replicates, prepared,
                               name, scale)
        except ConfigError as err:
            stand_ins.setdefault(algorithm, str(err))
            d = d.model_copy(update={"algorithm": {**d.algorithm, "paper": d.algorithm[
                "paper"] if "paper" in d.algorithm else AlgorithmEntry()}})
            return _experiment(d, base, "paper", size, {}, seed, replicates, prepared, name,
                               scale)
    from swarmevo.experiment.registry import revalidate
    from swarmevo.experiment.scaling import scale_experiment
    from swarmevo.experiment.sweep import current_value, set_key

    entry = d.algorithm[algorithm]
    data = json.loads(json.dumps(base))
    data.update(name=name, seed=seed, replicates=replicates, prepared_dir=str(prepared),
                description=f"benchmark {d.name}: {algorithm} at {size} robots")
    data["arena"] = {**data.get("arena", {}), "scale_to_robots": size}
    start = f"prepared:{entry.network}" if entry.population == "prepared" else "random"
    data["treatments"] = [
        {**t, "algorithm": algorithm, "network": entry.network, "structural": entry.structural,
         "recombination": entry.recombination, "population": start,
         "schedule": _tile_relocations(t.get("schedule", []), size)}
        for t in data["treatments"]]
    for key, value in settings.items():
        if key.startswith("ea.") and current_value(
                json.loads(json.dumps({"ea": _ea_defaults()})), key) is None:
            raise ConfigError(f"benchmark: algorithm {algorithm}: {key!r} is no setting of "
                              "this build's [ea]")
        set_key(data, key, value)
    source = f"benchmark {d.name}, {algorithm} at {size} robots" + (
        f", {name}" if settings else "")
    exp = parse_experiment(data, source)
    if scale != 1.0:
        exp = revalidate(scale_experiment(exp, scale), {}, f"--scale {scale:g}", source)
    return exp


def _ea_defaults() -> dict[str, Any]:
    from swarmevo.algorithms.settings import EASettings

    return EASettings().model_dump(mode="json")


def _base(d: Definition) -> dict[str, Any]:
    from swarmevo.experiment.registry import load_experiment

    exp = load_experiment(d.conditions)
    if exp.preparation is not None or exp.select_prepared:
        raise ConfigError(f"benchmark {d.name}: conditions {d.conditions!r} must be an "
                          "experiment without its own preparation")
    data = exp.model_dump(mode="json", exclude_none=True)
    data.pop("preparation", None)
    data["analysis"] = {"endpoints": []}
    return data


def _unavailable(d: Definition, names: list[str]) -> list[str]:
    from swarmevo.experiment.config import Treatment

    allowed = Treatment.model_fields["algorithm"].annotation.__args__
    return [n for n in names if n not in allowed]


def make_plan(d: Definition, out: Path, scale: float | None = None,
              replicates: int | None = None, algorithms: list[str] | None = None,
              estimate: bool = False) -> Plan:
    """The preparation and tuning experiments of ``d`` (the evaluation's wait for the
    choice: :func:`evaluation_jobs`), every one validated before any work.
    ``estimate``: algorithms this build cannot run are sized by stand-ins
    (:attr:`Plan.stand_ins`) instead of refused."""
    from swarmevo.experiment.registry import load_experiment, revalidate

    scale = d.scale if scale is None else float(scale)
    if not 0.0 < scale <= MAX_SCALE:
        raise ConfigError(f"--scale must be above 0 and at most {MAX_SCALE:g}, got {scale}")
    reps = d.replicates if replicates is None else int(replicates)
    if not 1 <= reps <= MAX_REPLICATES:
        raise ConfigError(f"--replicates must lie in 1..{MAX_REPLICATES}, got {reps}")
    every = list(d.algorithms) + list(d.floors)
    if algorithms is not None:
        unknown = [a for a in algorithms if a not in every]
        if unknown or not algorithms:
            raise ConfigError(f"--algorithms {','.join(algorithms)[:80]}: the benchmark's "
                              f"algorithms are {', '.join(every)}")
    chosen = algorithms if algorithms is not None else every
    missing = _unavailable(d, chosen)
    stand_ins: dict[str, str] | None = {} if estimate else None
    if missing and estimate:
        stand_ins.update({a: f"algorithm {a!r} is not in this build" for a in missing})
    elif missing:
        raise ConfigError(f"benchmark {d.name}: algorithm(s) {', '.join(missing)} not in this "
                          "build (swarmevo.algorithms.registry); leave them out with "
                          f"--algorithms {','.join(a for a in chosen if a not in missing)}")
    tuned = tuple(a for a in d.algorithms if a in chosen)
    floors = tuple(a for a in d.floors if a in chosen)
    seeds = {s: benchmark_seed(d.seed, s) for s in ("preparation", "tuning", "evaluation")}
    if len(set(seeds.values())) != len(seeds):
        raise ConfigError(f"benchmark {d.name}: seed {d.seed} gives two stages one seed")
    out = Path(out).resolve()
    prep = load_experiment(d.preparation.experiment, scale=scale if scale != 1.0 else None)
    # the preparation reads no prepared populations: its prepared_dir names its own
    # folder, not one under the working directory, so a resume from elsewhere is
    # the same experiment
    update = {"seed": seeds["preparation"], "pairs": d.preparation.pairs,
              "prepared_dir": str(out / "prepare")}
    if d.preparation.replicates is not None:
        update["replicates"] = d.preparation.replicates
    prep = revalidate(prep, update,
                      f"preparation.pairs {d.preparation.pairs}", f"benchmark {d.name}")
    preparation = Job("preparation", "prepare", None, prep.arena_config.n_robots, None, {}, prep)
    base = _base(d)
    t_reps = min(d.tuning.replicates, reps)
    tuning = []
    for a in tuned:
        for cname, settings in configurations(d.algorithm[a]):
            exp = _experiment(d, base, a, d.tuning.size, settings, seeds["tuning"], t_reps,
                              out / "prepare", f"tune-{a}", scale, stand_ins)
            tuning.append(Job("tuning", f"tuning/{a}/{cname}", a, d.tuning.size, cname,
                              settings, exp))
    _distinct(d, tuning)
    return Plan(d, scale, reps, t_reps, tuned, floors, seeds, preparation, tuple(tuning),
                stand_ins)


def _effect(exp: Experiment) -> str:
    """What decides an experiment's runs: its resolved settings, with odNEAT's
    maturation as its effective value (docs/spec.md §3.9: below the earliest end
    of a lifetime every maturation runs the same lifetimes)."""
    data = exp.resolved()
    data.pop("name", None)
    data.pop("description", None)
    if any(t.algorithm == "odneat" for t in exp.treatments):
        data["ea"]["odneat"]["maturation"] = exp.ea.odneat_params(
            "H", True, True).effective_maturation()
    return json.dumps(data, sort_keys=True)


def _distinct(d: Definition, tuning: list[Job]) -> None:
    """Refuse a grid two of whose configurations make the same runs: each
    algorithm's tuning budget is its number of configurations."""
    seen: dict[tuple[str | None, str], str | None] = {}
    for job in tuning:
        key = (job.algorithm, _effect(job.experiment))
        if key in seen:
            why = (" (a maturation below the earliest end of a lifetime is that end, "
                   "docs/spec.md §3.9)" if job.algorithm == "odneat" else "")
            raise ConfigError(
                f"benchmark {d.name}: {job.algorithm}'s configurations {seen[key]} and "
                f"{job.config} make the same runs{why}: declare values that differ in effect")
        seen[key] = job.config


def evaluation_jobs(plan: Plan, out: Path, choice: dict[str, Any] | None) -> list[Job]:
    """The evaluation's experiments: each algorithm's chosen settings (``choice``;
    None: its first configuration, for the estimate), floors with their defaults.
    Size by size, the smallest first: a benchmark cut short has whole sizes, every
    algorithm and floor, to report."""
    d = plan.definition
    base = _base(d)
    out = Path(out).resolve()
    jobs = []
    for n in sorted(d.sizes):
        for a in plan.algorithms + plan.floors:
            if a in plan.algorithms:
                settings = (choice["chosen"][a]["settings"] if choice is not None
                            else configurations(d.algorithm[a])[0][1])
            else:
                settings = {}
            exp = _experiment(d, base, a, n, settings, plan.seeds["evaluation"], plan.replicates,
                              out / "prepare", f"{a}-n{n}", plan.scale, plan.stand_ins)
            jobs.append(Job("evaluation", f"evaluation/{a}-n{n}", a, n, None, settings, exp))
    return jobs


# -- the choice --------------------------------------------------------------------

def read_windows(folder: Path):
    """The windows table of a finished tuning folder, checked against its manifest's
    digest (a changed file: one line, :class:`ChangedFileError`)."""
    import pandas as pd

    from swarmevo.experiment.storage import ResultsDir

    rd = ResultsDir(folder)
    if not rd.complete() or not rd.windows.is_file():
        raise ConfigError(f"{folder}: not a finished tuning folder (no complete manifest "
                          "or windows.parquet)")
    digests = rd.digests()
    if digests is not None:
        rd.verify([rd.rel(rd.windows)], digests)
    w = pd.read_parquet(rd.windows, columns=["treatment", "replicate", "tick_first",
                                             "tick_last", "performance"])
    length = w["tick_last"] - w["tick_first"] + 1
    return w[length == length.max()]  # full windows: a run's last may be shorter


def run_means(folder: Path):
    """Per run (treatment, replicate): the mean performance of its full windows."""
    w = read_windows(folder)
    return (w.groupby(["treatment", "replicate"], as_index=False)["performance"].mean()
            .rename(columns={"performance": "run_mean"}))


def tuning_scores(folders: dict[str, Path]):
    """Per configuration (in the given order): the criterion, the mean over conditions
    of the median over replicates of the run's mean window performance, from the
    tuning folders ``folders`` only."""
    import pandas as pd

    rows = []
    for k, (name, folder) in enumerate(folders.items()):
        m = run_means(folder)
        medians = m.groupby("treatment")["run_mean"].median()
        rows.append({"order": k, "configuration": name, "score": float(medians.mean()),
                     "runs": len(m), **{f"median_{t}": float(v) for t, v in medians.items()}})
    return pd.DataFrame(rows)


def choose(folders: dict[str, Path]) -> tuple[str, Any]:
    """The configuration with the highest score (ties: the first in grid order)."""
    scores = tuning_scores(folders)
    best = scores.sort_values(["score", "order"], ascending=[False, True],
                              kind="stable").iloc[0]
    return str(best["configuration"]), scores


def _write_choice(plan: Plan, out: Path) -> dict[str, Any]:
    from swarmevo.experiment.storage import atomic_write_json

    chosen: dict[str, Any] = {}
    table = []
    for a in plan.algorithms:
        jobs = [j for j in plan.tuning if j.algorithm == a]
        folders = {j.config: out / j.folder for j in jobs}
        name, scores = choose(folders)
        job = next(j for j in jobs if j.config == name)
        chosen[a] = {"configuration": name, "settings": job.settings,
                     "score": float(scores.loc[scores["configuration"] == name, "score"].iloc[0])}
        for r in scores.to_dict("records"):
            table.append({"algorithm": a, **r, "chosen": r["configuration"] == name,
                          "settings": next(j.settings for j in jobs if j.config ==
                                           r["configuration"]),
                          "folder": next(j.folder for j in jobs if j.config ==
                                         r["configuration"])})
    record = {"format": "swarmevo-benchmark-choice", "version": 1,
              "criterion": plan.definition.tuning.criterion, "seed": plan.seeds["tuning"],
              "size": plan.definition.tuning.size, "replicates": plan.tuning_replicates,
              "read": sorted({r["folder"] for r in table}), "chosen": chosen,
              "configurations": table}
    path = out / "tuning" / "choice.json"
    record = json.loads(json.dumps(record))
    if path.exists():
        try:
            old = json.loads(path.read_text("utf-8"))
            old_chosen, old_table = dict(old["chosen"]), list(old["configurations"])
        except (OSError, ValueError, RecursionError, KeyError, TypeError):
            raise OutputDirError(f"{path} is damaged: delete it to choose again (from the "
                                 "tuning folders)") from None
        same = {k: old.get(k) for k in ("criterion", "seed", "size", "replicates")} == \
            {k: record[k] for k in ("criterion", "seed", "size", "replicates")}
        mine = [r for r in old_table if r.get("algorithm") in chosen]
        if not same or any(old_chosen.get(a, c) != c for a, c in record["chosen"].items()) \
                or any(r not in record["configurations"] for r in mine):
            raise OutputDirError(f"{path} differs from what the tuning folders give (damaged, "
                                 "or another tuning): delete it to choose again")
        # a later call with more algorithms (--algorithms) adds their choice
        record["chosen"] = {**old_chosen, **record["chosen"]}
        record["configurations"] = [r for r in old_table if r.get("algorithm") not in chosen] \
            + record["configurations"]
        record["read"] = sorted({r["folder"] for r in record["configurations"]})
        if record == old:
            return old
    atomic_write_json(path, record)
    return record


# -- running -----------------------------------------------------------------------

def _claim(out: Path, plan: Plan) -> None:
    from swarmevo.experiment.storage import atomic_write_json

    path = out / "benchmark.json"
    record = json.loads(json.dumps(plan.record()))
    if path.exists():
        try:
            old = json.loads(path.read_text("utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not a benchmark record")
        except (OSError, ValueError, RecursionError):
            raise OutputDirError(f"{path} is damaged: delete it (the experiments' folders are "
                                 "kept and resume)") from None
        keys = ("definition", "scale", "replicates", "tuning_replicates", "seeds")
        if {k: old.get(k) for k in keys} != {k: record[k] for k in keys}:
            raise OutputDirError(f"{out} holds another benchmark (or other --scale/--replicates)"
                                 ": use another --out")
        # a later call may add algorithms (--algorithms): the record lists all of them
        for k in ("algorithms", "floors"):
            record[k] = [a for a in list(plan.definition.algorithms) +
                         list(plan.definition.floors)
                         if a in set(old.get(k, [])) | set(record[k])]
        record["grids"] = {**old.get("grids", {}), **record["grids"]}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, record)


def run_benchmark(d: Definition, out: Path, scale: float | None = None,
                  replicates: int | None = None, algorithms: list[str] | None = None,
                  workers: int | None = None, quiet: bool = False,
                  checkpoint_seconds: float | None = None,
                  say: Callable[[str], None] = print) -> Path:
    """Run (or resume) the benchmark into ``out``: prepare, tune, choose, evaluate."""
    from swarmevo.experiment.runner import claim_output, run_experiment
    from swarmevo.experiment.storage import ResultsDir

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{out} exists and is not a folder")
    plan = make_plan(d, out, scale, replicates, algorithms)
    evaluation_jobs(plan, out, None)  # every evaluation experiment valid before any work
    _claim(out, plan)
    total = 1 + len(plan.tuning) + len(plan.algorithms + plan.floors) * len(d.sizes)
    step = 0

    def run(job: Job) -> None:
        nonlocal step
        step += 1
        folder = out / job.folder
        done = ResultsDir(folder).complete() if folder.exists() else False
        what = f"{job.algorithm} at {job.size} robots" if job.algorithm else "preparation"
        extra = f", {job.config}" if job.config else ""
        if done:  # finished, and of this very experiment (a changed grid or choice is not)
            claim_output(ResultsDir(folder), job.experiment)
        say(f"benchmark {d.name}: {step}/{total} {job.stage}: {what}{extra}"
            + (" (finished)" if done else ""))
        if not done:
            run_experiment(job.experiment, folder, workers=workers, quiet=quiet,
                           checkpoint_seconds=checkpoint_seconds)

    run(plan.preparation)
    for job in plan.tuning:
        run(job)
    choice = _write_choice(plan, out)
    for a in plan.algorithms:
        c = choice["chosen"][a]
        say(f"benchmark {d.name}: chosen for {a}: {c['configuration']} "
            f"(score {c['score']:.1f})")
    for job in evaluation_jobs(plan, out, choice):
        run(job)
    return out


# -- the estimate ------------------------------------------------------------------

def _cost(d: Definition, n: int) -> float | None:
    """Microseconds per robot-tick at ``n`` robots: the definition's, linear between
    its sizes (the nearest beyond them); None without costs."""
    known = sorted((int(k), v) for k, v in d.costs.items())
    if not known:
        return None
    for (n0, c0), (n1, c1) in itertools.pairwise(known):
        if n0 <= n <= n1:
            return c0 + (c1 - c0) * (n - n0) / (n1 - n0)
    return known[0][1] if n < known[0][0] else known[-1][1]


def estimate_benchmark(plan: Plan, out: Path, workers: int | None = None) -> dict[str, Any]:
    """Runs, robot-ticks and (with the definition's costs) the expected hours of each
    stage: core-seconds shared over ``workers`` (default: all cores); experiments
    already finished in ``out`` are not counted."""
    from swarmevo.experiment.storage import ResultsDir

    workers = int(workers) if workers else (os.cpu_count() or 1)
    d = plan.definition
    jobs = [plan.preparation, *plan.tuning, *evaluation_jobs(plan, out, None)]
    stages: dict[str, dict[str, Any]] = {}
    for j in jobs:
        exp = j.experiment
        runs = exp.n_runs
        n = exp.arena_config.n_robots
        robot_ticks = exp.arena_ticks * n
        cost = _cost(d, n)
        done = (Path(out) / j.folder).exists() and ResultsDir(Path(out) / j.folder).complete()
        s = stages.setdefault(j.stage, {"stage": j.stage, "experiments": 0, "runs": 0,
                                        "robot_ticks": 0, "core_seconds": 0.0, "finished": 0})
        s["experiments"] += 1
        s["runs"] += runs
        s["robot_ticks"] += robot_ticks
        s["finished"] += done
        if cost is not None and not done:
            s["core_seconds"] += robot_ticks * cost * 1e-6
    rows = list(stages.values())
    total_core = sum(r["core_seconds"] for r in rows)
    return {"name": d.name, "scale": plan.scale, "ticks": plan.tuning[0].experiment.ticks
            if plan.tuning else jobs[-1].experiment.ticks,
            "replicates": plan.replicates, "tuning_replicates": plan.tuning_replicates,
            "sizes": list(d.sizes), "algorithms": list(plan.algorithms),
            "floors": list(plan.floors), "seeds": plan.seeds, "workers": workers,
            "stages": rows, "runs": sum(r["runs"] for r in rows),
            "robot_ticks": sum(r["robot_ticks"] for r in rows),
            "costs_us_per_robot_tick": d.costs or None, "stand_ins": plan.stand_ins or {},
            "expected_hours": total_core / workers / 3600 if d.costs else None}


def format_plan(est: dict[str, Any]) -> str:
    lines = [f"benchmark {est['name']}: scale {est['scale']:g} ({est['ticks']:,} ticks per run), "
             f"sizes {', '.join(map(str, est['sizes']))}, {est['replicates']} replicates "
             f"(tuning {est['tuning_replicates']}), algorithms {', '.join(est['algorithms'])}"
             + (f", floors {', '.join(est['floors'])}" if est["floors"] else ""),
             "seeds: " + ", ".join(f"{k} {v}" for k, v in est["seeds"].items()),
             f"  {'stage':<12}{'experiments':>12}{'finished':>10}{'runs':>8}"
             f"{'robot-ticks':>18}{'core-hours':>12}"]
    for s in est["stages"]:
        lines.append(f"  {s['stage']:<12}{s['experiments']:>12}{s['finished']:>10}"
                     f"{s['runs']:>8}{s['robot_ticks']:>18,}{s['core_seconds'] / 3600:>12.2f}")
    if est["expected_hours"] is not None:
        h = est["expected_hours"]
        took = f"{h:.1f} h" if h >= 1 else f"{h * 60:.1f} min"
        lines.append(f"expected: about {took} on {est['workers']} "
                     "worker(s), from the definition's costs per robot-tick "
                     + ", ".join(f"{k} robots {v:g} us" for k, v in
                                 est["costs_us_per_robot_tick"].items()))
    for a, why in est.get("stand_ins", {}).items():
        lines.append(f"not runnable in this build, sized by a stand-in: {a}: {why}")
    return "\n".join(lines)
