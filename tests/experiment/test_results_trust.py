"""Results nothing deletes and nobody edits unseen (docs/design.md "Results").

A results folder's manifest lists the SHA-256 of every file the report reads;
resume and ``swarmevo report`` check them (a changed or swapped file is one
line and exit 2, naming it); a compaction record deletes only what it and the
manifest both list with matching digests, and only under ``--compact``.
One sweep of one variant is run once per module; each test works on a copy.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from swarmevo.cli import app
from swarmevo.errors import OutputDirError, UsageError
from swarmevo.experiment.compact import compact, pending
from swarmevo.experiment.storage import ChangedFileError, ResultsDir, file_digest
from swarmevo.experiment.sweep import load_sweeps, run_sweeps

from .helpers import write_tiny

# The base value of the tiny experiment: the sweep has the base variant only.
VARY = "ea.survivor_ties=discard"


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> tuple[Path, Path]:
    """(the experiment file, a finished sweep folder of one variant, ``base``)."""
    root = tmp_path_factory.mktemp("trust")
    path = write_tiny(root, ticks=2500, window=2500)
    out = root / "sweep"
    run_sweeps(load_sweeps(str(path), vary=[VARY], replicates=1), out, workers=1,
               quiet=True, say=lambda _: None)
    return path, out


@pytest.fixture
def sweep(made, tmp_path) -> tuple[str, Path]:
    path, out = made
    copy = tmp_path / "sweep"
    shutil.copytree(out, copy)
    return str(path), copy


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _sweep_args(path: str, out: Path) -> list[str]:
    return ["sweep", path, "--vary", VARY, "--replicates", "1", "--workers", "1",
            "--out", str(out), "--quiet"]


def _one_line_exit_2(result, *words: str) -> None:
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("swarmevo: error: "), result.output
    for w in words:
        assert w in lines[0], result.output


# -- the manifest -------------------------------------------------------------------

def test_the_manifest_lists_a_digest_of_every_file_the_report_reads(sweep):
    _, out = sweep
    base = out / "base"
    data = json.loads((base / "manifest.json").read_text())
    assert data["version"] == 2 and data["complete"]
    listed = set(data["files"])
    expected = {"experiment.toml", "plan.json", "windows.parquet", "evaluations.parquet",
                "lineage.parquet", "migrations.parquet"}
    for t in ("H-Rec-Struct", "P"):
        expected |= {f"parts/{t}/0.{w}.parquet"
                     for w in ("windows", "evaluations", "lineage", "migrations")}
        expected.add(f"populations/{t}/0.json")
    assert listed == expected
    for name, digest in data["files"].items():
        assert file_digest(base / name) == digest, name


def _edit_window_value(path: Path) -> None:
    df = pd.read_parquet(path)
    df.loc[0, "performance"] += 1000
    df.to_parquet(path, index=False)


def _swap_populations(base: Path) -> None:
    a, b = base / "populations" / "P" / "0.json", base / "populations" / "H-Rec-Struct" / "0.json"
    data_a, data_b = a.read_bytes(), b.read_bytes()
    a.write_bytes(data_b)
    b.write_bytes(data_a)


@pytest.mark.parametrize("edit, name", [
    (lambda b: _edit_window_value(b / "windows.parquet"), "windows.parquet"),
    (lambda b: _edit_window_value(b / "parts" / "P" / "0.windows.parquet"),
     "parts/P/0.windows.parquet"),
    (_swap_populations, "populations/"),
    (lambda b: (b / "experiment.toml").write_text(
        (b / "experiment.toml").read_text().replace('description = "test experiment"',
                                                      'description = "edited"')),
     "experiment.toml"),
    (lambda b: (b / "populations" / "P" / "7.json").write_text("{}"), None),
])
def test_report_refuses_a_changed_or_swapped_file_naming_it(sweep, edit, name):
    _, out = sweep
    base = out / "base"
    edit(base)
    runner = CliRunner()
    r = runner.invoke(app, ["report", str(base), "--format", "png"])
    if name is None:  # a per-run file no record lists is not read, and said so
        assert r.exit_code == 0, r.output
        assert "not in the manifest" in r.output
        return
    _one_line_exit_2(r, name)
    _one_line_exit_2(runner.invoke(app, ["report", str(out), "--format", "png"]), name)


def test_resume_refuses_a_changed_run_file_and_rebuilds_a_changed_combined_table(sweep):
    path, out = sweep
    base = out / "base"
    runner = CliRunner()
    original = (base / "windows.parquet").read_bytes()
    _edit_window_value(base / "windows.parquet")  # derived from the parts: rebuilt
    r = runner.invoke(app, _sweep_args(path, out))
    assert r.exit_code == 0, r.output
    assert (base / "windows.parquet").read_bytes() == original
    _swap_populations(base)  # a run's own file: refused, not silently redone
    before = _files(base)
    _one_line_exit_2(runner.invoke(app, _sweep_args(path, out)), "populations/")
    run = ["run", path, "--replicates", "1", "--workers", "1", "--out", str(base), "--quiet"]
    _one_line_exit_2(runner.invoke(app, run), "populations/")
    assert _files(base) == before


def test_a_folder_without_digests_is_reported_with_a_warning(sweep):
    _, out = sweep
    base = out / "base"
    data = json.loads((base / "manifest.json").read_text())
    del data["files"]
    data["version"] = 1  # as published folders written before digests
    (base / "manifest.json").write_text(json.dumps(data))
    r = CliRunner().invoke(app, ["report", str(base), "--format", "png"])
    assert r.exit_code == 0, r.output
    assert "no manifest digests" in r.output
    (base / "manifest.json").unlink()
    r = CliRunner().invoke(app, ["report", str(base), "--format", "png"])
    assert r.exit_code == 0 and "no manifest digests" in r.output


def test_published_compacted_folders_are_verified_by_their_records():
    from swarmevo.analysis.load import verify_folder

    root = Path(__file__).resolve().parents[2] / "docs" / "results" / "v2.1-assumptions"
    folders = sorted(p.parent for p in root.glob("*/*/compacted.json"))
    assert folders
    for folder in folders[:3]:
        digests, warnings = verify_folder(folder)
        assert digests is not None and "windows.parquet" in digests and not warnings


# -- compaction records ---------------------------------------------------------------

def test_a_marker_that_lists_nothing_deletes_nothing(sweep):
    path, out = sweep
    base = out / "base"
    before = _files(base)
    (base / "compacted.json").write_text(json.dumps(
        {"format": "swarmevo-compacted", "version": 2, "kept": {}}))
    runner = CliRunner()
    for extra in ([], ["--compact"]):
        _one_line_exit_2(runner.invoke(app, [*_sweep_args(path, out), *extra]),
                         "compacted.json", "nothing was deleted")
    before["compacted.json"] = (base / "compacted.json").read_bytes()
    assert _files(base) == before


def test_a_version_1_marker_with_the_right_kept_files_deletes_nothing(sweep):
    path, out = sweep
    base = out / "base"
    kept = {n: file_digest(base / n) for n in ("experiment.toml", "manifest.json",
                                               "windows.parquet")}
    (base / "compacted.json").write_text(json.dumps(
        {"format": "swarmevo-compacted", "version": 1, "kept": kept}))
    before = _files(base)
    r = CliRunner().invoke(app, [*_sweep_args(path, out), "--compact"])
    assert r.exit_code == 0, r.output
    assert _files(base) == before  # skipped as compacted, but it lists nothing to delete


def test_compact_deletes_only_listed_files_after_their_digests_match(sweep):
    path, out = sweep
    base = out / "base"
    (base / "notes.txt").write_text("mine")  # no record lists it: never deleted
    manifest = json.loads((base / "manifest.json").read_text())
    r = CliRunner().invoke(app, [*_sweep_args(path, out), "--compact"])
    assert r.exit_code == 0, r.output
    left = sorted(_files(base))
    assert left == [".lock", "compacted.json", "experiment.toml", "manifest.json", "notes.txt",
                    "windows.parquet"]
    record = json.loads((base / "compacted.json").read_text())
    assert set(record["pruned"]) == set(manifest["files"]) - set(record["kept"])
    assert all(manifest["files"][n] == d for n, d in record["pruned"].items())
    assert not (base / "parts").exists() and not (base / "checkpoints").exists()
    r = CliRunner().invoke(app, ["report", str(out), "--format", "png"])
    assert r.exit_code == 0, r.output


def test_a_changed_file_is_never_compacted_away(sweep):
    path, out = sweep
    base = out / "base"
    _edit_window_value(base / "parts" / "P" / "0.windows.parquet")
    before = _files(base)
    with pytest.raises(ChangedFileError, match="0.windows.parquet"):
        compact(base)
    assert _files(base) == before and not (base / "compacted.json").exists()


def test_a_cut_off_compaction_is_finished_only_by_compact(sweep):
    path, out = sweep
    base = out / "base"
    before = _files(base)
    # a record written as compact writes it, the deleting cut off before it began
    kept = ("experiment.toml", "manifest.json", "windows.parquet")
    listed = json.loads((base / "manifest.json").read_text())["files"]
    (base / "compacted.json").write_text(json.dumps({
        "format": "swarmevo-compacted", "version": 2,
        "kept": {n: file_digest(base / n) for n in kept},
        "pruned": {n: d for n, d in listed.items() if n not in kept}}))
    lines: list[str] = []
    run_sweeps(load_sweeps(path, vary=[VARY], replicates=1), out, workers=1, quiet=True,
               say=lines.append)  # without compact: nothing deleted, and said so
    assert "not yet deleted" in lines[-1]
    assert {n: b for n, b in _files(base).items() if n != "compacted.json"} == before
    assert pending(base)
    r = CliRunner().invoke(app, [*_sweep_args(path, out), "--compact"])
    assert r.exit_code == 0, r.output
    assert not pending(base) and not (base / "parts").exists()


def _marker_names(base: Path) -> st.SearchStrategy:
    real = sorted(p.relative_to(base).as_posix() for p in base.rglob("*") if p.is_file())
    return st.sampled_from([*real, "../x", "/etc/hostname", "", ".", "parts/../plan.json",
                            "a\\b", "parts", "populations/P"])


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_compaction_records_never_delete_an_unproven_file(sweep, data, tmp_path_factory):
    _, out = sweep
    base = tmp_path_factory.mktemp("fuzz") / "base"
    shutil.copytree(out / "base", base)
    before = _files(base)
    listed = json.loads((base / "manifest.json").read_text())["files"]
    names = _marker_names(base)
    digest = st.one_of(st.sampled_from(sorted(set(listed.values()))),
                       st.text("0123456789abcdef", min_size=64, max_size=64),
                       st.just("nope"), st.integers(), st.none())
    table = st.dictionaries(names, digest, max_size=8)
    record = data.draw(st.one_of(
        st.fixed_dictionaries({"format": st.just("swarmevo-compacted"),
                               "version": st.sampled_from([1, 2, 3, "2"]),
                               "kept": st.one_of(table, st.just({}), st.lists(names)),
                               "pruned": st.one_of(table, st.none())}),
        st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
        st.lists(st.integers(), max_size=3)))
    (base / "compacted.json").write_text(json.dumps(record))
    try:
        compact(base)
    except UsageError:
        pass
    after = _files(base)
    for name in set(before) - set(after):  # everything deleted was proven deletable
        assert isinstance(record, dict) and record.get("version") == 2
        assert record["pruned"][name] == listed[name] == file_digest_bytes(before[name])
        assert name not in ("experiment.toml", "manifest.json", "windows.parquet")


def file_digest_bytes(data: bytes) -> str:
    import hashlib

    return hashlib.sha256(data).hexdigest()


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_manifests_are_read_or_refused_in_one_line(sweep, data, tmp_path_factory):
    """A manifest edited any way: resume and report either work or are usage
    errors; the resume check never deletes a file."""
    from swarmevo.analysis.load import ResultsError, verify_folder

    _, out = sweep
    base = tmp_path_factory.mktemp("fuzzm") / "base"
    shutil.copytree(out / "base", base)
    doc = json.loads((base / "manifest.json").read_text())
    key = data.draw(st.sampled_from(["files", "finished", "complete", "version", "format"]))
    value = data.draw(st.one_of(
        st.none(), st.integers(), st.text(max_size=10), st.lists(st.integers(), max_size=3),
        st.dictionaries(st.sampled_from(["windows.parquet", "../x", "parts/P/0.windows.parquet",
                                         "/abs", "experiment.toml"]),
                        st.one_of(st.text("0123456789abcdef", min_size=64, max_size=64),
                                  st.integers()), max_size=4)))
    doc[key] = value
    (base / "manifest.json").write_text(json.dumps(doc))
    before = set(_files(base))
    results = ResultsDir(base)
    for check in (results.finished, results.digests, lambda: verify_folder(base)):
        try:
            check()
        except (UsageError, ResultsError):
            pass
    assert set(_files(base)) == before


def test_compact_refuses_a_folder_whose_manifest_lists_no_digests(sweep):
    _, out = sweep
    base = out / "base"
    data = json.loads((base / "manifest.json").read_text())
    del data["files"]
    (base / "manifest.json").write_text(json.dumps(data))
    before = _files(base)
    with pytest.raises(OutputDirError, match="no digests"):
        compact(base)
    assert _files(base) == before
