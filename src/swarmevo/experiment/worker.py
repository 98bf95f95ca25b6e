"""One batch of runs: a compiled ArenaBatch, one Island per robot (docs/spec.md §3-§5).

The loop, for a batch whose runs all have the same length and evaluation period:

1. at the start of an evaluation period every island makes its offspring
   (every robot's evaluations are aligned, docs/spec.md §4.2);
2. the kernel runs in chunks that end at evaluation and window boundaries, so
   windows of any size are exact (a window's performance is the points all
   stations dispensed in it, docs/spec.md §4.7);
3. at the end of the period the migration encounters of the period are applied
   to the islands in tick order, then every island gets ``report(score)``
   (design.md "Migration encounters"): steps 1 and 3 are
   :mod:`swarmevo.experiment.cycle`, which the PettingZoo driver runs too;
4. between periods, when ``checkpoint_seconds`` have passed (or a stop was
   asked for), everything is saved: islands (with their generators), the arena
   state, counters and the rows so far. A restored batch continues exactly.
   Checkpoints are data only (``storage.write_checkpoint``: JSON and arrays,
   never a pickle) and carry fingerprints of the experiment and the batch, so
   one copied in from another experiment, seed or batch is refused.

A last, partial evaluation (run length not a multiple of the period) counts in
the windows but is not reported to the islands: it was not a full evaluation.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swarmevo.errors import ConfigError, OutputDirError
from swarmevo.experiment.config import Experiment, Treatment, without_added_defaults
from swarmevo.experiment.cycle import Rows, end_period, next_offspring
from swarmevo.experiment.plan import ARENA, HIDDEN_IDS, ISLAND, POPULATION, BatchSpec, RunSpec
from swarmevo.experiment.populations import Populations, islands_to_dict, read_populations
from swarmevo.experiment.storage import (
    EVALUATION_DTYPES,
    LINEAGE_DTYPES,
    LIST,
    MIGRATION_DTYPES,
    TABLES,
    WINDOW_DTYPES,
    CheckpointError,
    ResultsDir,
    fingerprint,
    frame,
    read_checkpoint,
    write_checkpoint,
)
from swarmevo.io import GenomeFormatError

ProgressFn = Callable[[str, int], None]  # (batch_id, ticks done in this batch)


def island_params(exp: Experiment, t: Treatment):
    """The island settings of one treatment (docs/spec.md §3)."""
    return exp.ea.island_params(t.network, t.structural, t.recombination)


def arena_schedule(t: Treatment) -> list:
    """The treatment's schedule, as the arena takes it (one entry type, docs/spec.md §4.5)."""
    return list(t.schedule)


def _start_path(exp: Experiment, t: Treatment, prepared_root: Path | None, replicate: int,
                cache: dict) -> Path:
    if not t.population.startswith("prepared:"):
        return Path(t.population)
    from swarmevo.experiment.populations import prepared_pairs, prepared_path

    root = prepared_root or Path(exp.prepared_dir)
    if ("pairs", root) not in cache:
        cache[("pairs", root)] = prepared_pairs(root)
    # replicate r starts from pair r mod K (docs/spec.md §5.1)
    return prepared_path(root, t.network, replicate % cache[("pairs", root)])


def starting_populations(exp: Experiment, t: Treatment, prepared_root: Path | None,
                         cache: dict, replicate: int = 0) -> Populations | None:
    """None for random populations, else the islands replicate ``replicate`` starts
    from (docs/spec.md §5.1, several prepared pairs)."""
    if t.population == "random":
        return None
    path = _start_path(exp, t, prepared_root, replicate, cache)
    if path not in cache:
        cache[path] = read_populations(path, f"treatment {t.name}",
                                       exp.ea.link_pairs == "parallel")
    return cache[path]


def starting_desired(exp: Experiment, t: Treatment, prepared_root: Path | None, cache: dict,
                     replicate: int = 0) -> list | None:
    """Per island the desired mate similarities of the starting population
    (``ea.mate_similarity = "per_genome"``, docs/spec.md §6.3), None where it has none."""
    if t.population == "random" or not exp.ea.mate_similarity == "per_genome":
        return None
    from swarmevo.experiment.populations import read_desired

    path = _start_path(exp, t, prepared_root, replicate, cache)
    if ("desired", path) not in cache:
        cache[("desired", path)] = read_desired(path, f"treatment {t.name}")
    return cache[("desired", path)]


