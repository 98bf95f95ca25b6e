"""The render / animate / network commands (bad inputs are clear errors).

``swarmevo.viz.commands.UsageError`` is a ``ValueError``: the CLI prints its
one-line message and exits with code 2 (see ``swarmevo.cli.usage_guard``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from swarmevo import io
from swarmevo.algorithms.island import FitnessRecord
from swarmevo.errors import UsageError
from swarmevo.genome import Genome
from swarmevo.viz import commands


@pytest.fixture
def population_file(tmp_path):
    """4 islands of 3 members; island i's best (fitness i + 10) is member 1."""
    rng = np.random.default_rng(5)
    islands = []
    for i in range(4):
        scores = [float(i), float(i + 10), float(i + 1)]
        islands.append([(Genome.random(rng, "H"), FitnessRecord(s)) for s in scores])
    path = tmp_path / "pop.json"
    io.save_population(path, islands)
    return path, islands


def test_usage_error_is_a_value_error():
    assert issubclass(UsageError, ValueError)


def test_network_from_genome_and_population_files(tmp_path, population_file):
    gpath = tmp_path / "g.json"
    io.save_genome(gpath, Genome.random(np.random.default_rng(0), "P"))
    out = commands.network(gpath, out=tmp_path / "g.png")
    assert Image.open(out).size[0] > 100
    path, islands = population_file
    out = commands.network(path, out=tmp_path / "best.png")
    assert out.is_file()
    out = commands.network(path, index=11, out=tmp_path / "last.png")
    assert out.is_file()


def test_picking_members():
    path_islands = [[commands.Entry(None, f, i, k, None) for k, f in enumerate(fs)]
                    for i, fs in enumerate([[1.0, 3.0], [5.0, 2.0, 5.0]])]
    assert [(e.island, e.position) for e in commands.best_members(path_islands)] == [(0, 1),
                                                                                     (1, 0)]
    best = commands.pick_entry(path_islands, None)
    assert (best.island, best.position) == (1, 0)
    assert commands.pick_entry(path_islands, 3).fitness == 2.0


@pytest.mark.parametrize("index", [-1, 12, 100])
def test_index_out_of_range(tmp_path, population_file, index):
    path, _ = population_file
    with pytest.raises(UsageError, match="out of range"):
        commands.network(path, index=index, out=tmp_path / "x.png")


def test_missing_files(tmp_path):
    with pytest.raises(UsageError, match="no such file"):
        commands.network(tmp_path / "nope.json", out=tmp_path / "x.png")
    with pytest.raises(UsageError, match="no such file"):
        commands.render(population=tmp_path / "nope.json", out=tmp_path / "x.png")
    with pytest.raises(UsageError, match="no such file"):
        commands.animate(population=tmp_path / "nope.json", ticks=5, out=tmp_path / "x.gif")


@pytest.mark.parametrize("text", [
    "{not json",
    json.dumps({"format": "swarmevo-genome", "version": 1, "nodes": [[1, 0.5]]})[:-5],
    json.dumps({"format": "swarmevo-genome", "version": 99, "nodes": [], "links": []}),
    json.dumps({"format": "swarmevo-genome", "version": 1, "nodes": [[1, "x"]], "links": []}),
    json.dumps({"format": "swarmevo-population", "version": 1, "islands": [[{"genome": 3}]]}),
    json.dumps([1, 2, 3]),
])
def test_malformed_files(tmp_path, text):
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    with pytest.raises(UsageError) as info:
        commands.network(bad, out=tmp_path / "x.png")
    assert "\n" not in str(info.value) and str(bad) in str(info.value)
    with pytest.raises(UsageError):
        commands.render(population=bad, out=tmp_path / "x.png")


def test_bad_options(tmp_path, population_file):
    path, _ = population_file
    with pytest.raises(UsageError, match="--out"):
        commands.network(path, out=tmp_path / "x.txt")
    with pytest.raises(UsageError, match="--experiment"):
        commands.render(treatment="H", out=tmp_path / "x.png")
    with pytest.raises(UsageError, match="ticks"):
        commands.animate(ticks=0, out=tmp_path / "x.gif")
    with pytest.raises(UsageError, match="treatment"):
        commands.render(experiment="structural", treatment="nope", out=tmp_path / "x.png")
    with pytest.raises(UsageError):
        commands.render(experiment=str(tmp_path / "missing.toml"), out=tmp_path / "x.png")


