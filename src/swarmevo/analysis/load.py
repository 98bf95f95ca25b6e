"""Read a results directory: the resolved config and the Parquet tables.

The shapes are fixed in ``docs/design.md`` ("Results"); the measure is the
points dispensed per window of ``window_ticks`` (docs/spec.md §4 "Performance
measure", docs/spec.md §5). Everything the analysis needs about treatments, factors,
schedules and endpoints comes from the resolved ``experiment.toml``, never
from treatment names, so any experiment file can be reported.

Problems that still allow a report (missing windows, a missing evaluations
file, treatments without data) are collected as plain-text warnings in
``Results.warnings``; the report prints them and re-raises them as
``AnalysisWarning``. Problems that do not (no config, no windows file, missing
columns) raise ``ResultsError``.

Before anything is read, every file the report may read is checked against the
SHA-256 its folder's manifest (and compaction record) lists (docs/design.md
"Results"): a file that differs yet reads as its kind (an edit, not damage), or
that no record lists, is a :class:`~swarmevo.experiment.storage.ChangedFileError`
naming it; a damaged one is handled as above. A folder
whose records list no digests (written before they existed, as the folders of
``docs/results``) is read with a warning that nothing was verified.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from swarmevo.errors import UsageError
from swarmevo.experiment.config import read_toml_file
from swarmevo.experiment.storage import TABLES, ChangedFileError, ResultsDir

WINDOW_COLUMNS = ("treatment", "replicate", "window", "tick_first", "tick_last", "performance")
EVALUATION_COLUMNS = (
    "treatment", "replicate", "robot", "tick", "score", "genome_size", "hidden",
    "recombinant", "mate_similarity", "migrations",
)


class ResultsError(UsageError):
    """The results directory cannot be analysed (the message says why; a usage error)."""


class AnalysisWarning(UserWarning):
    """Something in the results limits the analysis, but a report is still made."""


@dataclass(frozen=True)
class ChangePoint:
    """A schedule event (docs/spec.md §4.5): ``start == end`` for an instant change."""

    start: int
    end: int
    mode: str


@dataclass(frozen=True)
class Treatment:
    """A treatment's factors and schedule, from ``[[treatments]]``."""

    name: str
    network: str
    structural: bool
    recombination: bool
    change_points: tuple[ChangePoint, ...] = ()
    algorithm: str = "paper"  # docs/spec.md §3.8 (older folders: the paper's)

    @property
    def factors(self) -> tuple[str, bool, bool]:
        return (self.network, self.structural, self.recombination)


@dataclass(frozen=True)
class Endpoint:
    """An endpoint window: the last full window ending at or before ``tick``."""

    tick: int
    window: int
    treatments: tuple[str, ...]

    @property
    def label(self) -> str:
        return format_ticks(self.tick)


@dataclass
class Results:
    """One results directory, read and checked."""

    directory: Path
    config: dict
    name: str
    ticks: int
    window_ticks: int
    replicates: int
    scale: float
    treatments: list[Treatment]
    endpoints: list[Endpoint]
    windows: pd.DataFrame  # full windows only, of configured treatments
    evaluations: pd.DataFrame | None
    warnings: list[str] = field(default_factory=list)
    #: the SHA-256 of every file the folder's records list (None: none listed)
    digests: dict[str, str] | None = None

    def treatment(self, name: str) -> Treatment:
        return next(t for t in self.treatments if t.name == name)


def format_ticks(tick: int) -> str:
    """Short tick label: 3000000 -> '3M', 30000 -> '30k', 2500 -> '2.5k'."""
    for unit, size in (("M", 1_000_000), ("k", 1_000)):
        if tick >= size:
            return f"{tick / size:g}{unit}"
    return str(tick)


