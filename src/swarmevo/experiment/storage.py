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

import hashlib
import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from swarmevo.errors import (  # noqa: F401 - the results folder's errors, named here too
    ChangedFileError,
    CheckpointError,
    DamagedFileError,
    UsageError,
)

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


# The share of a folder's time that rewriting its combined tables and manifest
# may take: after a rewrite that took c seconds the next waits
# c * (1 / COMBINE_SHARE - 1) seconds, so the rewrites of a long experiment
# (each one longer than the last) cost a bounded share instead of growing with
# the square of its runs.
COMBINE_SHARE = 0.1


class AmortisedWrites:
    """Finished work listed in amortised writes (docs/design.md "Results").

    :meth:`add` queues a finished item and writes when due: at once when
    ``all_done()``, else once the time since the last write is
    ``1 / COMBINE_SHARE - 1`` times what it took; :meth:`poll` checks between
    items, :meth:`close` writes what is left (the end, a stop, an error).
    :meth:`write_now` writes the listing of everything finished and then lets
    go of the pending items (their checkpoints), so a kill before it ends
    leaves them unlisted and redone from their checkpoints. A write that
    raised marks the lister broken: nothing more is written by it.
    :meth:`after_write` runs outside the timed part (the loggers)."""

    def __init__(self, clock: Any) -> None:
        self.clock = clock
        self.pending: list = []
        self.cost = 0.0  # seconds the last write took
        self.since = clock()  # when it ended
        self.wrote = False  # a write has made the listing current
        self.broken = False

    def all_done(self) -> bool:
        raise NotImplementedError

    def write_now(self, pending: list) -> None:
        raise NotImplementedError

    def after_write(self, pending: list) -> None:
        pass

    def add(self, item: Any) -> None:
        self.pending.append(item)
        self.poll()

    def due(self) -> bool:
        if not self.pending or self.broken:
            return False
        if self.all_done():
            return True
        return self.clock() - self.since >= self.cost * (1.0 / COMBINE_SHARE - 1.0)

    def poll(self) -> None:
        if self.due():
            self.write()

    def close(self) -> None:
        if self.pending and not self.broken:
            self.write()

    def write(self) -> None:
        start = self.clock()
        self.broken = True
        self.write_now(self.pending)
        pending, self.pending = self.pending, []
        self.broken, self.wrote = False, True
        self.cost = self.clock() - start
        self.after_write(pending)
        self.since = self.clock()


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


def check_archive(fh) -> None:
    """A :class:`CheckpointError` unless every member of the open ``.npz`` ``fh``
    is a stored (uncompressed) ``.npy`` whose header's shape and dtype are exactly
    the bytes it holds, all within the file: what an array claims is never
    allocated before it is known to be there (a header can claim terabytes)."""
    import numpy.lib.format as npy

    fh.seek(0, 2)
    size = fh.tell()
    fh.seek(0)
    with zipfile.ZipFile(fh) as archive:
        members = archive.infolist()
        if sum(m.compress_size for m in members) > size:
            raise CheckpointError("not a readable checkpoint (members larger than the file)")
        for m in members:
            if m.compress_type != zipfile.ZIP_STORED or m.file_size != m.compress_size:
                raise CheckpointError(f"not a swarmevo checkpoint ({m.filename!r} is "
                                      "compressed; checkpoints are stored)")
            with archive.open(m) as member:
                version = npy.read_magic(member)
                if version not in ((1, 0), (2, 0), (3, 0)):
                    raise CheckpointError(f"{m.filename!r}: npy format {version}")
                read = npy.read_array_header_1_0 if version == (1, 0) else \
                    npy.read_array_header_2_0
                shape, _fortran, dtype = read(member, max_header_size=10_000)
                claimed = dtype.itemsize
                for n in shape:
                    claimed *= n
                if claimed != m.file_size - member.tell():
                    raise CheckpointError(f"{m.filename!r} claims {claimed} bytes of data but "
                                          f"holds {m.file_size - member.tell()}")
    fh.seek(0)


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
            check_archive(fh)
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


MANIFEST_VERSION = 2  # version 1 listed no digests
MAX_MANIFEST_BYTES = 64 << 20
#: Files of ``prepared/`` a manifest lists (when the folder has them).
PREPARED_FILES = ("P.json", "H.json", "selection.json")
_HEX = re.compile(r"^[0-9a-f]{64}$")



