"""Results on disk, written so that nothing is ever half there.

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
lineage.parquet, migrations.parquet                 gene flow (all finished runs)
parts/<treatment>/<replicate>.{windows,evaluations,lineage,migrations}.parquet   per finished run
checkpoints/<batch>.npz                             unfinished batches (data only)
plan.json                                           the batches (kept for resume)
.lock                                               held (flock) while a run uses the folder
compacted.json                                      a sweep variant compacted (experiment/compact.py)
preparation/                                        an embedded [preparation], same layout
```

Population files are ``swarmevo-population`` files of :mod:`swarmevo.io`
(island ``i`` = robot ``i``; metadata: experiment, treatment, replicate,
network, tick).

Checkpoints are data only, never pickles: a pickle runs code when it is read,
so a results folder someone hands you could run anything. A checkpoint is a
NumPy ``.npz`` archive read with ``allow_pickle=False``: entry ``header`` is
UTF-8 JSON (format ``swarmevo-batch-checkpoint``, its version, SHA-256
fingerprints of the resolved experiment and of the batch, and the document
with every array replaced by ``{"$array": "a<k>"}``) and entries ``a<k>`` are
the arrays (:func:`write_checkpoint`, :func:`read_checkpoint`).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

# The package's one atomic writer lives in swarmevo.io; re-exported here.
from swarmevo.io import TMP_MARK, atomic_write_bytes  # noqa: F401

WINDOW_DTYPES = {
    "treatment": "object", "replicate": "int64", "window": "int64",
    "tick_first": "int64", "tick_last": "int64", "performance": "int64",
}
EVALUATION_DTYPES = {
    "treatment": "object", "replicate": "int64", "robot": "int64", "tick": "int64",
    "score": "float64", "genome_size": "int64", "hidden": "int64", "recombinant": "bool",
    "mate_similarity": "float64", "migrations": "int64",
}
# Gene flow (docs/design.md "Results"): one row per member that ever was or might
# have been in an island, and one per migration. ``event`` orders the rows of
# both tables within a run (the order the islands saw them); serials are per
# island (Island.serials), -1 where no serial was given; LIST is a list of int64.
LIST = "list<int64>"
LINEAGE_DTYPES = {
    "treatment": "object", "replicate": "int64", "robot": "int64", "event": "int64",
    "tick": "int64", "parents": LIST, "serial": "int64", "slot": "int64",
    "hidden_ids": LIST,
}
MIGRATION_DTYPES = {
    "treatment": "object", "replicate": "int64", "event": "int64", "tick": "int64",
    "origin": "int64", "destination": "int64", "origin_serial": "int64",
    "serial": "int64", "slot": "int64", "hidden_ids": LIST,
}
# Every result table of a run: its name (parts/<t>/<r>.<name>.parquet, <name>.parquet)
# and its columns.
TABLES = {"windows": WINDOW_DTYPES, "evaluations": EVALUATION_DTYPES,
          "lineage": LINEAGE_DTYPES, "migrations": MIGRATION_DTYPES}


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, data: Any, pretty: bool = True) -> None:
    # Large files (populations) compact: json's C encoder only runs without indent.
    text = json.dumps(data, indent=1 if pretty else None, separators=None if pretty else (",", ":"))
    atomic_write_text(path, text + "\n")


def frame(rows: dict[str, list] | pd.DataFrame, dtypes: dict[str, str]) -> pd.DataFrame:
    """A table with exactly the columns and dtypes of the results format
    (a ``LIST`` column holds one list of ints per row, as Python lists)."""
    df = pd.DataFrame(rows) if not isinstance(rows, pd.DataFrame) else rows
    if df.empty:
        df = pd.DataFrame({c: pd.Series([], dtype="object" if t in ("object", LIST) else t)
                           for c, t in dtypes.items()})
    df = df[list(dtypes)].astype({c: t for c, t in dtypes.items() if t not in ("object", LIST)})
    df["treatment"] = df["treatment"].astype(str).astype(object)
    for c, t in dtypes.items():
        if t == LIST:
            df[c] = pd.Series([[int(v) for v in x] for x in df[c]], dtype=object,
                              index=df.index)
    return df.reset_index(drop=True)


def _arrow_schema(dtypes: dict[str, str]):
    import pyarrow as pa

    kinds = {"object": pa.string(), "int64": pa.int64(), "float64": pa.float64(),
             "bool": pa.bool_(), LIST: pa.list_(pa.int64())}
    return pa.schema([(c, kinds[t]) for c, t in dtypes.items()])


def atomic_write_parquet(path: Path, df: pd.DataFrame, dtypes: dict[str, str] | None = None
                         ) -> None:
    """``df`` as Parquet, atomically. Tables with a ``LIST`` column are written
    with their exact Arrow schema (``dtypes``), so an empty one keeps its types."""
    buf = io.BytesIO()
    if dtypes is not None and LIST in dtypes.values():
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pandas(df, schema=_arrow_schema(dtypes),
                                            preserve_index=False), buf)
    else:
        df.to_parquet(buf, index=False, engine="pyarrow")
    atomic_write_bytes(path, buf.getvalue())


CHECKPOINT_FORMAT = "swarmevo-batch-checkpoint"
CHECKPOINT_VERSION = 3  # version 1 was a pickle (never read); 2 had no gene-flow rows
_ARRAY = "$array"


class CheckpointError(ValueError):
    """A checkpoint file is not one this version can use (the message says why)."""


def _split_arrays(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The document with every array (and NumPy scalar) moved into ``arrays``."""
    if isinstance(value, dict):
        if _ARRAY in value:
            raise ValueError(f"checkpoint documents cannot have a {_ARRAY!r} key")
        return {str(k): _split_arrays(v, arrays) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_split_arrays(v, arrays) for v in value]
    if isinstance(value, np.ndarray | np.generic):
        a = np.asarray(value)
        if a.dtype.hasobject:
            raise TypeError("checkpoint arrays cannot hold Python objects")
        name = f"a{len(arrays)}"
        arrays[name] = a
        return {_ARRAY: name, "scalar": True} if isinstance(value, np.generic) else {_ARRAY: name}
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"a checkpoint cannot hold a {type(value).__name__}")