def _change_points(schedule: list[dict]) -> tuple[ChangePoint, ...]:
    """Ticks where any mode changes or a station moves (mode ``"relocate"``); the
    tick-0 entries only set the start."""
    points = []
    for entry in schedule or []:
        kind = entry.get("kind", "change")
        if kind == "gradual":
            points.append(ChangePoint(int(entry["start"]), int(entry["end"]), str(entry["mode"])))
        elif kind == "cycle":
            modes = list(entry["modes"])
            start, period = int(entry["start"]), int(entry["period"])
            for k in range((int(entry["end"]) - start) // period + 1):
                tick = start + k * period
                if tick > 0:
                    points.append(ChangePoint(tick, tick, str(modes[k % len(modes)])))
        elif int(entry.get("tick", 0)) > 0:
            mode = "relocate" if kind == "relocate" else str(entry["mode"])
            points.append(ChangePoint(int(entry["tick"]), int(entry["tick"]), mode))
    return tuple(sorted(set(points), key=lambda c: (c.start, c.end, c.mode)))


def _treatments(config: dict) -> list[Treatment]:
    out = []
    for t in config.get("treatments", []):
        try:
            out.append(Treatment(
                name=str(t["name"]), network=str(t["network"]).upper(),
                structural=bool(t["structural"]), recombination=bool(t["recombination"]),
                change_points=_change_points(t.get("schedule", [])),
                algorithm=str(t.get("algorithm", "paper")),
            ))
        except KeyError as err:
            raise ResultsError(f"experiment.toml: treatment {t.get('name', '?')!r} lacks {err}") from None
    if not out:
        raise ResultsError("experiment.toml: no [[treatments]]")
    return out


def _endpoints(config: dict, names: list[str], ticks: int, window: int,
               warnings: list[str]) -> list[Endpoint]:
    listed = config.get("analysis", {}).get("endpoints") or [{"tick": ticks}]
    out = []
    for e in listed:
        tick = int(e["tick"])
        wanted = [str(n) for n in (e.get("treatments") or names)]
        unknown = [n for n in wanted if n not in names]
        if unknown:
            warnings.append(f"endpoint {format_ticks(tick)}: unknown treatments {unknown} ignored")
        wanted = [n for n in wanted if n in names]
        if tick > ticks:
            warnings.append(f"endpoint at tick {tick} is after the run's end ({ticks}); "
                            f"using the last window instead")
            tick = ticks
        k = tick // window - 1
        if k < 0:
            warnings.append(f"endpoint at tick {tick} ends before the first full window; skipped")
            continue
        out.append(Endpoint(tick=tick, window=k, treatments=tuple(wanted)))
    return out


def _read_parquet(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        df = pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 - truncated, not Parquet, unreadable: one message
        first = (str(err).strip().splitlines() or [""])[0][:200]
        detail = f"{type(err).__name__}: {first}" if first else type(err).__name__
        raise ResultsError(f"{path} is damaged ({detail})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ResultsError(f"{path.name}: missing columns {missing}")
    df["treatment"] = df["treatment"].astype(str)
    return df


def _check_windows(df: pd.DataFrame, res: Results) -> pd.DataFrame:
    """Keep full windows of known treatments; warn about everything dropped or missing."""
    names = [t.name for t in res.treatments]
    extra = sorted(set(df["treatment"]) - set(names))
    if extra:
        res.warnings.append(f"windows.parquet: treatments not in experiment.toml ignored: {extra}")
    df = df[df["treatment"].isin(names)]
    full = (df["tick_last"] - df["tick_first"] + 1) == res.window_ticks
    if (~full).any():
        res.warnings.append(f"windows.parquet: {int((~full).sum())} partial window(s) "
                            f"(not {res.window_ticks} ticks long) left out")
    df = df[full].copy()
    dup = df.duplicated(["treatment", "replicate", "window"])
    if dup.any():
        res.warnings.append(f"windows.parquet: {int(dup.sum())} duplicate window rows; kept the first")
        df = df[~dup]
    expected = res.ticks // res.window_ticks
    single, gaps = [], []
    for name in names:
        sub = df[df["treatment"] == name]
        reps = sub["replicate"].nunique()
        if reps == 0:
            res.warnings.append(f"treatment {name}: no windows at all")
            continue
        if reps < res.replicates:
            res.warnings.append(f"treatment {name}: {reps} of {res.replicates} replicates have data")
        if reps == 1:
            single.append(name)
        counts = sub.groupby("replicate")["window"].nunique()
        short = counts[counts < expected]
        if len(short):
            gaps.append(f"{name} {int((expected - short).sum())} in {len(short)}")
    if single:
        res.warnings.append(f"a single replicate for {', '.join(single)}: no confidence band "
                            f"and no tests for these")
    if gaps:
        res.warnings.append(f"window(s) missing (of {expected} per replicate), per treatment "
                            f"'windows in replicates': {'; '.join(gaps)}")
    return df.sort_values(["treatment", "replicate", "window"]).reset_index(drop=True)


def _parts(d: Path, what: str, res: Results | None = None) -> list[Path]:
    """The per-run files of table ``what``; with ``res``, only those its
    folder's records list (a run cut off before the manifest listed it is not
    a finished run)."""
    found = sorted((d / "parts").glob(f"*/*.{what}.parquet"))
    if res is not None and res.digests is not None:
        found = [p for p in found if p.relative_to(d).as_posix() in res.digests]
    return found


#: Files the report reads besides parts/ and populations/ (relative to the folder).
_READ = ("experiment.toml", *(f"{w}.parquet" for w in TABLES), "prepared/selection.json",
         "prepared/P.json", "prepared/H.json", "preparation/prepared/selection.json")


def folder_digests(d: Path) -> dict[str, str] | None:
    """Every digest the records of results folder ``d`` list: its manifest's, its
    compaction record's kept files and its embedded preparation's manifest (under
    ``preparation/``); None when they list none. A record that is damaged or
    not one is a usage error naming it."""
    from swarmevo.experiment.compact import is_compacted, read_record
    from swarmevo.experiment.storage import DamagedFileError

    found: dict[str, str] = {}
    listed = False
    try:
        for prefix, sub in (("", d), ("preparation/", d / "preparation")):
            digests = ResultsDir(sub).digests()
            if digests is not None:
                listed = True
                found.update({prefix + n: h for n, h in digests.items()})
    except DamagedFileError as err:
        raise ResultsError(str(err)) from None
    if is_compacted(d):
        kept = read_record(d)["kept"]
        listed = True
        for name, digest in kept.items():
            if found.setdefault(name, digest) != digest:
                raise ChangedFileError(d / name, "is listed with another digest by the "
                                       "manifest than by compacted.json")
    return found if listed else None


def _readable(path: Path) -> bool:
    """Whether a file that differs from its digest still reads as its kind: an
    edit (refused), not damage (a cut file, which the readers report or read
    around as before)."""
    import json

    from swarmevo.experiment.storage import parquet_rows

    if path.suffix == ".parquet":
        return parquet_rows(path) is not None
    try:
        if path.suffix == ".toml":
            read_toml_file(path)
        else:
            json.loads(path.read_bytes())
    except (UsageError, OSError, ValueError, RecursionError):
        return False
    return True


def verify_folder(d: Path) -> tuple[dict[str, str] | None, list[str]]:
    """Check every file of ``d`` the report may read against the digests its
    records list (see the module docstring); returns the digests and the
    warnings (no digests at all; per-run files no record lists, left unread)."""
    from swarmevo.experiment.storage import file_digest

    digests = folder_digests(d)
    if digests is None:
        return None, [f"{d}: no manifest digests (written by an older swarmevo): its files "
                      "were read unverified"]
    manifest = d / "manifest.json"
    if "manifest.json" in digests and file_digest(manifest) != digests["manifest.json"]:
        raise ChangedFileError(manifest, "differs from the digest in compacted.json")
    for name in _READ:
        path = d / name
        if not path.is_file():
            continue
        if name not in digests:
            raise ChangedFileError(path, "is not listed in the manifest")
        if file_digest(path) != digests[name] and _readable(path):
            raise ChangedFileError(path, "differs from the digest in the manifest")
    unlisted = 0
    for path in sorted([*(d / "parts").glob("*/*.parquet"),
                        *(d / "populations").glob("*/*.json")]):
        name = path.relative_to(d).as_posix()
        if name not in digests:
            unlisted += 1
        elif file_digest(path) != digests[name] and _readable(path):
            raise ChangedFileError(path, "differs from the digest in the manifest")
    warnings = []
    if unlisted:
        warnings.append(f"{unlisted} per-run file(s) in parts/ or populations/ are not in the "
                        "manifest (runs cut off before they were listed): not read")
    return digests, warnings


def _combined(d: Path, what: str, columns: tuple[str, ...], res: Results) -> pd.DataFrame:
    """``<what>.parquet``; if it is missing or damaged, the same rows from the
    per-run files in ``parts/`` (what ``swarmevo run`` combines it from), with a
    warning. Raises ``ResultsError`` naming the file when neither can be read."""
    path = d / f"{what}.parquet"
    try:
        if not path.is_file():
            raise ResultsError(f"{d}: no {what}.parquet (has the run written any results?)")
        return _read_parquet(path, columns)
    except ResultsError as err:
        parts = _parts(d, what, res)
        if not parts:
            raise
        try:
            df = pd.concat([_read_parquet(p, columns) for p in parts], ignore_index=True)
        except ResultsError as part_err:
            raise ResultsError(f"{err}; and {part_err}; run `swarmevo run` on this folder "
                               "again to redo the damaged runs") from None
        res.warnings.append(f"{err}: read the {len(parts)} per-run files in parts/ instead "
                            "(`swarmevo run` on this folder again rewrites it)")
        return df


def load_results(results_dir: str | Path) -> Results:
    """Read ``experiment.toml``, ``windows.parquet`` and (optionally) ``evaluations.parquet``."""
    d = Path(results_dir)
    cfg_path = d / "experiment.toml"
    if not cfg_path.is_file():
        raise ResultsError(f"{d}: no experiment.toml (is this a results directory?)")
    digests, warnings = verify_folder(d)
    try:
        config = read_toml_file(cfg_path)
    except UsageError as err:  # a cut file
        raise ResultsError(f"{cfg_path} is damaged or unreadable ({err}); the results folder "
                           "needs its experiment.toml") from None
    try:
        ticks, window = int(config["ticks"]), int(config["window_ticks"])
    except KeyError as err:
        raise ResultsError(f"experiment.toml: missing {err}") from None
    if window <= 0:
        raise ResultsError("experiment.toml: window_ticks must be positive")
    treatments = _treatments(config)
    endpoints = _endpoints(config, [t.name for t in treatments], ticks, window, warnings)
    res = Results(
        directory=d, config=config, name=str(config.get("name", d.name)), ticks=ticks,
        window_ticks=window, replicates=int(config.get("replicates", 0)),
        scale=float(config.get("scale", 1.0)), treatments=treatments, endpoints=endpoints,
        windows=pd.DataFrame(columns=list(WINDOW_COLUMNS)), evaluations=None, warnings=warnings,
        digests=digests,
    )
    res.windows = _check_windows(_combined(d, "windows", WINDOW_COLUMNS, res), res)
    if res.windows.empty:
        raise ResultsError(f"{d}/windows.parquet: no full windows of the configured treatments")
    ev_path = d / "evaluations.parquet"
    if ev_path.is_file() or _parts(d, "evaluations", res):
        try:
            ev = _combined(d, "evaluations", ("treatment", "replicate", "robot", "tick"), res)
        except (ResultsError, OSError, ValueError) as err:
            ev = pd.DataFrame(columns=list(EVALUATION_COLUMNS))
            res.warnings.append(f"evaluations.parquet unreadable ({err}); left out")
        for col in EVALUATION_COLUMNS:
            if col not in ev.columns:  # an older or partial writer: that curve stays empty
                res.warnings.append(f"evaluations.parquet: no column {col!r}")
                ev[col] = np.nan
        res.evaluations = ev[ev["treatment"].isin([t.name for t in treatments])].copy()
        if res.evaluations.empty:
            res.warnings.append("evaluations.parquet: no rows of the configured treatments")
            res.evaluations = None
    else:
        res.warnings.append("no evaluations.parquet: genome and migration curves left out")
    return res


def endpoint_values(res: Results, ep: Endpoint) -> pd.DataFrame:
    """Rows (treatment, replicate, performance) of the endpoint window.

    If no replicate has the configured window (a run that stopped early), the
    last full window ending at or before the endpoint tick that exists in the
    data is used, with a warning.
    """
    w = res.windows[res.windows["treatment"].isin(ep.treatments)]
    rows = w[w["window"] == ep.window]
    if rows.empty:
        earlier = w[w["tick_last"] + 1 <= ep.tick]
        if earlier.empty:
            return rows[["treatment", "replicate", "performance"]]
        k = int(earlier["window"].max())
        res.warnings.append(f"endpoint {ep.label}: window {ep.window} missing in every run; "
                            f"used window {k} (ends at tick {(k + 1) * res.window_ticks})")
        rows = w[w["window"] == k]
    for name in ep.treatments:
        n = int((rows["treatment"] == name).sum())
        have = w[w["treatment"] == name]["replicate"].nunique()
        if n < have:
            res.warnings.append(f"endpoint {ep.label}: treatment {name} has the endpoint window "
                                f"in {n} of {have} replicates")
    return rows[["treatment", "replicate", "performance"]].astype({"performance": np.float64})
