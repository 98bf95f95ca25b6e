"""Make a benchmark folder from its published copy, so the benchmark resumes on another machine.

    python -m tools.restore_benchmark docs/results/benchmark-v2 runs/benchmark-v2
    swarmevo run benchmark --out runs/benchmark-v2        # from the same directory

A published benchmark (:mod:`tools.publish_benchmark`) holds every finished
experiment compacted, with ``benchmark.json`` and ``tuning/choice.json``; the
run folder it came from, with the checkpoints of the unfinished experiment, may
be gone. This copies the published records and experiments into the new folder
``OUT``, each experiment's ``prepared_dir`` set to the one the benchmark's plan
gives it from here (published paths are relative, the runner's absolute) and its
digests renewed (manifest, and the compaction record, which lists them again and
is checked: the report reads a folder only when both agree), then checks every
copy as ``swarmevo run benchmark`` will: the experiment the plan runs in that folder (else it would be refused as
"a different experiment"), finished, and its files matching their digests. The
benchmark then runs only what was not published; by its seeds the same runs
give the same records, whichever machine makes them (docs/spec.md §5.5).

The published folder is only read; ``OUT`` must not exist. The plan comes from
the definition in ``benchmark.json`` and this build's code: a build that plans
another benchmark from it (a changed default) is refused before anything is
copied. So it runs with the benchmark's code on ``PYTHONPATH`` and uses only what
that code's package has (the helpers it needs beyond it live in tools/).
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from swarmevo.errors import UsageError
from swarmevo.experiment.compact import MARKER, read_record
from swarmevo.experiment.storage import ResultsDir
from tools.publish_variant import _redigest, renew_kept

RECORDS = ("benchmark.json", "tuning/choice.json")
#: the plan's values a restored benchmark must share with the published one
SAME = ("definition", "scale", "replicates", "tuning_replicates", "seeds")


def _plan(record: dict, out: Path):
    from swarmevo.experiment.benchmark import Definition, evaluation_jobs, make_plan

    try:
        d = Definition.model_validate(record["definition"])
        chosen = list(record["algorithms"]) + list(record["floors"])
        plan = make_plan(d, out, record["scale"], record["replicates"], chosen)
        mine = json.loads(json.dumps(plan.record()))
        differ = [k for k in SAME if mine[k] != record[k]]
    except (KeyError, TypeError) as err:
        raise UsageError(f"benchmark.json is not a benchmark's record ({err!r} is not "
                         "as `swarmevo run benchmark` writes it)") from None
    if differ:
        raise UsageError(f"this build plans another benchmark from its definition "
                         f"({', '.join(differ)} differ): restore with the code that made it")
    return plan, evaluation_jobs


def _copy(published: Path, into: Path, found) -> None:
    for name in RECORDS:
        if (published / name).is_file():
            (into / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(published / name, into / name)
    changed = []
    for j in found:
        shutil.copytree(published / j.folder, into / j.folder)
        toml = into / j.folder / "experiment.toml"
        text = toml.read_text("utf-8")
        old = [line for line in text.splitlines() if line.startswith("prepared_dir = ")]
        new = f"prepared_dir = {json.dumps(j.experiment.resolved()['prepared_dir'])}"
        if len(old) == 1 and old[0] != new:
            toml.write_text(text.replace(old[0], new), "utf-8")
            changed.append(toml)
    _redigest(into, changed)
    for j in found:  # a compacted folder's record lists the same files' digests again
        folder = into / j.folder
        if not (folder / MARKER).is_file():
            continue
        touched = {p.relative_to(folder).as_posix() for p in changed
                   if p.is_relative_to(folder)}
        touched |= {m.relative_to(folder).as_posix() for m in folder.rglob("manifest.json")}
        renew_kept(folder, sorted(touched & set(read_record(folder)["kept"])))


def restore_benchmark(published: Path, out: Path) -> list[str]:
    """Copy the published benchmark into the new folder ``out``; returns the
    experiment folders restored (relative), in the order the benchmark runs them."""
    from swarmevo.experiment.runner import claim_output

    published, out = Path(published), Path(out)
    try:
        record = json.loads((published / "benchmark.json").read_text("utf-8"))
    except (OSError, ValueError) as err:
        raise UsageError(f"{published}: no readable benchmark.json ({err})") from None
    if out.exists():
        raise UsageError(f"{out} exists: restore into a new folder")
    out = out.resolve()
    plan, evaluation_jobs = _plan(record, out)
    jobs = [plan.preparation, *plan.tuning]
    choice_path = published / "tuning" / "choice.json"
    if choice_path.is_file():
        jobs += evaluation_jobs(plan, out, json.loads(choice_path.read_text("utf-8")))
    found = [j for j in jobs if (published / j.folder).is_dir()]
    for j in found:
        if not ResultsDir(published / j.folder).complete():
            raise UsageError(f"{published / j.folder}: not finished (a published part is)")
    # made beside OUT and renamed at the end: a refused restore leaves no OUT behind
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.restoring-", dir=out.parent))
    try:
        _copy(published, staging, found)
        for j in found:
            rd = ResultsDir(staging / j.folder)
            claim_output(rd, j.experiment)  # the benchmark's own check: OutputDirError if not
            digests = rd.digests() or {}
            rd.verify(sorted(digests), digests)
    except BaseException:
        shutil.rmtree(staging)  # made by this call, holds nothing else
        raise
    staging.rename(out)
    return [j.folder for j in found]


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m tools.restore_benchmark PUBLISHED OUT", file=sys.stderr)
        return 2
    try:
        done = restore_benchmark(Path(argv[0]), Path(argv[1]))
    except (ValueError, UsageError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"restored {len(done)} experiments into {argv[1]}; resume from this directory "
          f"with: swarmevo run benchmark --out {argv[1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