def _join_arrays(value: Any, arrays: Any, used: set) -> Any:
    if isinstance(value, dict):
        if _ARRAY in value:
            name = value[_ARRAY]
            if not isinstance(name, str) or name not in arrays.files or name == "header":
                raise CheckpointError(f"names a missing array {name!r}")
            used.add(name)
            a = arrays[name]
            return a[()] if value.get("scalar") else a
        return {k: _join_arrays(v, arrays, used) for k, v in value.items()}
    if isinstance(value, list):
        return [_join_arrays(v, arrays, used) for v in value]
    return value


def _check_sizes(arrays: Any) -> None:
    """Every array of the archive holds the bytes its header claims, read from the
    headers alone: a header claiming 800 GB is refused before anything is allocated."""
    fmt = np.lib.format
    for name in arrays.files:
        info = arrays.zip.getinfo(f"{name}.npy")
        with arrays.zip.open(info) as fh:
            version = fmt.read_magic(fh)
            if version not in ((1, 0), (2, 0)):  # what np.savez writes
                raise CheckpointError(f"array {name!r} has an unknown format version")
            reader = fmt.read_array_header_1_0 if version == (1, 0) else \
                fmt.read_array_header_2_0
            shape, _, dtype = reader(fh, max_header_size=10_000)
            count = 1
            for d in shape:
                count *= int(d)
            if dtype.hasobject or count * dtype.itemsize > info.file_size:
                raise CheckpointError(f"array {name!r} claims more data than the file holds")


