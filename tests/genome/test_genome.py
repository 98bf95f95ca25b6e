"""docs/spec.md §1: genome construction, similarity, recombination and mutation rules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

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
from swarmevo.io import genome_to_dict

LAYOUT = NeuronLayout()
INPUTS = LAYOUT.input_ids
OUTPUTS = LAYOUT.output_ids


def links_genome(pairs, weight=0.5) -> Genome:
    return Genome((), [LinkGene(s, d, weight) for s, d in pairs])


# -- layout and construction ------------------------------------------------
def test_layout_ids():
    assert INPUTS == tuple(range(1000, 1012))
    assert OUTPUTS == (1012, 1013)
    small = NeuronLayout(n_inputs=1, n_outputs=1, id_space=50)
    assert small.input_ids == (50,) and small.output_ids == (51,) and small.n_ids == 52
    with pytest.raises(ValueError):
        NeuronLayout(n_inputs=0)


@pytest.mark.parametrize(
    ("nodes", "links", "message"),
    [
        ([NodeGene(3, 0.1), NodeGene(3, 0.2)], [], "duplicate node id 3"),
        ([], [LinkGene(1000, 1012, 0.1), LinkGene(1000, 1012, 0.3)], "duplicate link 1000 -> 1012"),
        ([], [LinkGene(1012, 1003, 0.1)], "is an input neuron"),
        ([NodeGene(1000, 0.1)], [], "outside [0, 1000)"),
        ([], [LinkGene(1000, 1014, 0.1)], "not a neuron id"),
        ([NodeGene(1, float("nan"))], [], "not a finite number"),
        ([], [LinkGene(1000, 1012, float("inf"))], "not a finite number"),
        ([NodeGene(1.5, 0.0)], [], "not an integer"),
        ([NodeGene(True, 0.0)], [], "not an integer"),
        ([NodeGene(-1, 0.0)], [], "out of range"),
    ],
)
def test_invalid_genomes_raise_naming_the_problem(nodes, links, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace(")", r"\)")):
        Genome(nodes, links)


def test_value_semantics_and_immutability():
    a = Genome([NodeGene(7, 0.1), NodeGene(2, -0.3)],
               [LinkGene(1000, 7, 0.5), LinkGene(2, 1012, -0.5)])
    b = Genome([NodeGene(2, -0.3), NodeGene(7, 0.1)],
               [LinkGene(2, 1012, -0.5), LinkGene(1000, 7, 0.5)])
    assert a == b and hash(a) == hash(b) and len(a) == 4
    assert a.nodes == (NodeGene(2, -0.3), NodeGene(7, 0.1))  # canonical order
    assert a.hidden_ids == (2, 7)
    assert repr(a) == "Genome(2 nodes, 2 links)"
    assert a != Genome([NodeGene(2, -0.3), NodeGene(7, 0.2)], b.links)
    for arr in (a.node_ids, a.node_bias, a.link_src, a.link_dst, a.link_weight):
        assert not arr.flags.writeable
    with pytest.raises(AttributeError):
        a.node_ids = np.zeros(2)
    c = Genome.from_arrays(a.node_ids, a.node_bias, a.link_src, a.link_dst, a.link_weight)
    assert c == a
    assert Genome([NodeGene(1, -0.0)], []) == Genome([NodeGene(1, 0.0)], [])
    assert hash(Genome([NodeGene(1, -0.0)], [])) == hash(Genome([NodeGene(1, 0.0)], []))


def test_random_h_is_fully_connected_and_p_is_a_perceptron():
    rng = np.random.default_rng(1)
    h = Genome.random(rng, "H")
    assert h.n_nodes == 5 and len(set(h.hidden_ids)) == 5 and h.n_links == 19 * 7
    neurons = set(INPUTS) | set(OUTPUTS) | set(h.hidden_ids)
    pairs = {(s, d) for s, d, _ in h.links}
    assert pairs == {(s, d) for s in neurons for d in set(OUTPUTS) | set(h.hidden_ids)}
    assert np.all(np.abs(h.link_weight) < 1) and np.all(np.abs(h.node_bias) < 1)
    p = Genome.random(rng, "P")
    assert p.n_nodes == 0
    assert {(s, d) for s, d, _ in p.links} == {(s, d) for s in INPUTS for d in OUTPUTS}
    with pytest.raises(ValueError):
        Genome.random(rng, "X")


# -- similarity (Formula 3) -------------------------------------------------
def test_similarity_hand_built():
    a = Genome([NodeGene(1, 0.0), NodeGene(2, 0.0)],
               [LinkGene(1000, 1, 0.1), LinkGene(1, 1012, 0.2), LinkGene(2, 1013, 0.3)])
    b = Genome([NodeGene(1, 0.9), NodeGene(3, 0.0)],
               [LinkGene(1000, 1, -0.7), LinkGene(1, 1012, 0.2), LinkGene(3, 1013, 0.3),
                LinkGene(1001, 1013, 0.0)])
    # similar: node 1, links (1000,1) and (1,1012): n_s = 3; n = 5 + 6
    assert similarity(a, b) == pytest.approx(6 / 11, abs=0)
    assert similarity(b, a) == similarity(a, b)
    assert similarity(a, a) == 1.0
    assert similarity(Genome(), Genome()) == 1.0
    assert similarity(a, Genome()) == 0.0
    # a link gene is never similar to a node gene, even if the numbers match
    assert similarity(Genome([NodeGene(5, 0)], []), links_genome([(1000, 5)])) == 0.0


# -- recombination (Fig. 5) -------------------------------------------------
def _parents():
    a = Genome([NodeGene(1, 0.1), NodeGene(2, 0.2)],
               [LinkGene(1000, 1, 1.0), LinkGene(1000, 2, 2.0), LinkGene(1001, 1012, 3.0)])
    b = Genome([NodeGene(1, -0.1), NodeGene(3, -0.3)],
               [LinkGene(1000, 1, -1.0), LinkGene(1002, 3, -2.0)])
    return a, b  # similar: node 1, link (1000,1); extra: 2 + 1 (a) and 1 + 1 (b)


def test_recombination_takes_one_of_each_pair_and_half_the_extras():
    a, b = _parents()
    rng = np.random.default_rng(7)
    n = 4000
    kept = {"node2": 0, "node3": 0, "link_a": 0, "link_b": 0}
    from_a = sizes = 0
    for _ in range(n):
        r = recombine(a, b, rng)
        nodes = dict(r.nodes)
        links = {(s, d): w for s, d, w in r.links}
        assert 1 in nodes and (1000, 1) in links  # a similar pair always gives one gene
        assert nodes[1] in (0.1, -0.1) and links[(1000, 1)] in (1.0, -1.0)
        from_a += nodes[1] == 0.1
        kept["node2"] += 2 in nodes
        kept["node3"] += 3 in nodes
        kept["link_a"] += (1001, 1012) in links
        kept["link_b"] += (1002, 3) in links
        sizes += len(r)
    bound = 4 * np.sqrt(0.25 / n)
    assert abs(from_a / n - 0.5) < bound
    for count in kept.values():
        assert abs(count / n - 0.5) < bound
    # balanced: on average as many genes as the mean of the parents' sizes
    assert abs(sizes / n - (len(a) + len(b)) / 2) < 0.1


def test_recombination_of_a_genome_with_itself_is_itself():
    g = Genome.random(np.random.default_rng(3))
    assert recombine(g, g, np.random.default_rng(4)) == g


# -- mutation ---------------------------------------------------------------
def sparse_genome(rng, n_links=30) -> Genome:
    full = Genome.random(rng)
    keep = np.sort(rng.choice(full.n_links, n_links, replace=False))
    return Genome.from_arrays(full.node_ids, full.node_bias, full.link_src[keep],
                              full.link_dst[keep], full.link_weight[keep])


def test_point_mutation_rate_and_range():
    rng = np.random.default_rng(11)
    g = Genome.random(rng)
    params = MutationParams(structural=False)
    changed, deltas = 0, []
    for _ in range(300):
        m = mutate(g, rng, params)
        assert np.array_equal(m.node_ids, g.node_ids) and np.array_equal(m.link_src, g.link_src)
        d = np.concatenate((m.node_bias - g.node_bias, m.link_weight - g.link_weight))
        changed += np.count_nonzero(d)
        deltas.append(d[d != 0])
    deltas = np.concatenate(deltas)
    n = 300 * len(g)
    assert abs(changed / n - 0.2) < 4 * np.sqrt(0.16 / n)
    assert deltas.min() >= -0.2 and deltas.max() <= 0.2
    assert stats.kstest(deltas, stats.uniform(-0.2, 0.4).cdf).pvalue > 0.001


def test_structural_mutation_rates():
    rng = np.random.default_rng(12)
    g = sparse_genome(rng)  # room for new links, no dangling links
    parent_pairs = {(s, d) for s, d, _ in g.links}
    deleted = added = 0
    trials = 2000
    for _ in range(trials):
        m = mutate(g, rng, MutationParams(point_rate=0.0))
        pairs = {(s, d) for s, d, _ in m.links}
        deleted += len(parent_pairs - pairs) + len(set(g.hidden_ids) - set(m.hidden_ids))
        added += len(pairs - parent_pairs) + len(set(m.hidden_ids) - set(g.hidden_ids))
    n = trials * len(g)
    # each gene: structural p = 0.2, then delete or add with p = 0.5 each
    assert abs(deleted / n - 0.1) < 0.01
    assert abs(added / n - 0.1) < 0.01


def test_new_node_ids_are_uniform_over_the_free_ids():
    rng = np.random.default_rng(13)
    g = Genome([NodeGene(int(i), 0.0) for i in rng.choice(1000, 50, replace=False)], [])
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=0.0)
    new = []
    for _ in range(400):
        new.extend(set(mutate(g, rng, params).hidden_ids) - set(g.hidden_ids))
    assert len(new) == 400 * 50  # 950 free ids: every addition succeeds
    free = np.ones(1000, bool)
    free[list(g.hidden_ids)] = False
    observed = np.bincount(np.array(new) // 50, minlength=20)
    expected = np.add.reduceat(free, np.arange(0, 1000, 50)) * len(new) / free.sum()
    assert stats.chisquare(observed, expected).pvalue > 0.001
    biases = np.concatenate([mutate(g, rng, params).node_bias[50:] for _ in range(20)])
    assert np.all(np.abs(biases) <= 1.0)


def test_no_duplicates_when_the_network_is_full():
    rng = np.random.default_rng(14)
    g = Genome.random(rng)  # every possible link among its neurons exists
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=0.0)
    m = mutate(g, rng, params)
    assert {(s, d) for s, d, _ in m.links} == {(s, d) for s, d, _ in g.links}
    assert m.n_nodes == 10  # each node gene added one fresh node


def test_deleting_a_node_keeps_its_links():
    rng = np.random.default_rng(15)
    g = Genome.random(rng)
    seen = 0
    for _ in range(200):
        m = mutate(g, rng, MutationParams(point_rate=0.0))
        for gone in set(g.hidden_ids) - set(m.hidden_ids):
            assert any(gone in (s, d) for s, d, _ in m.links)
            seen += 1
    assert seen > 20


def test_dangling_links_are_reconnected_not_deleted():
    rng = np.random.default_rng(16)
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=1.0)
    node = NodeGene(5, 0.0)
    for _ in range(50):
        g = Genome([node], [LinkGene(1000, 7, 0.3), LinkGene(8, 1012, 0.4), LinkGene(8, 9, 0.6)])
        m = mutate(g, rng, params)
        assert m.n_nodes == 0  # the node gene was deleted ...
        assert m.n_links == 3  # ... but dangling links are reconnected instead
        links = {w: (s, d) for s, d, w in m.links}
        existing = set(INPUTS) | set(OUTPUTS) | {5}  # neurons of the parent
        assert links[0.3][0] == 1000 and links[0.3][1] in set(OUTPUTS) | {5}
        assert links[0.4][1] == 1012 and links[0.4][0] in existing
        assert links[0.6][0] in existing and links[0.6][1] in set(OUTPUTS) | {5}


def test_structural_off_and_perceptron_restrictions():
    rng = np.random.default_rng(17)
    g = Genome.random(rng)
    m = mutate(g, rng, MutationParams(structural=False, point_rate=1.0))
    assert np.array_equal(m.node_ids, g.node_ids) and np.array_equal(m._keys, g._keys)
    p = Genome.random(rng, "P")
    sparse = Genome((), p.links[::3])
    params = MutationParams(network="P", structural_rate=1.0, delete_fraction=0.0)
    for _ in range(50):
        q = mutate(sparse, rng, params)
        assert q.n_nodes == 0 and q.n_links > sparse.n_links
        assert all(s in INPUTS and d in OUTPUTS for s, d, _ in q.links)


def test_mutation_is_reproducible_and_leaves_the_parent_alone():
    g = Genome.random(np.random.default_rng(18))
    before = genome_to_dict(g)
    a = mutate(g, np.random.default_rng(5))
    b = mutate(g, np.random.default_rng(5))
    assert a == b and a != g and genome_to_dict(g) == before
    assert mutate(g, np.random.default_rng(6)) != a


def test_mutation_params_validation_and_alias():
    for bad in ({"point_rate": 1.5}, {"network": "Q"}, {"max_redraws": -1},
                {"point_range": -0.1}):
        with pytest.raises(ValueError):
            MutationParams(**bad)
    # an integral float is accepted, so it must work as a count too
    whole = MutationParams(max_redraws=3.0, structural_rate=1.0)
    assert whole.max_redraws == 3 and isinstance(whole.max_redraws, int)
    assert mutate(Genome.random(np.random.default_rng(0)), np.random.default_rng(1), whole) == \
        mutate(Genome.random(np.random.default_rng(0)), np.random.default_rng(1),
               MutationParams(max_redraws=3, structural_rate=1.0))


def test_new_genes_join_existing_neurons_with_initial_value_ranges():
    # docs/spec.md §1: a new link gets src, dst among the neurons that exist in the
    # network (dst never an input) and weight U(-r, r); a new node bias U(-r, r).
    rng = np.random.default_rng(19)
    hidden = [3, 500, 998]
    ghost = 77  # a dangling end: no neuron, so never a new link's end
    g = Genome([NodeGene(i, 0.0) for i in hidden],
               [LinkGene(1000, 3, 0.0), LinkGene(ghost, 1012, 0.0)])
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=0.0,
                            init_weight_range=0.5, init_bias_range=0.25)
    neurons = list(INPUTS) + list(OUTPUTS) + hidden
    srcs, dsts, weights, biases = [], [], [], []
    for _ in range(3000):
        m = mutate(g, rng, params)
        new_nodes = dict(m.nodes)
        biases.extend(b for i, b in new_nodes.items() if i not in hidden)
        for s, d, w in m.links:
            if w != 0.0:  # the parent's two links (one reconnected) keep weight 0
                srcs.append(s)
                dsts.append(d)
                weights.append(w)
    assert set(srcs) == set(neurons)
    assert set(dsts) == set(OUTPUTS) | set(hidden)
    src_counts = np.array([srcs.count(i) for i in neurons])
    dst_counts = np.array([dsts.count(i) for i in list(OUTPUTS) + hidden])
    assert stats.chisquare(src_counts).pvalue > 0.001
    assert stats.chisquare(dst_counts).pvalue > 0.001
    assert stats.kstest(weights, stats.uniform(-0.5, 1.0).cdf).pvalue > 0.001
    assert stats.kstest(biases, stats.uniform(-0.25, 0.5).cdf).pvalue > 0.001
