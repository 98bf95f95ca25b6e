"""Publish a benchmark folder under docs/results, part by part as its experiments finish.

    python -m tools.publish_benchmark runs/benchmark-v2 docs/results/benchmark-v2

A benchmark (``swarmevo run benchmark``, docs/spec.md §5.5) is one folder of
experiment folders: ``prepare/``, ``tuning/ALGORITHM/CONFIGURATION/``,
``evaluation/ALGORITHM-nSIZE/``, with ``benchmark.json`` and, once tuning is
done, ``tuning/choice.json``. Each call copies what has finished and is not yet
in the target, each experiment as :func:`tools.publish_variant.publish` does
(compacted: config, manifest, windows, and the prepared pairs of ``prepare/``;
an absolute ``prepared_dir`` becomes ``runs/NAME/prepare``, where ``swarmevo run
benchmark --out runs/NAME`` writes it). An evaluation experiment also keeps the
report's summaries of the records the compaction prunes, made from the full
folder: its rows of the gene flow (``gene_flow.csv``) and its runs' final genome
sizes (``final_genome_size.csv``). What is already
published must still be intact and the records the same as the source's
(:func:`same_record`), or nothing is copied: the call never replaces or deletes a published file.

    python -m tools.publish_benchmark --summaries-from REPORT TARGET

gives the published evaluation experiments that lack them (published before they
were kept) their rows of the benchmark report in the folder REPORT, made from the
full folders (its ``gene_flow.csv`` and ``recovery.csv``), each file added to the
folder's compaction record with its SHA-256; nothing else in the folder changes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from tempfile import TemporaryDirectory

from swarmevo.experiment.compact import check_compacted
from swarmevo.experiment.storage import ResultsDir
from swarmevo.io import atomic_write_bytes
from tools.publish_variant import publish, renew_kept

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
        if theirs.exists() and (not mine.is_file() or not same_record(name, mine, theirs)):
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
    record = json.loads((source / "benchmark.json").read_text("utf-8"))
    for rel in plan:
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        publish(source / rel, target / rel, "runs/prepare" if rel == Path("prepare")
                else prepared, extra=_summaries(source / rel, rel, record))
        done["published"].append(rel.as_posix())
    for name in RECORDS:
        if (source / name).is_file() and not (target / name).exists():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(target / name, (source / name).read_bytes())
            done["published"].append(name)
    return done


def same_record(name: str, mine: Path, theirs: Path) -> bool:
    """Whether two copies of a benchmark record say the same. ``tuning/choice.json``
    lists the configurations of the algorithms of each call of ``swarmevo run
    benchmark --algorithms`` after those of the earlier calls, so the same choice
    can be written in another order: its table is compared as a set. The
    published copy is never rewritten."""
    a, b = mine.read_bytes(), theirs.read_bytes()
    if a == b or name != "tuning/choice.json":
        return a == b
    try:
        x, y = json.loads(a), json.loads(b)
        rows = [sorted(json.dumps(r, sort_keys=True) for r in d.pop("configurations"))
                for d in (x, y)]
    except (ValueError, TypeError, AttributeError, KeyError, RecursionError):
        return False
    return x == y and rows[0] == rows[1]


def _experiment(rel: Path, record: dict) -> tuple[str, int] | None:
    """(algorithm, size) of an evaluation folder ``evaluation/ALGORITHM-nSIZE``."""
    if len(rel.parts) != 2 or rel.parts[0] != "evaluation":
        return None
    for a in list(record.get("algorithms", [])) + list(record.get("floors", [])):
        for n in record.get("sizes", []):
            if rel.parts[1] == f"{a}-n{n}":
                return a, int(n)
    return None


def _summaries(folder: Path, rel: Path, record: dict) -> dict[str, bytes] | None:
    """The report's summaries of an evaluation experiment's pruned records (its gene
    flow and final genome sizes), made from the full ``folder``."""
    from swarmevo.analysis.benchmark import GENE_FLOW_FILE, experiment_gene_flow
    from swarmevo.analysis.load import load_results
    from swarmevo.analysis.recovery import FINAL_GENOME_SIZE_FILE, final_genome_size

    key = _experiment(rel, record)
    if key is None:
        return None
    res = load_results(folder)
    files = {GENE_FLOW_FILE: experiment_gene_flow(*key, res).to_csv(index=False)}
    size = final_genome_size(res)
    if size is not None:
        files[FINAL_GENOME_SIZE_FILE] = size.to_csv(index=False)
    return {name: text.encode("utf-8") for name, text in files.items()}


def _from_report(report: Path, rel: Path, key: tuple[str, int], folder: Path) -> dict[str, bytes]:
    """An experiment's summaries from a benchmark report's tables, checked as the
    report reads them."""
    import pandas as pd

    from swarmevo.analysis.benchmark import GENE_FLOW_FILE, read_kept_gene_flow
    from swarmevo.analysis.load import load_results
    from swarmevo.analysis.recovery import (
        FINAL_GENOME_SIZE_COLUMNS,
        FINAL_GENOME_SIZE_FILE,
        read_kept_genome_size,
    )

    res = load_results(folder)
    flow = pd.read_csv(report / GENE_FLOW_FILE)
    flow = flow[(flow["algorithm"] == key[0]) & (flow["size"] == key[1])]
    files = {GENE_FLOW_FILE: flow.to_csv(index=False)}
    recovery = pd.read_csv(report / "recovery.csv")
    if "final_genome_size" in recovery.columns:
        mine = recovery[(recovery["algorithm"] == key[0]) & (recovery["size"] == key[1])]
        size = (mine.rename(columns={"condition": "treatment"})[FINAL_GENOME_SIZE_COLUMNS]
                .drop_duplicates(["treatment", "replicate"]))
        size = size.sort_values(["treatment", "replicate"])  # as final_genome_size's groupby
        if size["final_genome_size"].notna().any():
            files[FINAL_GENOME_SIZE_FILE] = size.to_csv(index=False)
    with TemporaryDirectory(dir=folder.parent) as scratch:  # read as the report will
        for name, text in files.items():
            (Path(scratch) / name).write_text(text, "utf-8")
        read_kept_gene_flow(Path(scratch) / GENE_FLOW_FILE, *key,
                                      [t.name for t in res.treatments])
        if FINAL_GENOME_SIZE_FILE in files:
            read_kept_genome_size(Path(scratch) / FINAL_GENOME_SIZE_FILE, res)
    return {name: text.encode("utf-8") for name, text in files.items()}


def add_summaries(target: Path, report: Path) -> list[str]:
    """Give each published evaluation experiment of ``target`` that lacks the kept
    summaries its rows of the benchmark report in the folder ``report`` (made from
    the full folders); returns the folders given them."""
    from swarmevo.analysis.benchmark import GENE_FLOW_FILE

    target = Path(target)
    record = json.loads((target / "benchmark.json").read_text("utf-8"))
    plan = []
    for rel in experiments(target):
        key = _experiment(rel, record)
        # the record, not the file, says what is kept: a file written by a cut-off call
        # and not yet in the record is written again
        if key is None or GENE_FLOW_FILE in check_compacted(target / rel):
            continue
        plan.append((rel, _from_report(Path(report), rel, key, target / rel)))
    done = []
    for rel, files in plan:  # every folder's rows found and checked before any is written
        folder = target / rel
        for name, data in files.items():
            atomic_write_bytes(folder / name, data)
        renew_kept(folder, sorted(files))
        done.append(rel.as_posix())
    return done


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--summaries-from":
        added = add_summaries(Path(sys.argv[3]), Path(sys.argv[2]))
        print(f"summaries added: {len(added)}" + (f" ({', '.join(added)})" if added else ""))
        raise SystemExit(0)
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    result = publish_benchmark(Path(sys.argv[1]), Path(sys.argv[2]))
    for key, names in result.items():
        print(f"{key}: {len(names)}" + (f" ({', '.join(names[:6])}"
                                        f"{', ...' if len(names) > 6 else ''})" if names else ""))