def check_populations(exp: Experiment, prepared_root: Path | None) -> None:
    """Read every starting population once and check it fits (before any work starts)."""
    cache: dict = {}
    for t in exp.treatments:
        for r in range(exp.runs_per_treatment if t.population.startswith("prepared:") else 1):
            start = starting_populations(exp, t, prepared_root, cache, r)
            for genomes, _ in start or ():
                _check_start(exp, t, genomes)


def _check_start(exp: Experiment, t: Treatment, genomes: list) -> None:
    if len(genomes) != exp.ea.mu:
        raise ConfigError(f"treatment {t.name}: starting population has {len(genomes)} "
                          f"genomes but ea.mu is {exp.ea.mu}")
    if t.network == "P" and any(g.n_nodes for g in genomes):
        raise ConfigError(f"treatment {t.name}: network P but the starting population "
                          "has hidden neurons")


def build_islands(exp: Experiment, t: Treatment, spec: RunSpec, n_robots: int,
                  start: Populations | None, desired: list | None = None) -> list:
    """One robot per arena robot, of the treatment's algorithm (swarmevo.algorithms.registry):
    robot ``r`` starts from island ``r`` of ``start`` (round-robin) or random genomes.
    The paper's readings (docs/spec.md §6.3): with ``ea.initial_hidden_ids = "shared"``
    the random H genomes of the run use one set of ids, drawn from the run's own
    ``HIDDEN_IDS`` stream (the other streams are untouched); ``desired``: per island
    of ``start`` its members' desired mate similarities (``mate_similarity = "per_genome"``)."""
    from swarmevo.algorithms.island import shared_hidden_ids
    from swarmevo.algorithms.registry import make_robot, start_island

    ids = None
    if exp.ea.initial_hidden_ids == "shared" and start is None and t.network == "H":
        ids = shared_hidden_ids(island_params(exp, t), spec.rng(exp.seed, HIDDEN_IDS),
                                exp.ea.initial_hidden)
    robots = []
    for r in range(n_robots):
        given = None
        if start is not None:
            given = start[start_island(r, len(start))]
            _check_start(exp, t, given[0])
        m = None if desired is None else desired[start_island(r, len(desired))]
        robots.append(make_robot(t.algorithm, exp.ea, t.network, t.structural, t.recombination,
                                 spec.rng(exp.seed, POPULATION, r),
                                 spec.rng(exp.seed, ISLAND, r), given, hidden_ids=ids,
                                 desired=m))
    return robots


def check_checkpoints(exp: Experiment, batches: list[BatchSpec], results: ResultsDir,
                      prepared_root: Path | None) -> None:
    """Restore, and so check (docs/spec.md §5.6), the checkpoint of every batch that
    has one, before any batch runs: a crafted checkpoint stops the whole run with
    one line, not after other batches ran."""
    for b in batches:
        if results.checkpoint(b.batch_id).exists():
            BatchRunner(exp, b, results, prepared_root)


#: the rows of one run so far (swarmevo.experiment.cycle.Rows)
_Rows = Rows


# the entries of a batch checkpoint's document (BatchRunner.checkpoint)
_DOCUMENT = {"tick", "arena", "islands", "rows", "window_start", "window_dispensed"}
# checkpoint part name -> (attribute of _Rows, dtypes)
_PARTS = {"windows": ("windows", WINDOW_DTYPES), "evals": ("evals", EVALUATION_DTYPES),
          "lineage": ("lineage", LINEAGE_DTYPES), "migrations": ("migrations", MIGRATION_DTYPES)}
_OFFSETS = "@offsets"  # a LIST column is saved as its values and their row offsets


def _column(values: list, dtype: str) -> np.ndarray:
    return np.array(values, dtype=str if dtype == "object" else dtype)


def _columns(rows: dict, dtypes: dict) -> dict:
    out = {}
    for k, t in dtypes.items():
        if t == LIST:
            out[k] = np.array([v for x in rows[k] for v in x], np.int64)
            out[k + _OFFSETS] = np.cumsum([0] + [len(x) for x in rows[k]], dtype=np.int64)
        else:
            out[k] = _column(rows[k], t)
    return out


def _rows_to_arrays(rows: _Rows) -> dict:
    return {part: _columns(getattr(rows, attr), dtypes)
            for part, (attr, dtypes) in _PARTS.items()}


def _list(value, what: str) -> list:
    if not isinstance(value, list):
        raise CheckpointError(f"{what} is not a list")
    return value


def _list_column(cols: dict, k: str, what: str) -> list:
    a, off = cols[k], cols[k + _OFFSETS]
    for x in (a, off):
        if not isinstance(x, np.ndarray) or x.ndim != 1 or (x.size and x.dtype != np.int64):
            raise CheckpointError(f"result column {what} is not a list column of int64")
    if off.size == 0 or off[0] != 0 or off[-1] != a.size or bool((np.diff(off) < 0).any()):
        raise CheckpointError(f"result column {what} has inconsistent offsets")
    flat, bounds = a.tolist(), off.tolist()
    return [flat[i:j] for i, j in zip(bounds[:-1], bounds[1:], strict=True)]


