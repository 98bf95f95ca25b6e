"""Hostile genome and population files: one GenomeFormatError (exit 2 and one line
from the CLI) within a time limit, never another exception, a hang or a blow-up."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmevo import io
from swarmevo.algorithms.island import FitnessRecord
from swarmevo.genome import Genome
from swarmevo.io import GenomeFormatError, load_genome, load_population

from ..experiment.helpers import write_tiny

LIMIT_S = 5.0  # any file below: an answer well within this


def _genome() -> Genome:
    return Genome.random(np.random.default_rng(3), "H", hidden=3)


def genome_doc() -> dict:
    return io.genome_to_dict(_genome())


def population_doc() -> dict:
    rng = np.random.default_rng(4)
    islands = [[(Genome.random(rng, "H", hidden=2), FitnessRecord(float(k), 0.5, 0.25))
                for k in range(2)] for _ in range(2)]
    return io.population_to_dict(islands, metadata={"treatment": "H"})


_NESTED: dict[str, tuple[int, object]] = {}


def _nest(value, depth: int) -> str:
    """A marker that :func:`_dumps` writes as ``value`` in ``depth`` lists (json.dumps
    itself cannot write that deep)."""
    marker = f"@@nest{len(_NESTED)}@@"
    _NESTED[marker] = (depth, value)
    return marker


def _dumps(doc) -> str:
    text = json.dumps(doc)
    while "@@nest" in text:
        for marker, (depth, value) in list(_NESTED.items()):
            text = text.replace(f'"{marker}"', "[" * depth + json.dumps(value) + "]" * depth)
    return text


def _expect_error(path: Path, loader=None) -> GenomeFormatError:
    start = time.monotonic()
    with pytest.raises(GenomeFormatError) as info:
        (loader or load_population)(path)
    assert time.monotonic() - start < LIMIT_S
    message = str(info.value)
    assert "\n" not in message and len(message) < 500 and str(path) in message
    return info.value


# -- the reported cases ---------------------------------------------------------------


def test_json_nested_1000_deep(tmp_path):
    path = tmp_path / "deep.json"
    doc = population_doc()
    doc["metadata"] = _nest(0, 1000)
    path.write_text(_dumps(doc))
    _expect_error(path)  # was RecursionError
    path.write_text("[" * 100_000 + "]" * 100_000)
    _expect_error(path, load_genome)


def test_integer_of_400_digits(tmp_path):
    path = tmp_path / "big.json"
    doc = genome_doc()
    doc["links"][0][2] = 10**400
    path.write_text(json.dumps(doc))
    assert "out of range" in str(_expect_error(path, load_genome))  # was OverflowError
    doc["links"][0][2] = "@@digits@@"  # more digits than Python reads from text
    path.write_text(json.dumps(doc).replace('"@@digits@@"', "9" * 5000))
    _expect_error(path, load_genome)


@pytest.mark.parametrize(("key", "value"), [("n_inputs", 2_000_000_000),
                                            ("n_inputs", 100_000), ("n_outputs", 10_000_000),
                                            ("id_space", 2_000_000_000)])
def test_huge_declared_layout(tmp_path, key, value):
    path = tmp_path / "wide.json"
    doc = population_doc()
    doc["layout"][key] = value
    path.write_text(json.dumps(doc))
    assert "above the limit" in str(_expect_error(path))  # was MemoryError / a hang


def test_genome_size_bounds(tmp_path):
    path = tmp_path / "many.json"
    doc = genome_doc()
    doc["nodes"] = [[i, 0.0] for i in range(io.MAX_NODES + 1)]
    path.write_text(json.dumps(doc))
    assert "more than" in str(_expect_error(path, load_genome))


@pytest.mark.parametrize("what", ["missing", "folder"])
def test_missing_or_folder(tmp_path, what):
    path = tmp_path / "x.json"
    if what == "folder":
        path.mkdir()
    _expect_error(path)
    _expect_error(path, load_genome)


# -- the CLI: exit 2, one line, in bounded time ---------------------------------------


def _cli(*argv: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "SWARMEVO_DEBUG": ""}
    env.pop("SWARMEVO_DEBUG")
    return subprocess.run([sys.executable, "-m", "swarmevo.cli", *argv], capture_output=True,
                          text=True, timeout=timeout, env=env)


def _files_that_hung(tmp_path: Path) -> list[Path]:
    out = []
    doc = genome_doc()  # every weight and bias 1e308: infinite line widths
    doc["links"] = [[s, d, 1e308] for s, d, _ in doc["links"]]
    doc["nodes"] = [[i, 1e308] for i, _ in doc["nodes"]]
    out.append(tmp_path / "w308.json")
    out[-1].write_text(json.dumps(doc))
    for key, value in (("n_inputs", 100_000), ("n_outputs", 10_000_000)):
        pop = population_doc()
        pop["layout"][key] = value
        out.append(tmp_path / f"{key}.json")
        out[-1].write_text(json.dumps(pop))
    g = {"format": "swarmevo-genome", "version": 1,
         "nodes": [[i, 0.0] for i in range(1000)],
         "links": [[s, d, 0.5] for s in range(1000) for d in range(12)]}
    out.append(tmp_path / "dense.json")
    out[-1].write_text(json.dumps(g))
    return out


def test_network_command_never_hangs(tmp_path):
    files = _files_that_hung(tmp_path)
    res = _cli("network", str(files[0]), "--out", str(tmp_path / "a.png"))
    assert res.returncode == 0, res.stderr  # drawable: now it draws, quickly
    for f in files[1:]:
        res = _cli("network", str(f), "--out", str(tmp_path / "b.png"))
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("swarmevo: error:"), res.stderr


def test_cli_hostile_genome_files_exit_2(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 5000 + "]" * 5000)
    big = tmp_path / "big.json"
    doc = genome_doc()
    doc["links"][0][2] = 10**400
    big.write_text(json.dumps(doc))
    wide = tmp_path / "wide.json"
    pop = population_doc()
    pop["layout"]["n_inputs"] = 2_000_000_000
    wide.write_text(json.dumps(pop))
    for f in (deep, big, wide):
        for argv in (["network", str(f), "--out", str(tmp_path / "x.png")],
                     ["render", "--population", str(f), "--out", str(tmp_path / "x.png")]):
            res = _cli(*argv)
            lines = res.stderr.strip().splitlines()
            assert res.returncode == 2 and len(lines) == 1, (argv, res.stderr)
            assert "Traceback" not in res.stderr


def test_out_read_only_or_under_a_file(tmp_path):
    g = tmp_path / "g.json"
    io.save_genome(g, _genome())
    a_file = tmp_path / "plain"
    a_file.write_text("x")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        targets = [a_file / "x.png", a_file / "sub" / "x.png"]
        if not os.access(locked, os.W_OK):  # (root can write anywhere)
            targets.append(locked / "x.png")
        for out in targets:
            res = _cli("network", str(g), "--out", str(out))
            lines = res.stderr.strip().splitlines()
            assert res.returncode == 2 and len(lines) == 1, res.stderr
            assert str(out) in lines[0]
        exp = write_tiny(tmp_path, ticks=100, window=50)
        for out in (a_file / "r", a_file):
            res = _cli("run", str(exp), "--quiet", "--out", str(out))
            lines = res.stderr.strip().splitlines()
            assert res.returncode == 2 and len(lines) == 1, res.stderr
            assert str(a_file) in lines[0]
    finally:
        locked.chmod(0o700)


# -- fuzzing: mutations of valid files -------------------------------------------------


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


HOSTILE = [None, True, -1, 0, 1.5, -0.0, 2**31, 2**63, 10**400, 1e308, -1e308, "x", "", "@@digits@@",
           [], {}, [[1, 2]], {"format": "swarmevo-genome"}]


@st.composite
def mutated(draw, base):
    doc = copy.deepcopy(base)
    paths = list(_paths(doc))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["delete", "replace", "nest", "huge-list"]))
        if not path:
            doc = draw(st.sampled_from(HOSTILE)) if action != "nest" else _nest(doc, 1000)
            break
        parent = doc
        try:
            for k in path[:-1]:
                parent = parent[k]
            key = path[-1]
            if action == "delete":
                del parent[key]
            elif action == "replace":
                parent[key] = draw(st.sampled_from(HOSTILE))
            elif action == "nest":
                parent[key] = _nest(parent[key], draw(st.sampled_from([50, 990, 3000])))
            else:
                parent[key] = [parent[key]] * draw(st.sampled_from([2, 1000]))
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation removed this place
    text = _dumps(doc).replace('"@@digits@@"', "7" * 4400)
    if draw(st.booleans()):
        text = text[: draw(st.integers(0, len(text)))]
    return text


def _check(tmp_path: Path, text: str, loader) -> None:
    path = tmp_path / "fuzz.json"
    path.write_text(text)
    start = time.monotonic()
    try:
        loader(path)
    except GenomeFormatError as err:
        assert "\n" not in str(err) and len(str(err)) < 1000
    assert time.monotonic() - start < LIMIT_S


FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(text=mutated(genome_doc()))
def test_fuzz_genome_files(tmp_path, text):
    _check(tmp_path, text, load_genome)


@FUZZ
@given(text=mutated(population_doc()))
def test_fuzz_population_files(tmp_path, text):
    _check(tmp_path, text, load_population)


# -- the CLI tells usage errors from bugs ----------------------------------------------


def test_a_bug_is_an_internal_error_not_a_usage_error(monkeypatch, capsys):
    import typer

    from swarmevo.cli import usage_guard
    from swarmevo.errors import UsageError

    def buggy():
        raise ValueError("an internal invariant broke")

    def buggy_key():
        return {}["nope"]

    def user():
        raise UsageError("you asked for the impossible\nsecond line")

    def bad_file():
        raise GenomeFormatError("genome file g.json: not valid JSON")

    monkeypatch.delenv("SWARMEVO_DEBUG", raising=False)
    for func, code, words in ((buggy, 1, "internal error"), (buggy_key, 1, "internal error"),
                              (user, 2, "you asked for the impossible"),
                              (bad_file, 2, "not valid JSON")):
        with pytest.raises(typer.Exit) as info:
            usage_guard(func)()
        assert info.value.exit_code == code
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and words in err
        if code == 1:
            assert "SWARMEVO_DEBUG=1" in err
    monkeypatch.setenv("SWARMEVO_DEBUG", "1")
    with pytest.raises(ValueError, match="invariant"):
        usage_guard(buggy)()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    assert "not a regular file" in str(_expect_error(fifo, load_genome))
    _expect_error(fifo)


def test_island_state_with_wrong_types_is_a_format_error():
    from swarmevo.algorithms.island import Island, IslandParams

    island = Island.random(IslandParams(mu=3), 2)
    island.next_offspring()
    d = io.island_state_to_dict(island)
    for path, value in ((("pending", "info", "mate_similarity"), "x"),
                        (("pending", "info", "parent"), -1), (("pending", "info", "recombinant"), 1),
                        (("params", "layout", "n_inputs"), 10**9), (("members",), {}),
                        (("generator", "state"), None), (("params", "mu"), "three")):
        broken = copy.deepcopy(d)
        target = broken
        for k in path[:-1]:
            target = target[k]
        target[path[-1]] = value
        with pytest.raises(GenomeFormatError):
            io.island_state_from_dict(broken)


def test_file_size_bound(tmp_path, monkeypatch):
    path = tmp_path / "g.json"
    io.save_genome(path, _genome())
    monkeypatch.setattr(io.files, "MAX_FILE_BYTES", 10)
    assert "larger than 10 bytes" in str(_expect_error(path, load_genome))


# -- files of experiments: population files, checkpoints --------------------------------

def test_a_deeply_nested_population_file_of_an_experiment_is_one_line(tmp_path):
    from swarmevo.errors import ConfigError
    from swarmevo.experiment.populations import read_populations

    deep = tmp_path / "deep.json"
    deep.write_text('{"format": "swarmevo-population", "version": 1, "metadata": '
                    + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(ConfigError, match="nested too deeply"):
        read_populations(deep, "treatment a")
    exp = tmp_path / "deep.toml"
    exp.write_text(write_tiny(tmp_path).read_text().replace(
        'name = "P"\nnetwork = "P"\nstructural = false\nrecombination = false\n'
        'population = "random"', 'name = "P"\nnetwork = "P"\nstructural = false\n'
        'recombination = false\npopulation = "deep.json"'))
    assert "deep.json" in exp.read_text()
    start = time.monotonic()
    res = _cli("run", str(exp), "--out", str(tmp_path / "out"), "--quiet", "--workers", "1")
    assert time.monotonic() - start < 60
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "nested too deeply" in lines[0], \
        res.stderr


def _checkpoint_with(tmp_path, edit) -> Path:
    """A real checkpoint whose one array member ``edit`` rewrites (bytes -> bytes)."""
    import zipfile

    from swarmevo.experiment.storage import write_checkpoint

    good = tmp_path / "good.npz"
    write_checkpoint(good, {"x": np.zeros(3)}, {"experiment": "e"})
    with zipfile.ZipFile(good) as z:
        members = {n: z.read(n) for n in z.namelist()}
    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(bad, "w") as z:
        for name, data in members.items():
            if name == "a0.npy":
                data, kind = edit(data)
                z.writestr(name, data, compress_type=kind)
            else:
                z.writestr(name, data)
    return bad


@pytest.mark.parametrize("edit, words", [
    # the header claims 800 GB of float64, the member holds 24 bytes
    (lambda d: (d.replace(b"(3,)", b"(100000000000,)".ljust(4)), 0), "claims 800000000000"),
    (lambda d: (d.replace(b"(3,)", b"(2,)"), 0), "claims 16"),
    (lambda d: (d, 8), "compressed"),  # a deflated member could be a zip bomb
    (lambda d: (d[:5], 0), "not a readable checkpoint"),
])
def test_a_checkpoint_member_claiming_more_than_it_holds_is_refused_before_allocating(
        tmp_path, edit, words):
    import zipfile

    from swarmevo.experiment.storage import CheckpointError, read_checkpoint

    path = _checkpoint_with(tmp_path, lambda d: (edit(d)[0], zipfile.ZIP_DEFLATED
                                                 if edit(d)[1] else zipfile.ZIP_STORED))
    start = time.monotonic()
    with pytest.raises(CheckpointError, match=words):
        read_checkpoint(path, {"experiment": "e"})
    assert time.monotonic() - start < LIMIT_S
