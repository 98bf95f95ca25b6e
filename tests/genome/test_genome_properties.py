"""docs/spec.md §1 properties that hold for every genome and every sequence of operators."""

from __future__ import annotations

import json
import pickle

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmevo.genome import (
    Genome,
    LinkGene,
    MutationParams,
    NeuronLayout,
    NodeGene,
    mutate,
    recombine,
    similarity,
)
from swarmevo.io import genome_from_dict, genome_to_dict

LAYOUT = NeuronLayout()
INPUTS = list(LAYOUT.input_ids)
OUTPUTS = list(LAYOUT.output_ids)
values = st.floats(-2.0, 2.0, allow_nan=False, width=64)


@st.composite
def genomes(draw, network: str = "H") -> Genome:
    if network == "P":
        srcs, dsts, ids = INPUTS, OUTPUTS, []
    else:
        ids = draw(st.lists(st.integers(0, 999), unique=True, max_size=8))
        ghosts = draw(st.lists(st.integers(0, 999), max_size=3))  # ids of dangling ends
        srcs = INPUTS + OUTPUTS + ids + ghosts
        dsts = OUTPUTS + ids + ghosts
    pairs = draw(st.lists(st.tuples(st.sampled_from(srcs), st.sampled_from(dsts)),
                          unique=True, max_size=40))
    nodes = [NodeGene(i, draw(values)) for i in ids]
    links = [LinkGene(s, d, draw(values)) for s, d in pairs]
    return Genome(nodes, links)


def assert_valid(g: Genome, network: str = "H") -> None:
    """Re-validate through the checking constructor (unique ids/pairs, no link into an input)."""
    Genome.from_arrays(g.node_ids, g.node_bias, g.link_src, g.link_dst, g.link_weight)
    assert len(set(g.hidden_ids)) == g.n_nodes
    assert len({(s, d) for s, d, _ in g.links}) == g.n_links
    assert not set(g.link_dst.tolist()) & set(INPUTS)
    if network == "P":
        assert g.n_nodes == 0
        assert set(g.link_src.tolist()) <= set(INPUTS)
        assert set(g.link_dst.tolist()) <= set(OUTPUTS)


def snapshot(g: Genome) -> tuple[bytes, ...]:
    return tuple(a.tobytes() for a in (g.node_ids, g.node_bias, g.link_src, g.link_dst,
                                       g.link_weight))


seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=60, derandomize=True)
@given(genomes(), genomes(), seeds)
def test_operators_never_modify_their_arguments(a, b, seed):
    sa, sb = snapshot(a), snapshot(b)
    rng = np.random.default_rng(seed)
    mutate(a, rng)
    recombine(a, b, rng)
    similarity(a, b)
    assert snapshot(a) == sa and snapshot(b) == sb


@settings(max_examples=60, derandomize=True)
@given(genomes(), genomes())
def test_similarity_is_symmetric_in_unit_interval_and_one_with_itself(a, b):
    s = similarity(a, b)
    assert s == similarity(b, a) and 0.0 <= s <= 1.0
    assert similarity(a, a) == 1.0


@settings(max_examples=40, derandomize=True)
@given(genomes(), seeds)
def test_recombine_with_itself_is_identity(g, seed):
    assert recombine(g, g, np.random.default_rng(seed)) == g


@settings(max_examples=40, derandomize=True)
@given(st.lists(genomes(), min_size=2, max_size=4), seeds,
       st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3), st.booleans()), max_size=12))
def test_genomes_stay_valid_after_any_sequence_of_operators(pool, seed, ops):
    rng = np.random.default_rng(seed)
    params = MutationParams(structural_rate=0.5)
    for i, j, mix in ops:
        i, j = i % len(pool), j % len(pool)
        child = recombine(pool[i], pool[j], rng) if mix else pool[i]
        pool[i] = mutate(child, rng, params)
        assert_valid(pool[i])


@settings(max_examples=30, derandomize=True)
@given(st.lists(genomes("P"), min_size=2, max_size=3), seeds, st.integers(1, 12))
def test_perceptrons_never_gain_a_node_gene(pool, seed, steps):
    rng = np.random.default_rng(seed)
    params = MutationParams(network="P", structural_rate=0.6)
    for _ in range(steps):
        i, j = rng.integers(len(pool), size=2)
        pool[i] = mutate(recombine(pool[i], pool[j], rng), rng, params)
        assert_valid(pool[i], "P")


@settings(max_examples=60, derandomize=True)
@given(genomes())
def test_serialisation_round_trips_exactly(g):
    back = genome_from_dict(json.loads(json.dumps(genome_to_dict(g))))
    assert back == g and snapshot(back) == snapshot(g)
    assert pickle.loads(pickle.dumps(g)) == g
