"""Versioned genome and population files; malformed input raises GenomeFormatError."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.genome import Genome, LinkGene, NeuronLayout, NodeGene
from swarmevo.io import (
    GenomeFormatError,
    Population,
    genome_from_dict,
    genome_to_dict,
    island_state_from_dict,
    island_state_to_dict,
    load_genome,
    load_population,
    population_from_dict,
    population_to_dict,
    save_genome,
    save_population,
)


def small_genome() -> Genome:
    return Genome([NodeGene(3, 0.25)], [LinkGene(1000, 3, -0.5), LinkGene(3, 1012, 0.1)])


def population_data() -> dict:
    rng = np.random.default_rng(0)
    islands = [[(Genome.random(rng), FitnessRecord(float(k), 1.5, 3.0)) for k in range(3)]
               for _ in range(3)]
    return population_to_dict(islands, metadata={"treatment": "H"})


def test_genome_file_round_trip(tmp_path):
    g = Genome.random(np.random.default_rng(1))
    path = tmp_path / "g.json"
    save_genome(path, g)
    data = json.loads(path.read_text())
    assert data["format"] == "swarmevo-genome" and data["version"] == 1
    assert load_genome(path) == g
    assert genome_to_dict(small_genome())["nodes"] == [[3, 0.25]]


def test_population_file_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    island = Island.random(IslandParams(mu=4), rng)
    for _ in range(5):
        island.next_offspring()
        island.report(float(rng.integers(5)))
    other = [(small_genome(), FitnessRecord(2.0, 0.5, 1.25))]
    path = tmp_path / "pop.json"
    save_population(path, [island, other], metadata={"seed": 7})
    pop = load_population(path)
    assert isinstance(pop, Population) and pop.metadata == {"seed": 7}
    assert pop.genomes(0) == list(island.population)
    assert pop.records(0) == list(island.records)
    assert pop.islands[1][0].genome == small_genome()
    assert pop.islands[1][0].record == FitnessRecord(2.0, 0.5, 1.25)
    assert pop.layout == NeuronLayout()
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def _broken(mutator) -> dict:
    data = population_data()
    mutator(data)
    return data


def _set(path, value):
    def mutator(d):
        *head, last = path
        for key in head:
            d = d[key]
        d[last] = value
    return mutator


@pytest.mark.parametrize(
    ("mutator", "message"),
    [
        (_set(["version"], 2), "version 2 is not supported"),
        (_set(["version"], "1"), "version '1' is not an integer"),
        (_set(["format"], "swarmevo-genome"), "format is 'swarmevo-genome'"),
        (_set(["islands", 2, 1, "genome", "links", 17, 2], float("nan")),
         "island 2 member 1: link 17: weight is not a finite number"),
        (_set(["islands", 0, 0, "genome", "nodes", 0, 0], 1.5), "node 0: id is not an integer"),
        (_set(["islands", 0, 0, "genome", "nodes", 0, 0], True), "node 0: id is not an integer"),
        (_set(["islands", 0, 0, "genome", "links", 0], [1000, 1012]), "expected [src, dst"),
        (_set(["islands", 0, 0, "genome", "links", 0, 1], 1001), "is an input neuron"),
        (_set(["islands", 0, 0, "genome", "links", 0, 1], 10**40), "out of range"),
        (_set(["islands", 1, 2, "record", "own_score"], "3"), "island 1 member 2: record"),
        (_set(["islands", 1, 2, "record", "offspring_weight_sum"], -1.0), "negative"),
        (_set(["islands", 0], {"a": 1}), "island 0: expected a list"),
        (_set(["layout", "id_space"], 0), "layout"),
        (_set(["metadata"], [1]), "metadata is not an object"),
        (lambda d: d.pop("islands"), "missing field 'islands'"),
        (lambda d: d["islands"][0][0].pop("record"), "missing field 'record'"),
    ],
)
def test_malformed_population_raises_naming_the_place(tmp_path, mutator, message):
    path = tmp_path / "x.json"
    path.write_text(json.dumps(_broken(mutator)))
    with pytest.raises(GenomeFormatError) as err:
        load_population(path)
    assert str(err.value).startswith(f"population file {path}")
    assert message in str(err.value)


def test_duplicate_genes_in_a_file_are_rejected():
    d = genome_to_dict(small_genome())
    d["nodes"].append([3, 0.5])
    with pytest.raises(GenomeFormatError, match="duplicate node id 3"):
        genome_from_dict(d)


def test_truncated_and_non_json_files(tmp_path):
    path = tmp_path / "t.json"
    text = json.dumps(population_data())
    for cut in (0, 10, len(text) // 2, len(text) - 1):
        path.write_text(text[:cut])
        with pytest.raises(GenomeFormatError, match="not valid JSON"):
            load_population(path)
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(GenomeFormatError):
        load_genome(path)
    path.write_text("[1, 2]")
    with pytest.raises(GenomeFormatError, match="expected an object"):
        load_genome(path)


def test_layout_is_checked(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(population_data()))
    with pytest.raises(GenomeFormatError, match="differs"):
        load_population(path, layout=NeuronLayout(n_inputs=1, n_outputs=1))
    g = Genome([], [LinkGene(50, 51, 1.0)], layout=NeuronLayout(1, 1, 50))
    with pytest.raises(GenomeFormatError, match="not a neuron id|is an input|outside"):
        genome_from_dict({**genome_to_dict(g), "nodes": [[60, 0.0]]}, NeuronLayout(1, 1, 50))
    assert genome_from_dict(genome_to_dict(g), NeuronLayout(1, 1, 50)) == g


def test_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "p.json"
    save_population(path, [[(small_genome(), FitnessRecord(1.0))]])
    before = path.read_bytes()
    with pytest.raises(TypeError):
        save_population(path, [[(small_genome(), FitnessRecord(2.0))]], metadata={"x": object()})
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]


def test_in_memory_documents():
    data = population_data()
    pop = population_from_dict(json.loads(json.dumps(data)))
    assert len(pop.islands) == 3 and all(len(i) == 3 for i in pop.islands)
    with pytest.raises(GenomeFormatError):
        population_from_dict("not a dict")


def test_island_checkpoint_errors_are_format_errors():
    island = Island.random(IslandParams(mu=3), 1)
    d = island_state_to_dict(island)
    for broken in ({**d, "version": 9}, {**d, "generator": {"bit_generator": "Nope"}},
                   {**d, "members": d["members"][:2]}, {**d, "next_serial": 0}):
        with pytest.raises(GenomeFormatError):
            island_state_from_dict(broken)


def test_a_write_failing_after_the_temporary_file_leaves_the_old_file(tmp_path, monkeypatch):
    import swarmevo.io.files as io

    path = tmp_path / "p.json"
    save_population(path, [[(small_genome(), FitnessRecord(1.0))]])
    before = path.read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(io.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk gone"):
        save_population(path, [[(small_genome(), FitnessRecord(2.0))]])
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]


def test_written_files_follow_the_umask(tmp_path):
    import os

    umask = os.umask(0o022)
    os.umask(umask)
    for save, value in ((save_genome, small_genome()),
                        (save_population, [[(small_genome(), FitnessRecord(1.0))]])):
        path = tmp_path / f"{save.__name__}.json"
        save(path, value)
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_island_state_keeps_parallel_links():
    """An island whose genomes repeat a link pair (link_pairs = "parallel") restores."""
    from swarmevo.genome import MutationParams

    g = Genome.from_arrays([3], [0.1], [1000, 1000, 3], [3, 3, 1012], [0.5, -0.5, 1.0],
                           parallel_links=True)
    params = IslandParams(mu=2, mutation=MutationParams(link_pairs="parallel"))
    island = Island([g, g], params, 5)
    island.next_offspring()
    d = json.loads(json.dumps(island_state_to_dict(island)))
    back = island_state_from_dict(d)
    assert island_state_to_dict(back) == island_state_to_dict(island)
    assert back.population[0] == g and back.next_offspring is not None


@pytest.mark.parametrize(
    ("mutator", "message"),
    [
        (_set(["surplus"], 1), "unknown field 'surplus'"),
        (_set(["layout", "n_hidden"], 5), "layout: unknown field 'n_hidden'"),
        (_set(["islands", 0, 1, "record", "age"], 3), "island 0 member 1: record: unknown field 'age'"),
        (_set(["islands", 0, 0, "genome", "colour"], "red"), "island 0 member 0: unknown field"),
        (_set(["islands", 0, 0, "genome", "links"], [[1000, 1012, 0.5]] * 100_001),
         "100001 link genes, more than the 100000"),
        (_set(["islands", 0, 0, "genome", "nodes", 0, 1], True), "node 0: bias is not a number"),
        (_set(["islands", 0, 0, "genome", "nodes", 0, 1], "0.5"), "node 0: bias is not a number"),
        (_set(["islands", 0, 0, "genome", "links", 2], [1000, 1012, 0.5, 1]), "link 2: expected ["),
        (_set(["islands", 0, 0, "genome", "links", 2], {"src": 1000}), "link 2: expected ["),
        (_set(["version"], True), "version True is not an integer"),
        (_set(["layout", "n_outputs"], 2.0), "n_outputs is not an integer"),
        (_set(["islands"], {}), "islands: expected a list"),
    ],
)
def test_the_file_models_refuse_unknown_fields_long_arrays_and_wrong_types(tmp_path, mutator,
                                                                          message):
    path = tmp_path / "x.json"
    path.write_text(json.dumps(_broken(mutator)))
    with pytest.raises(GenomeFormatError) as err:
        load_population(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_integer_values_in_a_hand_written_genome_are_numbers():
    d = genome_to_dict(small_genome())
    d["nodes"] = [[3, 1]]  # a bias written as 1, not 1.0
    assert genome_from_dict(d).node_bias.tolist() == [1.0]


def test_island_checkpoint_models_refuse_unknown_fields():
    island = Island.random(IslandParams(mu=3), 1)
    island.next_offspring()
    d = island_state_to_dict(island)
    for key, where in ((("pending", "info"), "pending: info"), (("pending",), "pending"),
                       ((), "island"), (("members", 0, "record"), "member 0: record")):
        broken = json.loads(json.dumps(d))
        target = broken
        for k in key:
            target = target[k]
        target["surplus"] = 1
        with pytest.raises(GenomeFormatError, match=f"{where}: unknown field 'surplus'"):
            island_state_from_dict(broken)
    assert island_state_from_dict(json.loads(json.dumps(d))).state() == island.state()


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_a_figure_saved_twice_is_the_same_bytes(tmp_path, fmt):
    # a report made again from the same records must change no file (no date, fixed ids)
    from matplotlib.figure import Figure

    from swarmevo.io.files import save_figure

    fig = Figure(figsize=(2, 2))
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [1, 0, 2], label="a")
    ax.legend()
    save_figure(fig, tmp_path / f"one.{fmt}", dpi=50)
    save_figure(fig, tmp_path / f"two.{fmt}", dpi=50)
    one, two = (tmp_path / f"one.{fmt}").read_bytes(), (tmp_path / f"two.{fmt}").read_bytes()
    assert one == two and len(one) > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"one.{fmt}", f"two.{fmt}"]
