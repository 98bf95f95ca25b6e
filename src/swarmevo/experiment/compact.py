"""Compacted results folders: what a finished sweep variant keeps (docs/design.md "Results").

A full results folder holds every run's parts, final populations and gene-flow
records (about 20 MB for a structural variant at scale 0.5); a sweep of 41
variants would fill close to a gigabyte with files its report never reads. The
robustness report (:mod:`swarmevo.analysis.sweep`) needs only the resolved
config, the manifest and the performance windows, so ``swarmevo sweep
--compact`` keeps those (and the preparation's selection and prepared
populations, the study's artefacts) and deletes the other files the manifest
lists (parts, populations, the other combined tables) once a variant has
finished, about 250 kB per variant: small enough to commit.

``compacted.json`` records what was kept and what is deleted, each with its
SHA-256. It is written only by ``--compact``, once the folder's manifest is
complete and every file it lists matches its digest, and before anything is
deleted, so a compaction cut off half way is finished by the next ``--compact``.
Nothing else deletes: a file is removed only when the record lists it, the
manifest lists it with the same digest, and the file on disk has that digest;
a record that lists nothing to delete (an older one, or one written by hand)
deletes nothing. A resumed sweep skips a compacted variant only when its kept
files are intact. A compacted folder cannot be resumed or extended by
``swarmevo run`` (its parts are gone): the runner refuses it with a message.
"""

from __future__ import annotations

import json
from pathlib import Path

from swarmevo.errors import OutputDirError
from swarmevo.experiment.storage import (
    MAX_MANIFEST_BYTES,
    ChangedFileError,
    DamagedFileError,
    ResultsDir,
    atomic_write_json,
    checked_digests,
    file_digest,
)

MARKER = "compacted.json"
FORMAT = "swarmevo-compacted"
VERSION = 2  # version 1 listed only what was kept
#: Kept in a results folder and in its embedded ``preparation/`` (paths relative to it).
KEEP = ("experiment.toml", "manifest.json", "windows.parquet")
#: Kept where present: summaries a report reads, written from the runs' records
#: before they were pruned (a benchmark's gene flow and final genome sizes,
#: tools/publish_benchmark.py).
KEEP_IF_PRESENT = ("gene_flow.csv", "final_genome_size.csv")
#: Kept in ``preparation/`` besides :data:`KEEP`: the pair the experiment started from.
KEEP_PREPARED = ("prepared/selection.json", "prepared/P.json", "prepared/H.json")


def _prepared(folder: Path, prefix: str) -> list[str]:
    """The prepared pairs of the preparation in ``folder`` (pairs > 1: docs/spec.md §5.1)."""
    names = [prefix + n for n in KEEP_PREPARED if (folder / n).is_file()]
    for sub in sorted((folder / "prepared").glob("pair-*")):
        names += [f"{prefix}prepared/{sub.name}/{Path(n).name}" for n in KEEP_PREPARED
                  if (sub / Path(n).name).is_file()]
    return names


def _kept(folder: Path) -> list[str]:
    # a preparation experiment's own folder (a benchmark's prepare/) keeps its pairs too
    names = [n for n in KEEP + KEEP_IF_PRESENT if (folder / n).is_file()] + \
        _prepared(folder, "")
    prep = folder / "preparation"
    if prep.is_dir():
        names += [f"preparation/{n}" for n in KEEP if (prep / n).is_file()]
        names += _prepared(prep, "preparation/")
    return names


def _invalid(folder: Path, why: str) -> OutputDirError:
    return OutputDirError(f"{folder / MARKER} is not a usable {FORMAT} record ({why}); nothing "
                          f"was deleted: remove it to use {folder} again (a variant whose "
                          "files are gone is then run again)")


def read_record(folder: Path) -> dict:
    """The record, checked for shape: format and version, digests of paths inside
    the folder, and the files every compacted folder keeps among the kept."""
    path = folder / MARKER
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise _invalid(folder, "too large")
        record = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError, RecursionError) as err:
        raise _invalid(folder, f"{type(err).__name__}: {str(err)[:120]}") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise _invalid(folder, "not a compaction record")
    if record.get("version") not in (1, VERSION):
        raise _invalid(folder, f"version {record.get('version')!r}")
    try:
        kept = checked_digests(record.get("kept"), path)
        pruned = checked_digests(record.get("pruned", {}), path) \
            if record["version"] == VERSION else {}
    except DamagedFileError as err:
        raise _invalid(folder, str(err).rpartition("(")[2].rstrip(")")) from None
    missing = [n for n in KEEP if n not in kept]
    if missing:
        raise _invalid(folder, f"it does not keep {', '.join(missing)}")
    both = sorted(set(kept) & set(pruned))
    if both:
        raise _invalid(folder, f"it both keeps and deletes {both[0]}")
    return {**record, "kept": kept, "pruned": pruned}