def write_checkpoint(path: Path, document: dict, fingerprints: dict[str, str]) -> None:
    """Save ``document`` (JSON-able data and NumPy arrays, nested in dicts and
    lists) atomically as a data-only checkpoint; see the module docstring."""
    arrays: dict[str, np.ndarray] = {}
    header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
              "fingerprints": dict(fingerprints), "document": _split_arrays(document, arrays)}
    text = json.dumps(header, separators=(",", ":"))
    buf = io.BytesIO()
    np.savez(buf, header=np.frombuffer(text.encode("utf-8"), np.uint8), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path: Path, fingerprints: dict[str, str]) -> dict:
    """The document of a checkpoint written with the same ``fingerprints``.

    Never runs code (``allow_pickle=False``: an object array is an error).
    Raises :class:`CheckpointError` naming the problem: not a checkpoint,
    another version, or written for another experiment or batch (the key of
    the first fingerprint that differs).
    """
    try:
        if not Path(path).is_file():  # (a FIFO or device would block)
            raise CheckpointError("not a regular file")
        with open(path, "rb") as fh:
            if fh.read(4) != b"PK\x03\x04":  # an .npz is a zip archive
                raise CheckpointError("not a swarmevo checkpoint (not an .npz archive)")
            fh.seek(0)
            with np.load(fh, allow_pickle=False) as arrays:
                if "header" not in arrays.files:
                    raise CheckpointError("not a swarmevo checkpoint (no header)")
                raw = arrays["header"]
                if raw.dtype != np.uint8 or raw.ndim != 1:
                    raise CheckpointError("not a swarmevo checkpoint (bad header)")
                try:
                    header = json.loads(raw.tobytes().decode("utf-8"))
                except (ValueError, RecursionError) as err:
                    raise CheckpointError(f"unreadable header ({type(err).__name__})") from None
                if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
                    raise CheckpointError("not a swarmevo batch checkpoint")
                if header.get("version") != CHECKPOINT_VERSION:
                    raise CheckpointError(f"checkpoint version {header.get('version')!r}, this "
                                          f"swarmevo reads version {CHECKPOINT_VERSION}")
                found = header.get("fingerprints")
                if not isinstance(found, dict):
                    raise CheckpointError("no fingerprints")
                for key, value in fingerprints.items():
                    if found.get(key) != value:
                        raise CheckpointError(f"written for another {key}")
                _check_sizes(arrays)
                document = _join_arrays(header.get("document"), arrays, set())
    except CheckpointError:
        raise
    except (OSError, ValueError, TypeError, EOFError, KeyError, zipfile.BadZipFile,
            RecursionError, MemoryError) as err:
        raise CheckpointError(f"not a readable checkpoint ({type(err).__name__}: {err})"
                              ) from None
    if not isinstance(document, dict):
        raise CheckpointError("not a swarmevo batch checkpoint (no document)")
    return document


class DamagedFileError(ValueError):
    """A bookkeeping file of a results folder is damaged; ``path`` names it."""

    def __init__(self, path: Path, err: BaseException | str) -> None:
        self.path = Path(path)
        reason = err if isinstance(err, str) else (
            f"{type(err).__name__}: {str(err).splitlines()[0] if str(err).strip() else ''}")
        super().__init__(f"{path} is damaged ({reason.rstrip(': ')})")


def parquet_rows(path: Path) -> int | None:
    """Rows of a Parquet file from its footer, or None when it is missing or damaged."""
    import pyarrow.parquet as pq

    try:
        if not Path(path).is_file():
            return None
        return int(pq.read_metadata(path).num_rows)
    except Exception:  # noqa: BLE001 - missing, truncated or not Parquet: all 'not intact'
        return None