def test_fewer_islands_than_robots_cycle(tmp_path):
    rng = np.random.default_rng(1)
    a, b = Genome.random(rng, "P"), Genome.random(rng, "P")
    path = tmp_path / "small.json"
    io.save_population(path, [[(a, FitnessRecord(0.0))], [(b, FitnessRecord(1.0))]])
    assert commands.make_setup(population=path).genomes == [a, b, a, b]


def test_empty_population_file(tmp_path):
    path = tmp_path / "empty.json"
    io.save_population(path, [])
    with pytest.raises(UsageError):
        commands.render(population=path, out=tmp_path / "x.png")
    with pytest.raises(UsageError, match="no genomes"):
        commands.network(path, out=tmp_path / "x.png")


# -- with the real arena (ArenaBatch.scene, docs/design.md) ---------------------------


def test_render_real_arena_pixels(tmp_path):
    from swarmevo.viz.scene import scene_pixel

    out = commands.render(seed=3, tick=20, out=tmp_path / "a.png")
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    batch = commands.make_batch(commands.make_setup(seed=3), 3)
    batch.run(20)
    scene = batch.scene(0)
    for rb in scene["robots"]:
        assert np.abs(img[scene_pixel(scene, rb["x"], rb["y"])] - (0, 0, 255)).max() <= 12
    for st in scene["stations"]:
        want = np.array(st["color"]) * 255
        assert np.abs(img[scene_pixel(scene, st["x"], st["y"])] - want).max() <= 12


def test_animate_real_arena_frames_and_blinking(tmp_path):
    from PIL import ImageSequence

    from swarmevo.viz.scene import scene_pixel

    out = commands.animate(seed=2, ticks=30, stride=5, out=tmp_path / "c.gif")
    with Image.open(out) as im:
        imgs = [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(im)]
    assert len(imgs) == 6
    batch = commands.make_batch(commands.make_setup(seed=2), 2)
    scene = batch.scene(0)  # stations do not move; default schedule: all red blinking
    changed = 0
    for st in scene["stations"]:
        seen = [tuple(img[scene_pixel(scene, st["x"], st["y"])]) for img in imgs]
        changed += all(a != b for a, b in zip(seen[:-1], seen[1:], strict=True))
    # (t + phase) % 10 < 5 flips every 5 ticks whatever the phase; no station runs dry in 30
    assert changed == len(scene["stations"])


def test_render_with_population_and_experiment(tmp_path, population_file):
    path, _ = population_file
    out = commands.render(population=path, experiment="structural", treatment="P",
                          out=tmp_path / "p.png")
    assert Image.open(out).size == (460, 460)
    setup = commands.make_setup(population=path)
    _, islands = population_file
    assert [g for g in setup.genomes] == [isl[1][0] for isl in islands]


# -- through the command line: one line on stderr, exit code 2 ------------------------


def test_usage_guard_turns_viz_errors_into_exit_2(tmp_path, capsys):
    import typer

    from swarmevo.cli import usage_guard

    with pytest.raises(typer.Exit) as info:
        usage_guard(commands.network)(tmp_path / "nope.json", out=tmp_path / "x.png")
    assert info.value.exit_code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no such file" in err


@pytest.mark.parametrize("argv", [
    ["network", "{missing}", "--out", "{tmp}/x.png"],
    ["network", "{pop}", "--index", "99", "--out", "{tmp}/x.png"],
    ["network", "{bad}", "--out", "{tmp}/x.png"],
    ["render", "--population", "{missing}", "--out", "{tmp}/x.png"],
    ["animate", "--population", "{missing}", "--ticks", "5", "--out", "{tmp}/x.gif"],
])
def test_cli_bad_inputs_exit_2(tmp_path, population_file, argv):
    from typer.testing import CliRunner

    from swarmevo.cli import app

    names = {c.name or c.callback.__name__ for c in app.registered_commands}
    if argv[0] not in names:
        pytest.skip(f"`swarmevo {argv[0]}` is not wired into swarmevo.cli yet")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    fill = {"missing": str(tmp_path / "nope.json"), "pop": str(population_file[0]),
            "bad": str(bad), "tmp": str(tmp_path)}
    result = CliRunner().invoke(app, [a.format(**fill) for a in argv])
    assert result.exit_code == 2, result.output