def is_compacted(folder: Path) -> bool:
    return (Path(folder) / MARKER).is_file()


def check_compacted(folder: Path) -> list[str]:
    """The kept files of a compacted folder; :class:`OutputDirError` unless the
    record is usable and all of them are intact."""
    folder = Path(folder)
    record = read_record(folder)
    for name, digest in record["kept"].items():
        path = folder / name
        if path.is_symlink() or not path.is_file() or file_digest(path) != digest:
            raise OutputDirError(f"{path}: missing or changed since {folder} was compacted; "
                                 f"delete {folder} to run the variant again")
    return list(record["kept"])


def pending(folder: Path) -> list[str]:
    """Files a compaction record lists for deletion that are still there (a
    compaction cut off half way: ``--compact`` finishes it)."""
    folder = Path(folder)
    return [n for n in read_record(folder)["pruned"] if (folder / n).is_file()]


def _listed(folder: Path) -> dict[str, str]:
    """Every file the folder's manifests list (its own and its preparation's,
    the latter under ``preparation/``), with digests; an OutputDirError unless
    both are complete manifests with digests."""
    out: dict[str, str] = {}
    for prefix, sub in (("", folder), ("preparation/", folder / "preparation")):
        if prefix and not sub.is_dir():
            continue
        results = ResultsDir(sub)
        try:
            digests = results.digests()
        except DamagedFileError as err:
            raise OutputDirError(f"{err}; not compacted") from None
        if not results.complete():
            raise OutputDirError(f"{sub}: not finished, so not compacted")
        if digests is None:
            raise OutputDirError(f"{results.manifest} lists no digests (an older swarmevo "
                                 "wrote it): run the sweep once without --compact to add "
                                 "them, then compact")
        out.update({prefix + n: d for n, d in digests.items()})
    return out


def compact(folder: Path) -> int:
    """Compact a finished results folder in place; returns the bytes deleted.

    The caller has just finished (or verified) the folder's runs; a folder whose
    manifest is not complete, lists no digests or lists a file that is not
    there as it was written is refused before anything is deleted. Idempotent:
    compacting a compacted folder deletes what an interrupted compaction left,
    and only that.
    """
    folder = Path(folder)
    if is_compacted(folder):
        check_compacted(folder)
        record = read_record(folder)
    else:
        listed = _listed(folder)
        for name, digest in listed.items():
            path = folder / name
            if not path.is_file() or path.is_symlink():
                raise OutputDirError(f"{path}: listed in the manifest but missing; not "
                                     "compacted (`swarmevo run` on the folder redoes it)")
            if file_digest(path) != digest:
                raise ChangedFileError(path, "differs from the digest in the manifest")
        kept = set(_kept(folder))
        record = {"format": FORMAT, "version": VERSION,
                  "kept": {n: file_digest(folder / n) for n in sorted(kept)},
                  "pruned": {n: d for n, d in sorted(listed.items()) if n not in kept},
                  "note": "runs' parts, populations and gene-flow records deleted by "
                          "`swarmevo sweep --compact`; rerun the variant for them"}
        atomic_write_json(folder / MARKER, record)
    return _prune(folder, record["pruned"])


def _prune(folder: Path, pruned: dict[str, str]) -> int:
    """Delete the files of ``pruned`` that are still there, each only when the
    manifest lists it with the same digest and the file has it; then the
    folders this left empty."""
    if not pruned:
        return 0
    listed = _listed(folder)
    freed = 0
    emptied: set[Path] = set()
    for name, digest in pruned.items():
        path = folder / name
        if not path.is_file() or path.is_symlink():
            continue  # deleted before a cut-off compaction stopped
        if listed.get(name) != digest or file_digest(path) != digest:
            raise ChangedFileError(path, "is not the file the compaction record and the "
                                   "manifest list, so it was not deleted")
        freed += path.stat().st_size
        path.unlink()
        emptied.add(path.parent)
    emptied |= {folder / "checkpoints", folder / "preparation" / "checkpoints"}
    for sub in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
        while sub != folder and sub.is_dir() and not sub.is_symlink() \
                and not any(sub.iterdir()):
            sub.rmdir()
            sub = sub.parent
    return freed


def refuse_compacted(out: Path) -> None:
    """The runner's guard: a compacted folder has no parts to resume from."""
    if is_compacted(out):
        read_record(Path(out))  # a record that is not one says so
        raise OutputDirError(f"{out} was compacted by `swarmevo sweep --compact`: it keeps "
                             "only the windows of its finished runs, so it cannot be resumed "
                             "or extended; use another --out")
