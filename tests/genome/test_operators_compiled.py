"""The compiled mutation and recombination against their NumPy references (docs/spec.md §1).

``mutate``/``recombine`` (swarmevo.genome.kernels) must give the genes of
``mutate_reference``/``recombine_reference`` bit for bit and leave the
generator where the reference leaves it, for every genome and setting: the
experiments' fingerprints depend on it.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmevo.genome import (
    Genome,
    MutationParams,
    NeuronLayout,
    mutate,
    mutate_reference,
    recombine,
    recombine_reference,
)

values = st.floats(-2.0, 2.0, allow_nan=False, width=64)
# a small id space makes new-id collisions and failed redraws common
LAYOUTS = (NeuronLayout(), NeuronLayout(n_inputs=3, n_outputs=2, id_space=6))


@st.composite
def genomes(draw, layout: NeuronLayout, network: str = "H", parallel: bool = False) -> Genome:
    inputs, outputs = list(layout.input_ids), list(layout.output_ids)
    if network == "P":
        srcs, dsts, ids = inputs + outputs, outputs, []
    else:
        ids = draw(st.lists(st.integers(0, layout.id_space - 1), unique=True, max_size=8))
        ghosts = draw(st.lists(st.integers(0, layout.id_space - 1), max_size=3))  # dangling
        srcs = inputs + outputs + ids + ghosts
        dsts = outputs + ids + ghosts
    pairs = draw(st.lists(st.tuples(st.sampled_from(srcs), st.sampled_from(dsts)),
                          unique=not parallel, max_size=40))
    bias = [draw(values) for _ in ids]
    weight = [draw(values) for _ in pairs]
    return Genome.from_arrays(np.array(ids, np.int64), np.array(bias, float),
                              np.array([s for s, _ in pairs], np.int64),
                              np.array([d for _, d in pairs], np.int64), np.array(weight, float),
                              layout=layout, parallel_links=parallel)


def snapshot(g: Genome) -> tuple[bytes, ...]:
    return tuple(a.tobytes() for a in (g.node_ids, g.node_bias, g.link_src, g.link_dst,
                                       g.link_weight, g._keys))


@st.composite
def cases(draw):
    layout = draw(st.sampled_from(LAYOUTS))
    network = draw(st.sampled_from(["H", "P"]))
    parallel = draw(st.booleans())
    params = MutationParams(
        point_rate=draw(st.sampled_from([0.0, 0.2, 1.0])),
        structural_rate=draw(st.sampled_from([0.0, 0.2, 0.7, 1.0])),
        delete_fraction=draw(st.sampled_from([0.0, 0.5, 1.0])),
        structural=draw(st.booleans()), network=network,
        max_redraws=draw(st.sampled_from([0, 1, 10])),
        link_pairs="parallel" if parallel else "unique",
        perceptron_links=draw(st.sampled_from(["input_output", "output_output"])),
        structural_scope=draw(st.sampled_from(["gene", "offspring"])),
        new_weight_range=draw(st.sampled_from([None, 0.01])),
        new_bias_range=draw(st.sampled_from([None, 3.0])))
    return layout, params, draw(genomes(layout, network, parallel))


@settings(max_examples=400, deadline=None)
@given(cases(), st.integers(0, 2**32 - 1))
def test_mutate_is_the_reference_bit_for_bit(case, seed):
    layout, params, g = case
    r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
    got = mutate(g, r1, params, layout)
    want = mutate_reference(g, r2, params, layout)
    assert snapshot(got) == snapshot(want)
    assert got == want and hash(got) == hash(want)
    assert r1.bit_generator.state == r2.bit_generator.state  # the same draws


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(LAYOUTS).flatmap(lambda lay: st.tuples(
    st.just(lay), genomes(lay), genomes(lay))), st.integers(0, 2**32 - 1))
def test_recombine_is_the_reference_bit_for_bit(case, seed):
    _, a, b = case
    for x, y in ((a, b), (b, a), (a, a)):
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        assert snapshot(recombine(x, y, r1)) == snapshot(recombine_reference(x, y, r2))
        assert r1.bit_generator.state == r2.bit_generator.state


def test_the_compiled_operators_on_evolved_genomes_over_many_cycles():
    """Generations of mutation and recombination of the evolved benchmark
    population, one generator for each path: the same genomes all along."""
    from swarmevo.benchmarks.breakdown import evolved_genomes

    pop = evolved_genomes()[:10]
    ref = list(pop)
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    for step in range(200):
        i, j = step % 10, (3 * step + 1) % 10
        pop[i] = mutate(recombine(pop[i], pop[j], r1), r1)
        ref[i] = mutate_reference(recombine_reference(ref[i], ref[j], r2), r2)
        assert snapshot(pop[i]) == snapshot(ref[i])
    assert r1.bit_generator.state == r2.bit_generator.state
    assert any(len(g) != len(h) for g, h in zip(pop, evolved_genomes()[:10], strict=True))
