"""Each alternative of the EA's assumption settings does what it says (docs/spec.md §6)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.genome import (
    Genome,
    LinkGene,
    MutationParams,
    NodeGene,
    mutate,
    recombine,
    similarity,
)
from swarmevo.network import Network, pack

ADD_ONLY = {"point_rate": 0.0, "structural_rate": 1.0, "delete_fraction": 0.0}


def test_unique_pairs_cannot_add_to_a_fully_connected_genome():
    g = Genome.random(np.random.default_rng(0), "H")
    child = mutate(g, np.random.default_rng(1), MutationParams(**ADD_ONLY))
    # every node gene adds a node; no link can be added (all pairs taken)
    assert child.n_links == g.n_links and child.n_nodes == 2 * g.n_nodes


def test_parallel_links_let_a_fully_connected_genome_grow():
    g = Genome.random(np.random.default_rng(0), "H")
    params = MutationParams(**ADD_ONLY, link_pairs="parallel")
    child = mutate(g, np.random.default_rng(1), params)
    assert child.n_links == 2 * g.n_links  # every link gene added one
    pairs = list(zip(child.link_src.tolist(), child.link_dst.tolist(), strict=True))
    assert len(set(pairs)) < len(pairs)  # some pairs now repeat


def test_parallel_links_need_the_setting_to_be_valid():
    links = [LinkGene(1000, 1012, 0.5), LinkGene(1000, 1012, -0.25)]
    with pytest.raises(ValueError, match="duplicate link"):
        Genome([], links)
    g = Genome.from_arrays([], [], [1000, 1000], [1012, 1012], [0.5, -0.25],
                           parallel_links=True)
    assert g.n_links == 2


def test_parallel_links_all_contribute_to_the_network():
    g = Genome.from_arrays([], [], [1000, 1000], [1012, 1012], [0.5, -0.25],
                           parallel_links=True)
    net = Network(g)
    x = np.zeros(12)
    x[0] = 0.8
    out = net.step(x)
    # phi(0.8 * (0.5 - 0.25) + 0.5) = 0.7 -> motor 2 * 0.7 - 1
    assert out[0] == pytest.approx(2 * (0.8 * 0.25 + 0.5) - 1)
    packed = pack([g])
    # one link whose weight is the sum (docs/spec.md §2 "Summation order")
    assert packed.link_w.tolist() == [0.25]
    assert packed.step(x[None]).tolist() == [out.tolist()]


def test_parallel_pairs_match_as_multisets():
    a = Genome.from_arrays([], [], [1000, 1000, 1001], [1012, 1012, 1012], [1.0, 2.0, 3.0],
                           parallel_links=True)
    b = Genome.from_arrays([], [], [1000], [1012], [9.0], parallel_links=True)
    # one similar pair: (1000 -> 1012) of b with the first of a's two
    assert similarity(a, b) == pytest.approx(2 * 1 / 4)
    assert similarity(a, a) == 1.0
    sizes = [len(recombine(a, b, np.random.default_rng(s))) for s in range(4000)]
    # 1 similar pair (always 1 gene) + 2 extra genes kept with p = 0.5 each
    assert np.mean(sizes) == pytest.approx(2.0, abs=0.05)
    # unique-pair genomes give exactly what they always gave
    u = Genome.random(np.random.default_rng(4), "H")
    v = Genome.random(np.random.default_rng(5), "H")
    assert similarity(u, v) == similarity(
        Genome.from_arrays(u.node_ids, u.node_bias, u.link_src, u.link_dst, u.link_weight,
                           parallel_links=True), v)


def test_perceptron_links_with_output_to_output():
    rng = np.random.default_rng(0)
    plain = Genome.random(rng, "P")
    full = Genome.random(rng, "P", output_links=True)
    assert plain.n_links == 24 and full.n_links == 28
    assert set(full.link_src.tolist()) == set(range(1000, 1014))
    # mutation adds output -> output links only with the setting
    sparse = Genome([], [LinkGene(1000, 1012, 0.1)])
    params = {"point_rate": 0.0, "structural_rate": 1.0, "delete_fraction": 0.0, "network": "P"}
    srcs_plain, srcs_out = set(), set()
    for s in range(300):
        srcs_plain |= set(mutate(sparse, np.random.default_rng(s),
                                 MutationParams(**params)).link_src.tolist())
        srcs_out |= set(mutate(sparse, np.random.default_rng(s), MutationParams(
            **params, perceptron_links="output_output")).link_src.tolist())
    assert srcs_plain <= set(range(1000, 1012))
    assert srcs_out & {1012, 1013}
    assert not any(mutate(sparse, np.random.default_rng(s), MutationParams(
        **params, perceptron_links="output_output")).n_nodes for s in range(50))


def _island(ties: str) -> Island:
    g = Genome([NodeGene(1, 0.0)], [])
    params = IslandParams(mu=2, recombination=False, survivor_ties=ties,
                          mutation=MutationParams(structural=False, point_rate=0.0))
    return Island([g, g], params, np.random.default_rng(0),
                  [FitnessRecord(3.0), FitnessRecord(5.0)])


@pytest.mark.parametrize(("ties", "replaced"), [("discard", None), ("replace", 0)])
def test_survivor_ties(ties, replaced):
    isl = _island(ties)
    isl.next_offspring()
    # a score of 3 ties with member 0 whichever parent was cloned: parent 0's
    # fitness becomes (2*3 + 3) / 3 = 3, parent 1's (2*5 + 3) / 3 > 3
    assert isl.report(3.0) == replaced


def test_survivor_ties_setting_is_validated():
    with pytest.raises(ValueError, match="survivor_ties"):
        IslandParams(survivor_ties="keep")
    with pytest.raises(ValueError, match="link_pairs"):
        MutationParams(link_pairs="many")


def test_output_bias_sets_the_zero_input_command():
    g = Genome.random(np.random.default_rng(0), "P")
    zero = np.zeros(12)
    assert np.array_equal(Network(g).step(zero), [0.0, 0.0])  # -0.5: standstill
    out = Network(g, output_bias=0.0).step(zero)
    assert np.array_equal(out, [-1.0, -1.0])  # phi(0 - 0) = 0 -> full reverse
    packed = pack([g], output_bias=0.0)
    assert packed.bias[12:14].tolist() == [0.0, 0.0]
