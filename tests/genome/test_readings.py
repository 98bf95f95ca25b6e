"""The readings of the paper's mutation and initial networks (docs/spec.md §7):
structural mutation per gene or once per offspring, and shared initial hidden ids."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.genome import Genome, MutationParams, mutate, mutate_reference


def _events(parent: Genome, child: Genome) -> int:
    """Structural changes seen from outside: node ids and link pairs gained or lost."""
    ids = set(parent.node_ids.tolist()) ^ set(child.node_ids.tolist())
    pairs = set(parent._keys.tolist()) ^ set(child._keys.tolist())
    return len(ids) + len(pairs)


@pytest.mark.parametrize("op", [mutate, mutate_reference])
def test_offspring_scope_makes_at_most_one_structural_mutation(op):
    rng = np.random.default_rng(3)
    parent = Genome.random(rng, "H")
    params = MutationParams(point_rate=0.0, structural_rate=0.5, structural_scope="offspring")
    n, changed = 2000, 0
    for _ in range(n):
        child = op(parent, rng, params)
        e = _events(parent, child)
        # one event: an add or delete changes one gene; a reconnection (none
        # dangle in a fresh genome) would change two pairs
        assert e <= 1
        assert abs(len(child) - len(parent)) <= 1
        changed += e
    # P(change) = 0.5 less the adds that found no free pair (a full genome: every link
    # add duplicates): about 0.5 * (deletes 0.5 + node adds 0.5 * 5/138)
    p = 0.5 * (0.5 + 0.5 * 5 / len(parent))
    assert abs(changed / n - p) < 4 * np.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("op", [mutate, mutate_reference])
def test_gene_scope_mutates_each_gene_independently(op):
    rng = np.random.default_rng(4)
    parent = Genome.random(rng, "H")
    params = MutationParams(point_rate=0.0, structural_rate=0.2, delete_fraction=1.0)
    lost = [len(parent) - len(op(parent, rng, params)) for _ in range(500)]
    # every gene deleted with probability 0.2: binomial(138, 0.2), mean 27.6
    assert abs(np.mean(lost) - 0.2 * len(parent)) < 4 * np.sqrt(0.16 * len(parent) / 500)


def test_offspring_scope_picks_every_gene_alike():
    rng = np.random.default_rng(5)
    parent = Genome.random(rng, "H")
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=1.0,
                            structural_scope="offspring")
    hits = np.zeros(2)  # a node gene deleted, a link gene deleted
    n = 3000
    for _ in range(n):
        child = mutate(parent, rng, params)
        hits[0 if child.n_nodes < parent.n_nodes else 1] += 1
    p = parent.n_nodes / len(parent)
    assert abs(hits[0] / n - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_scope_is_checked():
    with pytest.raises(ValueError, match="structural_scope"):
        MutationParams(structural_scope="genome")


@pytest.mark.parametrize("op", [mutate, mutate_reference])
def test_new_genes_take_their_own_value_ranges(op):
    rng = np.random.default_rng(6)
    parent = Genome.from_arrays([1, 2], [0.0, 0.0], [1000], [1012], [0.5])  # room for links
    params = MutationParams(point_rate=0.0, structural_rate=1.0, delete_fraction=0.0,
                            new_weight_range=0.01, new_bias_range=5.0)
    weights, biases = [], []
    for _ in range(300):
        child = op(parent, rng, params)
        old = set(parent._keys.tolist())
        weights += [w for k, w in zip(child._keys.tolist(), child.link_weight.tolist(),
                                      strict=True) if k not in old]
        biases += [b for i, b in zip(child.hidden_ids, child.node_bias.tolist(), strict=True)
                   if i not in (1, 2)]
    assert weights and max(map(abs, weights)) <= 0.01
    assert biases and max(map(abs, biases)) <= 5.0 and max(map(abs, biases)) > 1.0
    default = MutationParams()
    assert (default.weight_range_new, default.bias_range_new) == (1.0, 1.0)
    with pytest.raises(ValueError, match="new_weight_range"):
        MutationParams(new_weight_range=-1.0)
