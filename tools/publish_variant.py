"""Publish a finished sweep variant under docs/results: a compacted copy a fresh clone reads.

    python -m tools.publish_variant RUNS/claim/rate/base docs/results/v3-claim-study/rate/base

1. copies the finished variant folder (the source is never changed);
2. in the copy, a ``prepared_dir`` naming a path of the machine it ran on becomes
   ``"runs/prepare"`` (how the runner writes it now: taken from the working
   directory, docs/spec.md §5.1; a variant with an embedded preparation never
   reads it), and every manifest that lists a rewritten file gets its new SHA-256;
3. compacts the copy (:func:`swarmevo.experiment.compact.compact`: only what the
   report reads is kept, each kept and pruned file recorded with its digest).

A copy whose manifest does not say "complete", or whose files do not match their
digests before the rewrite, is refused: nothing is published from a damaged run.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

from swarmevo.experiment.compact import MARKER, check_compacted, compact, read_record
from swarmevo.experiment.storage import ResultsDir, atomic_write_json, file_digest
from swarmevo.io import atomic_write_bytes

_ABSOLUTE_PREPARED = re.compile(r'^prepared_dir = "(/|~)[^"]*"$', re.M)


def _rewrite(folder: Path, prepared: str = "runs/prepare") -> list[Path]:
    changed = []
    for path in sorted(folder.rglob("*.toml")):
        text = path.read_text("utf-8")
        new = _ABSOLUTE_PREPARED.sub(f'prepared_dir = "{prepared}"', text)
        if new != text:
            atomic_write_bytes(path, new.encode("utf-8"))
            changed.append(path)
    return changed


def _redigest(folder: Path, changed: list[Path]) -> None:
    for manifest in sorted(folder.rglob("manifest.json")):
        data = json.loads(manifest.read_text("utf-8"))
        files = data.get("files", {})
        for path in changed:
            name = path.relative_to(manifest.parent).as_posix() \
                if path.is_relative_to(manifest.parent) else None
            if name in files:
                files[name] = file_digest(path)
        atomic_write_json(manifest, data)


def renew_kept(folder: Path, names: list[str]) -> None:
    """Record the present digests of ``names`` among a compacted folder's kept files
    (added or rewritten after the compaction by a tool that knows why: a summary
    from the full folder, a restored ``prepared_dir``), then check the folder."""
    folder = Path(folder)
    raw = json.loads((folder / MARKER).read_text("utf-8"))
    kept = read_record(folder)["kept"]
    kept.update({n: file_digest(folder / n) for n in names})
    raw["kept"] = dict(sorted(kept.items()))
    atomic_write_json(folder / MARKER, raw)
    check_compacted(folder)


def _check(folder: Path) -> None:
    for manifest in sorted(folder.rglob("manifest.json")):
        rd = ResultsDir(manifest.parent)
        if not rd.complete():
            raise SystemExit(f"{manifest.parent}: not finished (its manifest is not complete)")
        digests = rd.digests() or {}
        rd.verify(sorted(digests), digests)


def publish(source: Path, target: Path, prepared: str = "runs/prepare",
            extra: dict[str, bytes] | None = None) -> int:
    """Publish ``source`` into the new folder ``target``; an absolute ``prepared_dir``
    becomes ``prepared`` (relative: where the command that made it writes it).
    ``extra``: files (relative name: bytes) written into the copy before it is
    compacted, kept where the compaction keeps them (a report's summary of records
    it prunes)."""
    if target.exists():
        raise SystemExit(f"{target} exists: publish into a new folder")
    _check(source)
    shutil.copytree(source, target, ignore=shutil.ignore_patterns(".lock"))  # a run's lock
    for name, data in (extra or {}).items():
        atomic_write_bytes(target / name, data)
    _redigest(target, _rewrite(target, prepared))
    _check(target)
    return compact(target)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    n = publish(Path(sys.argv[1]), Path(sys.argv[2]))
    print(f"published {sys.argv[2]} ({n:,} bytes pruned from the copy)")
