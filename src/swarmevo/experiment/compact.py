"""Compacted results folders: what a finished sweep variant keeps (docs/design.md "Results").

A full results folder holds every run's parts, final populations and gene-flow
records (about 20 MB for a structural variant at scale 0.5); a sweep of 41
variants would fill close to a gigabyte with files its report never reads. The
robustness report (:mod:`swarmevo.analysis.sweep`) needs only the resolved
config, the manifest and the performance windows, so ``swarmevo sweep
--compact`` keeps those (and the preparation's selection and prepared
populations, the study's artefacts) and deletes the rest once a variant has
finished, about 250 kB per variant: small enough to commit.

``compacted.json`` records what was kept, with SHA-256 digests, so that a
resumed sweep skips a compacted variant only when its files are intact; it is
written before anything is deleted, so a compaction cut off half way is
finished by the next resume. A compacted folder cannot be resumed or extended
by ``swarmevo run`` (its parts are gone): the runner refuses it with a message.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from swarmevo.errors import OutputDirError
from swarmevo.experiment.storage import ResultsDir, atomic_write_json

MARKER = "compacted.json"
FORMAT = "swarmevo-compacted"
VERSION = 1
#: Kept in a results folder and in its embedded ``preparation/`` (paths relative to it).
KEEP = ("experiment.toml", "manifest.json", "windows.parquet")
#: Kept in ``preparation/`` besides :data:`KEEP`: the pair the experiment started from.
KEEP_PREPARED = ("prepared/selection.json", "prepared/P.json", "prepared/H.json")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _kept(folder: Path) -> list[str]:
    names = [n for n in KEEP if (folder / n).is_file()]
    prep = folder / "preparation"
    if prep.is_dir():
        names += [f"preparation/{n}" for n in (*KEEP, *KEEP_PREPARED) if (prep / n).is_file()]
        # the other prepared pairs of a preparation with pairs > 1 (docs/spec.md §5.1)
        for sub in sorted((prep / "prepared").glob("pair-*")):
            names += [f"preparation/prepared/{sub.name}/{Path(n).name}" for n in KEEP_PREPARED
                      if (sub / Path(n).name).is_file()]
    return names


def _read_marker(folder: Path) -> dict:
    path = folder / MARKER
    try:
        record = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError) as err:
        raise OutputDirError(f"{path} is damaged ({err}): delete {folder} to run the variant "
                             "again") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT or \
            not isinstance(record.get("kept"), dict):
        raise OutputDirError(f"{path} is not a {FORMAT} record: delete {folder} to run the "
                             "variant again")
    return record


def is_compacted(folder: Path) -> bool:
    return (Path(folder) / MARKER).is_file()


def check_compacted(folder: Path) -> list[str]:
    """The kept files of a compacted folder; :class:`OutputDirError` unless all are intact."""
    folder = Path(folder)
    record = _read_marker(folder)
    for name, digest in record["kept"].items():
        path = folder / name
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or not path.is_file() or \
                _digest(path) != digest:
            raise OutputDirError(f"{path}: missing or changed since {folder} was compacted; "
                                 f"delete {folder} to run the variant again")
    return list(record["kept"])


def compact(folder: Path) -> int:
    """Compact a finished results folder in place; returns the bytes deleted.

    The caller has just finished (or verified) the folder's runs; a folder whose
    manifest is not complete is refused. Idempotent: compacting a compacted
    folder deletes what an interrupted compaction left.
    """
    folder = Path(folder)
    if is_compacted(folder):
        kept = set(check_compacted(folder))
    else:
        if not ResultsDir(folder).complete():
            raise OutputDirError(f"{folder}: not finished, so not compacted")
        kept = set(_kept(folder))
        record = {"format": FORMAT, "version": VERSION,
                  "kept": {n: _digest(folder / n) for n in sorted(kept)},
                  "note": "runs' parts, populations and gene-flow records deleted by "
                          "`swarmevo sweep --compact`; rerun the variant for them"}
        atomic_write_json(folder / MARKER, record)
    kept |= {MARKER, "preparation", "preparation/prepared"}
    kept |= {str(Path(n).parent.as_posix()) for n in kept if n.startswith("preparation/prepared/pair-")}
    return _prune(folder, folder, kept)


def _prune(root: Path, here: Path, kept: set[str]) -> int:
    freed = 0
    for path in sorted(here.iterdir()):
        rel = path.relative_to(root).as_posix()
        if rel in kept and path.is_dir() and not path.is_symlink():
            freed += _prune(root, path, kept)
        elif rel not in kept:
            if path.is_dir() and not path.is_symlink():
                freed += sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
                shutil.rmtree(path)
            else:
                freed += path.lstat().st_size
                path.unlink()
    return freed


def refuse_compacted(out: Path) -> None:
    """The runner's guard: a compacted folder has no parts to resume from."""
    if is_compacted(out):
        raise OutputDirError(f"{out} was compacted by `swarmevo sweep --compact`: it keeps "
                             "only the windows of its finished runs, so it cannot be resumed "
                             "or extended; use another --out")