def _rows_from_arrays(d) -> _Rows:
    out = _Rows()
    for part, (attr, dtypes) in _PARTS.items():
        cols, target = d[part], getattr(out, attr)
        lengths = set()
        for k, t in dtypes.items():
            if t == LIST:
                target[k] = _list_column(cols, k, f"{part}.{k}")
                lengths.add(len(target[k]))
                continue
            a = cols[k]
            if not isinstance(a, np.ndarray) or a.ndim != 1 or (
                    a.size and a.dtype.kind != ("U" if t == "object" else np.dtype(t).kind)):
                raise CheckpointError(f"result column {part}.{k} is not a column of {t}")
            lengths.add(len(a))
            target[k] = a.tolist()
        if len(lengths) > 1:
            raise CheckpointError(f"result columns of {part} differ in length")
    return out


class BatchRunner:
    """Runs (or resumes) one batch; see the module docstring."""

    def __init__(self, exp: Experiment, batch: BatchSpec, results: ResultsDir,
                 prepared_root: Path | None = None) -> None:
        self.exp, self.batch, self.results = exp, batch, results
        self.ckpt_path = results.checkpoint(batch.batch_id)
        treatments = {t.name: t for t in exp.treatments}
        self.treatments = [treatments[r.treatment] for r in batch.runs]
        from swarmevo.algorithms.registry import entry

        #: each run's exchange rule (swarmevo.algorithms.registry)
        self._rules = [entry(t.algorithm).exchange for t in self.treatments]
        periods = sorted({exp.period(t) for t in self.treatments})
        if len(periods) > 1:
            raise OutputDirError(
                f"batch {batch.batch_id} holds runs of evaluation periods "
                f"{', '.join(map(str, periods))}; a batch runs one period (its plan was made "
                "before the periods became each algorithm's own): use another --out")
        #: the evaluation period of every run of the batch (docs/spec.md §3.8)
        self.period = periods[0]
        #: per run, the ticks of a period before its robots broadcast and count
        #: their score (MONEE's egg phase, docs/spec.md §3.6; 0 for the others)
        self._egg = [exp.ea.monee.egg_ticks if t.algorithm == "monee" else 0
                     for t in self.treatments]
        #: per run, the broadcast range in m (0: the run does not broadcast)
        body = 2.0 * exp.arena_config.robot_radius
        self._ranges = [body * (exp.ea.medea.range if t.algorithm == "medea"
                                else exp.ea.monee.range) if rule == "broadcast" else 0.0
                        for t, rule in zip(self.treatments, self._rules, strict=True)]
        self._broadcasting = any(r > 0.0 for r in self._ranges)
        self._egg_scores = 0
        if self.ckpt_path.exists():
            self._restore(prepared_root)
        else:
            self._fresh(prepared_root)

    def _fresh(self, prepared_root: Path | None) -> None:
        from swarmevo.arena.batch import ArenaBatch

        exp, runs = self.exp, self.batch.runs
        config = exp.arena_config
        self.arena = ArenaBatch(config, [r.seed(exp.seed, ARENA) for r in runs],
                                [arena_schedule(t) for t in self.treatments])
        cache: dict = {}
        self.islands = [
            build_islands(exp, t, r, config.n_robots,
                          starting_populations(exp, t, prepared_root, cache, r.replicate),
                          starting_desired(exp, t, prepared_root, cache, r.replicate))
            for r, t in zip(runs, self.treatments, strict=True)]
        self.rows = [_Rows() for _ in runs]
        for spec, run, rows in zip(runs, self.islands, self.rows, strict=True):
            rows.founders(spec, run)
        self.window_start = 0
        self.window_dispensed = np.zeros(len(runs), np.int64)

    def _fingerprints(self) -> dict[str, str]:
        """SHA-256 of the resolved experiment (a reworded description is the same
        experiment, as for the results folder; settings added later count only
        where they differ from the old behaviour, so older checkpoints resume) and
        of the batch."""
        resolved = without_added_defaults(self.exp.resolved())
        return {"experiment": fingerprint({**resolved, "description": ""}),
                "batch": fingerprint(self.batch.to_dict())}

    def _restore(self, prepared_root: Path | None) -> None:
        """Continue from the checkpoint, after checking every value in it against
        the experiment (:mod:`swarmevo.experiment.validate`, docs/spec.md §5.6):
        nothing compiled reads it before."""
        path = self.ckpt_path
        try:
            self._load_checked(read_checkpoint(path, self._fingerprints()), prepared_root)
        except (CheckpointError, GenomeFormatError, KeyError, TypeError, ValueError,
                IndexError, AttributeError, OverflowError) as err:
            reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
            if not isinstance(err, CheckpointError | GenomeFormatError):
                reason = f"{type(err).__name__}: {reason}"
            raise OutputDirError(
                f"checkpoint {path} cannot be used ({reason}); delete it to redo that "
                "batch from its start") from None

    def _load_checked(self, ck: dict, prepared_root: Path | None) -> None:
        from swarmevo.arena.batch import ArenaBatch
        from swarmevo.experiment import validate as V
        from swarmevo.io import robot_state_from_dict

        exp, runs = self.exp, self.batch.runs
        n, R = len(runs), exp.arena_config.n_robots
        if set(ck) != _DOCUMENT:
            raise CheckpointError("its document has other entries than a batch checkpoint")
        tick = V.check_tick(ck["tick"], exp, self.period)
        islands, rows = ck["islands"], ck["rows"]
        if not (isinstance(islands, list) and isinstance(rows, list)
                and len(islands) == len(rows) == n):
            raise CheckpointError(f"does not hold {n} runs")
        cache: dict = {}
        # each run against its own start: replicate r starts from pair r mod pairs
        starts = [starting_populations(exp, t, prepared_root, cache, r.replicate)
                  for r, t in zip(runs, self.treatments, strict=True)]
        limits = [V.run_limits(exp, t, start, tick)
                  for t, start in zip(self.treatments, starts, strict=True)]
        fresh = ArenaBatch(exp.arena_config, [r.seed(exp.seed, ARENA) for r in runs],
                           [arena_schedule(t) for t in self.treatments]).state_dict()
        self.arena = ArenaBatch.from_state_dict(V.check_arena(ck["arena"], fresh, exp, tick,
                                                              limits))
        self.islands = []
        for a, (spec, t, start, run) in enumerate(zip(runs, self.treatments, starts, islands,
                                                      strict=True)):
            run = _list(run, "islands")
            if len(run) != R:
                raise CheckpointError(f"does not hold {R} islands per run")
            restored = [robot_state_from_dict(d, f"run {a} island {r}")
                        for r, d in enumerate(run)]
            serials = [V.robot_next_serial(x) for x in restored]
            desired = starting_desired(exp, t, prepared_root, cache, spec.replicate)
            for r, (robot, ref) in enumerate(zip(
                    restored, build_islands(exp, t, spec, R, start, desired), strict=True)):
                V.check_robot(robot, ref, limits[a], serials, r, f"run {a} island {r}")
            self.islands.append(restored)
        dispensed = self.arena.dispensed
        self.window_start, self.window_dispensed = V.check_windows(
            ck["window_start"], ck["window_dispensed"], dispensed, exp, tick)
        self.rows = [_rows_from_arrays(r) for r in rows]
        for a, (spec, t, run_rows, run) in enumerate(zip(runs, self.treatments, self.rows,
                                                         self.islands, strict=True)):
            V.check_rows(run_rows.tables(), spec, exp, t.algorithm, limits[a], R, exp.ea.mu,
                         [V.robot_next_serial(x) for x in run], int(dispensed[a]),
                         int(self.window_dispensed[a]))

    def checkpoint(self) -> None:
        from swarmevo.io import robot_state_to_dict

        write_checkpoint(self.ckpt_path, {
            "tick": self.arena.tick, "arena": self.arena.state_dict(),
            "islands": [[robot_state_to_dict(isl) for isl in run] for run in self.islands],
            "rows": [_rows_to_arrays(r) for r in self.rows],
            "window_start": int(self.window_start),
            "window_dispensed": np.asarray(self.window_dispensed, np.int64)},
            self._fingerprints())

    @property
    def tick(self) -> int:
        return self.arena.tick

    # ------------------------------------------------------------------ the loop
    def run(self, should_stop: Callable[[], bool] = lambda: False,
            progress: ProgressFn | None = None, checkpoint_seconds: float = 180.0) -> bool:
        """Run to the end (True, results written) or until ``should_stop()`` (False,
        checkpoint written). ``should_stop`` is asked between evaluation periods."""
        exp, arena = self.exp, self.arena
        E, W, T = self.period, exp.window_ticks, exp.ticks
        last_ckpt = time.monotonic()
        if progress is not None:
            progress(self.batch.batch_id, arena.tick)  # the baseline (0 or the checkpoint's)
        while arena.tick < T:
            t0 = arena.tick
            t_end = min((t0 // E + 1) * E, T)
            full = t_end - t0 == E
            active = [next_offspring(run) for run in self.islands] if full else None
            if active is not None:
                arena.set_genomes(active, exp.ea.output_bias)
            self._start_contacts(0)
            eggs = sorted({t0 + e for e in self._egg if 0 < e < E})
            encounters = []
            while arena.tick < t_end:
                stop = min([t_end, (arena.tick // W + 1) * W]
                           + [e for e in eggs if e > arena.tick])
                encounters.append(arena.run(stop - arena.tick))
                if arena.tick % W == 0 or arena.tick == T:
                    self._close_window()
                if arena.tick in eggs:
                    self._start_contacts(arena.tick - t0)
            if active is not None:
                self._finish_evaluation(t0, active, encounters)
            arena.reset_scores()
            if progress is not None:
                progress(self.batch.batch_id, arena.tick)
            if arena.tick < T:
                stopping = should_stop()
                if stopping or time.monotonic() - last_ckpt >= checkpoint_seconds:
                    self.checkpoint()
                    last_ckpt = time.monotonic()
                if stopping:
                    return False
        self._write_results()
        return True

    def _close_window(self) -> None:
        t = self.arena.tick
        dispensed = self.arena.dispensed
        k = self.window_start // self.exp.window_ticks
        for a, (spec, rows) in enumerate(zip(self.batch.runs, self.rows, strict=True)):
            w = rows.windows
            w["treatment"].append(spec.treatment)
            w["replicate"].append(spec.replicate)
            w["window"].append(k)
            w["tick_first"].append(self.window_start)
            w["tick_last"].append(t - 1)
            w["performance"].append(int(dispensed[a] - self.window_dispensed[a]))
        self.window_start = t
        self.window_dispensed = dispensed

    # -- the exchange step: each algorithm's own rule (docs/spec.md §3.8) ----------
    def _start_contacts(self, elapsed: int) -> None:
        """At ``elapsed`` ticks into a period: the broadcasting runs whose robots
        send from now on (mEDEA from the start, MONEE after its egg phase) record
        their contacts; at the start the record is emptied and each run's score
        at its egg's end is noted (the egg's points count for no robot)."""
        if not self._broadcasting:
            return
        if elapsed == 0:
            self.arena.take_contacts()
            self._egg_scores = np.zeros_like(self.arena.scores)
        else:
            scores = self.arena.scores
            for a, egg in enumerate(self._egg):
                if egg == elapsed:
                    self._egg_scores[a] = scores[a]
        self.arena.set_contact_ranges([r if egg <= elapsed else 0.0
                                       for r, egg in zip(self._ranges, self._egg,
                                                         strict=True)])

    def _lifetime_scores(self) -> np.ndarray:
        """Each robot's score of the period, less what it scored in an egg phase."""
        return self.arena.scores - self._egg_scores

    def _finish_evaluation(self, t0: int, active, encounters) -> None:
        """The end of a period for every run (:func:`swarmevo.experiment.cycle.end_period`):
        each run's encounters in tick order (and, for mEDEA/MONEE, whom each robot
        heard: the kernel's contact bits), then its reports and rows."""
        per_run: list[list] = [[] for _ in self.islands]
        for enc in encounters:
            for a, i, j, tick in zip(enc.arena.tolist(), enc.robot_a.tolist(),
                                     enc.robot_b.tolist(), enc.tick.tolist(), strict=True):
                per_run[a].append((tick, i, j))
        heard = self.arena.take_contacts() if self._broadcasting else None
        scores = self._lifetime_scores()
        t_end = t0 + self.period
        timing = self.exp.ea.migration_timing
        for a, (spec, t, run) in enumerate(zip(self.batch.runs, self.treatments, self.islands,
                                               strict=True)):
            end_period(t.algorithm, run, spec, self.rows[a], t0, t_end, active[a], scores[a],
                       per_run[a], timing, heard=None if heard is None else heard[a])

    def _write_results(self) -> None:
        for spec, t, rows, run in zip(self.batch.runs, self.treatments, self.rows, self.islands,
                                      strict=True):
            meta = {"experiment": self.exp.name, "treatment": spec.treatment,
                    "replicate": spec.replicate, "network": t.network, "tick": self.arena.tick}
            tables = rows.tables()
            self.results.write_run(spec.treatment, spec.replicate,
                                   {k: frame(tables[k], dtypes) for k, dtypes in TABLES.items()},
                                   islands_to_dict(run, meta))
