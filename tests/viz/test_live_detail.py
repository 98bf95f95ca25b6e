"""What ``swarmevo view`` shows of a selected robot (swarmevo.viz.live ``robot_detail``)."""

from __future__ import annotations

import json

import numpy as np

from swarmevo.viz.live import genome_drawing, island_summary
from swarmevo.viz.view import make_source


def test_setup_robot_detail_is_what_the_robot_senses_and_runs():
    src = make_source(seed=5)
    try:
        d0 = src.robot_detail(1)
        assert d0["outputs"] is None  # nothing has driven the motors yet
        src.advance(37)
        d = src.robot_detail(1)
        json.dumps(d)  # plain JSON for the page
        assert d["tick"] == 37 and d["robot"] == 1 and d["island"] is None
        assert d["sensors"] == [float(v) for v in src.batch.observations()[0, 1]]
        assert d["sensors"] == src.frame()["scene"]["robots"][1]["sensors"]
        assert len(d["outputs"]) == 2 and all(-1.0 <= v <= 1.0 for v in d["outputs"])
        g = src.setup.genomes[1]
        assert d["genome"] == genome_drawing(g) and d["genome"]["genes"] == len(g)
        assert src.robot_detail(4) is None and src.robot_detail(-1) is None
    finally:
        src.close()


def test_genome_drawing_has_every_gene():
    from swarmevo.genome import Genome

    g = Genome(nodes=[(3, 0.5), (7, -0.2)],
               links=[(1000, 3, 1.5), (3, 7, -0.7), (7, 7, 0.2), (7, 1012, 2.0),
                      (42, 1013, 0.1)])  # 42 names no neuron: a dangling link gene
    d = genome_drawing(g)
    kinds = {n["id"]: n["kind"] for n in d["nodes"]}
    assert [k for k in kinds.values()].count("input") == 12
    assert kinds[1012] == kinds[1013] == "output" and kinds[3] == kinds[7] == "hidden"
    assert kinds[42] == "ghost"
    assert sorted(d["links"]) == [[3, 7, -0.7, False], [7, 7, 0.2, False],
                                  [7, 1012, 2.0, False], [42, 1013, 0.1, True],
                                  [1000, 3, 1.5, False]]
    assert d["genes"] == 7 and d["hidden"] == 2 and d["n_links"] == 5
    assert {n["id"]: n["bias"] for n in d["nodes"] if n["kind"] == "hidden"} == {3: 0.5, 7: -0.2}


def test_island_summary():
    from swarmevo.algorithms.island import Island, IslandParams

    isl = Island.random(IslandParams(mu=4), np.random.default_rng(0))
    s = island_summary(isl)
    assert s["mu"] == 4 and len(s["fitness"]) == 4
    assert s["sizes"] == [len(g) for g in isl.population]
    known = [f for f in s["fitness"] if f is not None]
    assert s["best"] == (max(known) if known else None)