def file_digest(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def safe_relative(name: Any) -> bool:
    """Whether ``name`` is a relative POSIX path inside a folder (no ``..``, no
    absolute path, no empty or ``.`` parts, no backslash): a record's names
    never reach outside the folder they describe."""
    if not isinstance(name, str) or not name or "\\" in name or "\x00" in name:
        return False
    parts = name.split("/")
    return not name.startswith("/") and all(p not in ("", ".", "..") for p in parts)


def checked_digests(value: Any, source: Path) -> dict[str, str]:
    """``value`` as ``{relative path: SHA-256 hex}``, or a :class:`DamagedFileError`
    naming ``source``."""
    if not isinstance(value, dict):
        raise DamagedFileError(source, "its digests are not a table")
    for name, digest in value.items():
        if not safe_relative(name):
            raise DamagedFileError(source, f"lists {str(name)[:80]!r}, not a path inside "
                                   "the folder")
        if not isinstance(digest, str) or not _HEX.match(digest):
            raise DamagedFileError(source, f"the digest of {name} is not a SHA-256")
    return dict(value)


class ResultsDir:
    """Paths of one results folder (one stage of an experiment)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._known: dict[str, str] = {}  # digests of finished runs' files (never rewritten)
        # Finished runs' rows, per (treatment, replicate, table): read once, so
        # combining after every batch costs no reread of the earlier runs.
        self._rows: dict[tuple[str, int, str], pd.DataFrame] = {}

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

    def _manifest_data(self) -> dict | None:
        """The manifest's document (None when there is none); a
        :class:`DamagedFileError` when it is not a readable manifest."""
        if not self.manifest.exists():
            return None
        try:
            raw = self.manifest.read_bytes()
            if len(raw) > MAX_MANIFEST_BYTES:
                raise ValueError(f"larger than {MAX_MANIFEST_BYTES} bytes")
            data = json.loads(raw.decode("utf-8"))
            if not isinstance(data, dict) or data.get("format") != "swarmevo-manifest":
                raise ValueError("not a swarmevo manifest")
            return data
        except (OSError, ValueError, RecursionError) as err:
            raise DamagedFileError(self.manifest, err) from None

    def finished(self) -> set[tuple[str, int]]:
        """(treatment, replicate) of every finished run the manifest lists.

        Raises :class:`DamagedFileError` (naming the file) for a manifest that
        is not a readable manifest (truncated, edited)."""
        data = self._manifest_data()
        if data is None:
            return set()
        try:
            return {(str(r["treatment"]), int(r["replicate"])) for r in data.get("finished", [])}
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            raise DamagedFileError(self.manifest, err) from None

    def complete(self) -> bool:
        """Whether the manifest says every run has finished (False when it is
        missing or damaged)."""
        try:
            data = self._manifest_data()
        except DamagedFileError:
            return False
        return isinstance(data, dict) and data.get("complete") is True

    def digests(self) -> dict[str, str] | None:
        """The SHA-256 of every file the manifest lists (paths relative to the
        folder), or None when it lists none (no manifest, or one written before
        manifests had digests). A :class:`DamagedFileError` when they are not
        well-formed."""
        data = self._manifest_data()
        if data is None or "files" not in data:
            return None
        return checked_digests(data["files"], self.manifest)

    def run_files(self, treatment: str, replicate: int) -> list[str]:
        """The files one finished run leaves, relative to the folder."""
        return [self.rel(self.part(treatment, replicate, what)) for what in TABLES] + \
            [self.rel(self.population(treatment, replicate))]

    def rel(self, path: Path) -> str:
        return Path(path).relative_to(self.root).as_posix()

    def verify(self, names, digests: dict[str, str]) -> None:
        """A :class:`ChangedFileError` naming the first of ``names`` (relative
        paths) that is present but not the file ``digests`` lists (another
        digest, or not listed). Missing files are the caller's business."""
        for name in names:
            path = self.root / name
            if not path.is_file():
                continue
            if name not in digests:
                raise ChangedFileError(path, "is not listed in the manifest")
            if file_digest(path) != digests[name]:
                raise ChangedFileError(path, "differs from the digest in the manifest")
            self._known[name] = digests[name]

    def write_manifest(self, name: str, finished: list[tuple[str, int]], total: int,
                       extra: dict | None = None) -> None:
        """The manifest: the finished runs and the SHA-256 of every file the
        report reads (the config, the combined tables, each finished run's parts
        and population, the prepared pair and its selection) and of the plan,
        written after them.
        A finished run's files never change, so their digests are computed once
        (or taken from :meth:`verify`)."""
        files: dict[str, str] = {}
        names = [self.rel(self.config), self.rel(self.plan),
                 *(self.rel(self.table(w)) for w in TABLES),
                 *(f"prepared/{n}" for n in PREPARED_FILES)]
        for t, r in finished:
            for rel in self.run_files(t, r):
                if rel not in self._known:
                    self._known[rel] = file_digest(self.root / rel)
                files[rel] = self._known[rel]
        for rel in names:  # rewritten as the runs finish: hashed each time
            if (self.root / rel).is_file():
                files[rel] = file_digest(self.root / rel)
        data = {
            "format": "swarmevo-manifest", "version": MANIFEST_VERSION, "experiment": name,
            "runs": total, "complete": len(finished) == total,
            "finished": [{"treatment": t, "replicate": r} for t, r in finished],
            "files": dict(sorted(files.items())),
        }
        data.update(extra or {})
        atomic_write_json(self.manifest, data)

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

    def combined_intact(self, order: list[tuple[str, int]],
                        digests: dict[str, str] | None = None) -> bool:
        """Whether every combined table (``TABLES``) is readable and holds
        exactly the rows of the parts of ``order`` (and, with ``digests``, is
        the file they list: a combined table is derived from the parts, so one
        that differs is rebuilt, not refused)."""
        for what in TABLES:
            rows = parquet_rows(self.table(what))
            parts = [parquet_rows(self.part(t, r, what)) for t, r in order]
            if rows is None or None in parts or rows != sum(parts):
                return False
            rel = self.rel(self.table(what))
            if digests is not None and digests.get(rel) != file_digest(self.table(what)):
                return False
        return True

    # -- per-run parts and the combined tables --------------------------------------

    def write_run(self, treatment: str, replicate: int, tables: dict[str, pd.DataFrame],
                  population: dict) -> None:
        """Everything one finished run leaves (``tables``: one frame per key of
        ``TABLES``, the population file last); the manifest entry comes after."""
        if set(tables) != set(TABLES):
            raise ValueError(f"write_run needs the tables {sorted(TABLES)}")
        for what, dtypes in TABLES.items():
            self._rows.pop((treatment, replicate, what), None)
            atomic_write_parquet(self.part(treatment, replicate, what), tables[what], dtypes)
        atomic_write_json(self.population(treatment, replicate), population, pretty=False)

    def run_rows(self, treatment: str, replicate: int, what: str) -> pd.DataFrame:
        """A finished run's rows of table ``what`` (its part, as :func:`frame`
        gives it), read from the file once per ``ResultsDir``: a finished run's
        parts are never rewritten (:meth:`write_run` forgets the rows it
        replaces). Callers do not modify the frame."""
        key = (treatment, replicate, what)
        rows = self._rows.get(key)
        if rows is None:
            rows = frame(pd.read_parquet(self.part(treatment, replicate, what)), TABLES[what])
            self._rows[key] = rows
        return rows

    def combine(self, order: list[tuple[str, int]]) -> tuple[int, int]:
        """Rewrite every combined table (``TABLES``) from the parts of the runs in
        ``order`` (the plan's order, so the files do not depend on which run
        finished first). Returns the row counts of windows and evaluations.

        The bytes are those of ``frame(concat(parts))`` written with
        :func:`atomic_write_parquet`; each part is read once (:meth:`run_rows`)
        and, already framed, concatenated as it is (framing is row by row, so
        framing the parts is framing their concatenation)."""
        counts = []
        for what, dtypes in TABLES.items():
            parts = [self.run_rows(t, r, what) for t, r in order]
            df = pd.concat(parts, ignore_index=True) if parts else frame({}, dtypes)
            if any(str(df[c].dtype) != ("object" if t == LIST else t) for c, t in dtypes.items()):
                df = frame(df, dtypes)  # (concat changed a column's type)
            atomic_write_parquet(self.table(what), df, dtypes)
            counts.append(len(df))
        return counts[0], counts[1]
