"""Publish a benchmark folder under docs/results, part by part as its experiments finish.

    python -m tools.publish_benchmark runs/benchmark-v2 docs/results/benchmark-v2

A benchmark (``swarmevo run benchmark``, docs/spec.md §5.5) is one folder of
experiment folders: ``prepare/``, ``tuning/ALGORITHM/CONFIGURATION/``,
``evaluation/ALGORITHM-nSIZE/``, with ``benchmark.json`` and, once tuning is
done, ``tuning/choice.json``. Each call copies what has finished and is not yet
in the target, each experiment as :func:`tools.publish_variant.publish` does
(compacted: config, manifest, windows, and the prepared pairs of ``prepare/``;
an absolute ``prepared_dir`` becomes ``runs/NAME/prepare``, where ``swarmevo run
benchmark --out runs/NAME`` writes it). What is already published must still be
intact and the records identical to the source's, or nothing is copied:
the call never replaces or deletes a published file.
"""

from __future__ import annotations

import sys
from pathlib import Path

from swarmevo.experiment.compact import check_compacted
from swarmevo.experiment.storage import ResultsDir
from swarmevo.io import atomic_write_bytes
from tools.publish_variant import publish

RECORDS = ("benchmark.json", "tuning/choice.json")


def experiments(source: Path) -> list[Path]:
    """The benchmark's experiment folders (relative), in the order it runs them."""
    found = [Path("prepare")] if (source / "prepare").is_dir() else []
    for stage, depth in (("tuning", 2), ("evaluation", 1)):
        pattern = "/".join(["*"] * depth)
        found += sorted(p.relative_to(source) for p in (source / stage).glob(pattern)
                        if p.is_dir()) if (source / stage).is_dir() else []
    return found


def publish_benchmark(source: Path, target: Path) -> dict[str, list[str]]:
    """Copy into ``target`` what has finished in ``source``; returns what was
    published now, what was there already, and what has not finished."""
    source, target = Path(source), Path(target)
    if not (source / "benchmark.json").is_file():
        raise SystemExit(f"{source}: no benchmark.json (not a `swarmevo run benchmark` folder)")
    for name in RECORDS:  # a record differing from the published one: another benchmark
        mine, theirs = source / name, target / name
        if theirs.exists() and (not mine.is_file() or mine.read_bytes() != theirs.read_bytes()):
            raise SystemExit(f"{theirs} differs from {mine}: publish into a new folder")
    prepared = f"runs/{source.resolve().name}/prepare"
    done: dict[str, list[str]] = {"published": [], "there": [], "unfinished": []}
    plan = []
    for rel in experiments(source):
        if (target / rel).exists():
            check_compacted(target / rel)  # a published part is intact, or nothing is added
            done["there"].append(rel.as_posix())
        elif ResultsDir(source / rel).complete():
            plan.append(rel)
        else:
            done["unfinished"].append(rel.as_posix())
    for rel in plan:
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        publish(source / rel, target / rel, "runs/prepare" if rel == Path("prepare")
                else prepared)
        done["published"].append(rel.as_posix())
    for name in RECORDS:
        if (source / name).is_file() and not (target / name).exists():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(target / name, (source / name).read_bytes())
            done["published"].append(name)
    return done


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    result = publish_benchmark(Path(sys.argv[1]), Path(sys.argv[2]))
    for key, names in result.items():
        print(f"{key}: {len(names)}" + (f" ({', '.join(names[:6])}"
                                        f"{', ...' if len(names) > 6 else ''})" if names else ""))
