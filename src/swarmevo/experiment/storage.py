"""Results on disk, written so that nothing is ever half there (issue 4 "Results").

Every file is written to a temporary name in the same folder, flushed to disk
and renamed over the target (``os.replace`` is atomic on POSIX and Windows), so
a crash or ``kill -9`` at any moment leaves either the old file or the new one.

Layout of a results folder (``docs/design.md`` "Results"; an embedded
preparation is a complete results folder of its own in ``preparation/``):

```
experiment.toml        resolved config              manifest.json   finished runs
windows.parquet        all finished runs            evaluations.parquet
populations/<treatment>/<replicate>.json            final populations (4 islands)
prepared/P.json, H.json, selection.json             only if select_prepared
parts/<treatment>/<replicate>.{windows,evaluations}.parquet   per finished run
checkpoints/<batch>.pkl                             unfinished batches (pickle)
plan.json                                           the batches (kept for resume)
.lock                                               held (flock) while a run uses the folder
preparation/                                        an embedded [preparation], same layout
```

Population files are ``swarmevo-population`` files of :mod:`swarmevo.io`
(island ``i`` = robot ``i``; metadata: experiment, treatment, replicate,
network, tick). Checkpoints are internal (pickles of one swarmevo version).
"""

from __future__ import annotations

import io
import json
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd

WINDOW_DTYPES = {
    "treatment": "object", "replicate": "int64", "window": "int64",
    "tick_first": "int64", "tick_last": "int64", "performance": "int64",
}
EVALUATION_DTYPES = {
    "treatment": "object", "replicate": "int64", "robot": "int64", "tick": "int64",
    "score": "float64", "genome_size": "int64", "hidden": "int64", "recombinant": "bool",
    "mate_similarity": "float64", "migrations": "int64",
}
TMP_MARK = ".tmp-"
# mkstemp makes private (0600) files; results get the usual umask permissions.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def _replace(src: str, dst: Path) -> None:
    """The commit point of every write (a seam the kill-during-write test uses)."""
    os.replace(src, dst)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TMP_MARK}", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_UMASK)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        _replace(tmp, path)
        _sync_dir(path.parent)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _sync_dir(folder: Path) -> None:
    # The rename itself survives a power cut only once the folder is on disk.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # not possible everywhere (Windows): the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, data: Any, pretty: bool = True) -> None:
    # Large files (populations) compact: json's C encoder only runs without indent.
    text = json.dumps(data, indent=1 if pretty else None, separators=None if pretty else (",", ":"))
    atomic_write_text(path, text + "\n")


def frame(rows: dict[str, list] | pd.DataFrame, dtypes: dict[str, str]) -> pd.DataFrame:
    """A table with exactly the columns and dtypes of the results format."""
    df = pd.DataFrame(rows) if not isinstance(rows, pd.DataFrame) else rows
    if df.empty:
        df = pd.DataFrame({c: pd.Series([], dtype="object" if t == "object" else t)
                           for c, t in dtypes.items()})
    df = df[list(dtypes)].astype({c: t for c, t in dtypes.items() if t != "object"})
    df["treatment"] = df["treatment"].astype(str).astype(object)
    return df.reset_index(drop=True)


def atomic_write_parquet(path: Path, df: pd.DataFrame) -> None:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow")
    atomic_write_bytes(path, buf.getvalue())


def atomic_pickle(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def read_pickle(path: Path) -> Any:
    with open(path, "rb") as fh:
        return pickle.load(fh)


def clean_temporaries(root: Path) -> int:
    """Remove temporary files a killed writer left behind; returns how many."""
    n = 0
    if not root.exists():
        return 0
    for p in root.rglob(f".*{TMP_MARK}*"):
        try:
            p.unlink()
            n += 1
        except OSError:
            pass
    return n


class ResultsDir:
    """Paths of one results folder (one stage of an experiment)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    config = property(lambda self: self.root / "experiment.toml")
    manifest = property(lambda self: self.root / "manifest.json")
    plan = property(lambda self: self.root / "plan.json")
    windows = property(lambda self: self.root / "windows.parquet")
    evaluations = property(lambda self: self.root / "evaluations.parquet")
    prepared = property(lambda self: self.root / "prepared")

    def population(self, treatment: str, replicate: int) -> Path:
        return self.root / "populations" / treatment / f"{replicate}.json"

    def part(self, treatment: str, replicate: int, what: str) -> Path:
        return self.root / "parts" / treatment / f"{replicate}.{what}.parquet"

    def checkpoint(self, batch_id: str) -> Path:
        return self.root / "checkpoints" / f"{batch_id}.pkl"

    # -- manifest -----------------------------------------------------------------

    def finished(self) -> set[tuple[str, int]]:
        """(treatment, replicate) of every finished run."""
        if not self.manifest.exists():
            return set()
        data = json.loads(self.manifest.read_text("utf-8"))
        return {(r["treatment"], int(r["replicate"])) for r in data.get("finished", [])}

    def write_manifest(self, name: str, finished: list[tuple[str, int]], total: int,
                       extra: dict | None = None) -> None:
        data = {
            "format": "swarmevo-manifest", "version": 1, "experiment": name,
            "runs": total, "complete": len(finished) == total,
            "finished": [{"treatment": t, "replicate": r} for t, r in finished],
        }
        data.update(extra or {})
        atomic_write_json(self.manifest, data)

    # -- per-run parts and the combined tables --------------------------------------

    def write_run(self, treatment: str, replicate: int, windows: pd.DataFrame,
                  evaluations: pd.DataFrame, population: dict) -> None:
        """Everything one finished run leaves; the manifest entry comes after."""
        atomic_write_parquet(self.part(treatment, replicate, "windows"), windows)
        atomic_write_parquet(self.part(treatment, replicate, "evaluations"), evaluations)
        atomic_write_json(self.population(treatment, replicate), population, pretty=False)

    def combine(self, order: list[tuple[str, int]]) -> tuple[int, int]:
        """Rewrite windows.parquet and evaluations.parquet from the parts of the
        runs in ``order`` (the plan's order, so the files do not depend on which
        run finished first). Returns the row counts."""
        counts = []
        for what, dtypes, path in (("windows", WINDOW_DTYPES, self.windows),
                                   ("evaluations", EVALUATION_DTYPES, self.evaluations)):
            parts = [pd.read_parquet(self.part(t, r, what)) for t, r in order]
            df = pd.concat(parts, ignore_index=True) if parts else frame({}, dtypes)
            df = frame(df, dtypes)
            atomic_write_parquet(path, df)
            counts.append(len(df))
        return counts[0], counts[1]