def fingerprint(data: Any) -> str:
    """SHA-256 of canonical JSON of ``data`` (sorted keys)."""
    import hashlib

    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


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
    lineage = property(lambda self: self.root / "lineage.parquet")
    migrations = property(lambda self: self.root / "migrations.parquet")

    def table(self, what: str) -> Path:
        """The combined file of result table ``what`` (a key of ``TABLES``)."""
        return self.root / f"{what}.parquet"
    prepared = property(lambda self: self.root / "prepared")

    def population(self, treatment: str, replicate: int) -> Path:
        return self.root / "populations" / treatment / f"{replicate}.json"

    def part(self, treatment: str, replicate: int, what: str) -> Path:
        return self.root / "parts" / treatment / f"{replicate}.{what}.parquet"

    def checkpoint(self, batch_id: str) -> Path:
        return self.root / "checkpoints" / f"{batch_id}.npz"

    # -- manifest -----------------------------------------------------------------

    def finished(self) -> set[tuple[str, int]]:
        """(treatment, replicate) of every finished run the manifest lists.

        Raises :class:`DamagedFileError` (naming the file) for a manifest that
        is not a readable manifest (truncated, edited)."""
        if not self.manifest.exists():
            return set()
        try:
            data = json.loads(self.manifest.read_text("utf-8"))
            if not isinstance(data, dict) or data.get("format") != "swarmevo-manifest":
                raise ValueError("not a swarmevo manifest")
            return {(str(r["treatment"]), int(r["replicate"])) for r in data.get("finished", [])}
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as err:
            raise DamagedFileError(self.manifest, err) from None

    def complete(self) -> bool:
        """Whether the manifest says every run has finished (False when it is
        missing or damaged)."""
        try:
            data = json.loads(self.manifest.read_text("utf-8"))
        except (OSError, ValueError, RecursionError):
            return False
        return isinstance(data, dict) and data.get("complete") is True

    def run_intact(self, treatment: str, replicate: int) -> bool:
        """Whether a finished run's files are all there and readable: both parts
        (their Parquet footers) and the population file (complete JSON). A run
        without its gene-flow parts (written before they existed) is not intact:
        it is run again, with the same results."""
        for what in TABLES:
            if parquet_rows(self.part(treatment, replicate, what)) is None:
                return False
        if not self.population(treatment, replicate).is_file():
            return False
        try:
            with open(self.population(treatment, replicate), "rb") as fh:
                fh.seek(0, 2)
                if fh.tell() < 2:
                    return False
                fh.seek(-2, 2)  # atomic writes end with "}\n"; a cut file does not
                return fh.read(2).rstrip().endswith(b"}")
        except OSError:
            return False

    def combined_intact(self, order: list[tuple[str, int]]) -> bool:
        """Whether every combined table (``TABLES``) is readable and holds
        exactly the rows of the parts of ``order``."""
        for what in TABLES:
            rows = parquet_rows(self.table(what))
            parts = [parquet_rows(self.part(t, r, what)) for t, r in order]
            if rows is None or None in parts or rows != sum(parts):
                return False
        return True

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

    def write_run(self, treatment: str, replicate: int, tables: dict[str, pd.DataFrame],
                  population: dict) -> None:
        """Everything one finished run leaves (``tables``: one frame per key of
        ``TABLES``, the population file last); the manifest entry comes after."""
        if set(tables) != set(TABLES):
            raise ValueError(f"write_run needs the tables {sorted(TABLES)}")
        for what, dtypes in TABLES.items():
            atomic_write_parquet(self.part(treatment, replicate, what), tables[what], dtypes)
        atomic_write_json(self.population(treatment, replicate), population, pretty=False)

    def combine(self, order: list[tuple[str, int]]) -> tuple[int, int]:
        """Rewrite every combined table (``TABLES``) from the parts of the runs in
        ``order`` (the plan's order, so the files do not depend on which run
        finished first). Returns the row counts of windows and evaluations."""
        counts = []
        for what, dtypes in TABLES.items():
            parts = [pd.read_parquet(self.part(t, r, what)) for t, r in order]
            df = pd.concat(parts, ignore_index=True) if parts else frame({}, dtypes)
            df = frame(df, dtypes)
            atomic_write_parquet(self.table(what), df, dtypes)
            counts.append(len(df))
        return counts[0], counts[1]
