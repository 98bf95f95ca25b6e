"""The island's reading of a per-genome desired mate similarity (docs/spec.md §7)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmevo.algorithms.island import (
    DESIRED_STEP,
    FitnessRecord,
    Island,
    IslandParams,
    random_population,
    shared_hidden_ids,
)
from swarmevo.genome import MutationParams, similarity
from swarmevo.io import (
    desired_from_dict,
    island_state_from_dict,
    island_state_to_dict,
    population_to_dict,
)
from tests.algorithms.test_island import pair_with_similarity

PER_GENOME = IslandParams(mate_similarity="per_genome")


def test_window_islands_keep_no_desired_similarity():
    island = Island.random(IslandParams(), 0)
    assert island.desired is None and island.emigrant().desired is None
    assert "desired" not in json.dumps(island_state_to_dict(island))


def test_a_new_genome_desires_the_window_centre():
    island = Island.random(PER_GENOME, 0)
    assert island.desired == (0.74,) * 10
    assert IslandParams(similarity_window=(0.2, 0.4), mate_similarity="per_genome") \
        .initial_desired == pytest.approx(0.3)


def test_mates_come_from_the_window_around_the_parents_desire():
    # member 0 is the only parent (mu = 2); member 1 has similarity 0.3 to it:
    # outside the window [0.5, 0.98], inside [m - 0.24, m + 0.24] for m = 0.1 to 0.54
    a, b = pair_with_similarity(10, 3)
    assert similarity(a, b) == pytest.approx(0.3)
    frozen = MutationParams(point_rate=0.0, structural=False)
    for desired, mates in ((0.3, True), (0.74, False), (0.1, True), (0.55, False)):
        p = IslandParams(mu=2, mate_similarity="per_genome", mutation=frozen)
        island = Island([a, b], p, 1, desired=[desired, 0.99])
        made = []
        for _ in range(20):
            island.next_offspring()
            made.append(island.last_offspring.recombinant and island.last_offspring.parent == 0)
            island.report(-1.0)
        assert any(made) == mates, desired
    window = Island([a, b], IslandParams(mu=2, mutation=frozen), 1)
    window.next_offspring()
    assert not window.last_offspring.recombinant


def test_the_offspring_inherits_the_selecting_parents_desire_point_mutated():
    rng = np.random.default_rng(7)
    steps, hits = [], 0
    n = 4000
    for k in range(n):
        desired = list(rng.uniform(0.1, 0.9, 10))
        island = Island.random(PER_GENOME, int(rng.integers(2**31)))
        island = Island(list(island.population), PER_GENOME, k, desired=desired)
        island.next_offspring()
        parent = island.last_offspring.parent
        step = island._pending.desired - desired[parent]
        hits += step != 0.0
        steps.append(step)
        assert abs(step) <= DESIRED_STEP
    # point-mutated with the point rate 0.2, by U(-0.05, 0.05)
    assert abs(hits / n - 0.2) < 4 * np.sqrt(0.16 / n)
    moved = np.array([s for s in steps if s != 0.0])
    assert abs(moved.mean()) < 4 * 0.05 / np.sqrt(3 * len(moved))
    assert moved.min() < -0.04 and moved.max() > 0.04


def test_the_desire_is_clipped_to_the_unit_interval():
    p = IslandParams(mate_similarity="per_genome",
                     mutation=MutationParams(point_rate=1.0, structural=False))
    for start in (0.0, 1.0):
        island = Island.random(p, 3)
        island = Island(list(island.population), p, 3, desired=[start] * 10)
        for k in range(60):
            island.next_offspring()
            island.report(float(k))
        assert all(0.0 <= m <= 1.0 for m in island.desired)
    with pytest.raises(ValueError, match="desired"):
        Island(list(island.population), p, 3, desired=[1.5] * 10)


def test_a_survivor_takes_its_desire_into_the_population():
    island = Island.random(PER_GENOME, 5)
    for k in range(40):
        island.next_offspring()
        m = island._pending.desired
        slot = island.report(float(k + 1))
        if slot is not None:
            assert island.desired[slot] == m
    assert len(set(island.desired)) > 1


def test_a_migrant_carries_its_desire_and_one_without_starts_at_the_centre():
    a = Island(list(Island.random(PER_GENOME, 1).population), PER_GENOME, 1, desired=[0.3] * 10)
    b = Island.random(PER_GENOME, 2)
    ta, tb = a.emigrant(), b.emigrant()
    assert ta.desired == 0.3 and tb.desired == 0.74
    assert b.immigrate(ta.genome, ta.record, tb, ta.desired)
    assert b.desired[tb.slot] == 0.3
    assert a.immigrate(tb.genome, tb.record, ta)  # no desire sent: the centre
    assert a.desired[ta.slot] == 0.74


def test_checkpoint_and_population_files_keep_the_desire():
    island = Island.random(PER_GENOME, 9)
    for k in range(25):
        island.next_offspring()
        island.report(float(k))
    island.next_offspring()
    data = json.loads(json.dumps(island_state_to_dict(island)))
    back = island_state_from_dict(data)
    assert back.desired == island.desired and back._pending.desired == island._pending.desired
    for _ in range(5):  # and continues bit for bit
        assert back.active == island.active
        back.report(3.0)
        island.report(3.0)
        assert back.next_offspring() == island.next_offspring()
        assert back.desired == island.desired
    pop = population_to_dict([island, Island.random(IslandParams(), 0)])
    assert desired_from_dict(json.loads(json.dumps(pop))) == [list(island.desired), None]


def test_shared_hidden_ids_give_every_genome_the_same_ids_and_own_values():
    params = IslandParams()
    ids = shared_hidden_ids(params, np.random.default_rng(0))
    assert len(set(ids.tolist())) == 5
    pop = random_population(params, np.random.default_rng(1), 5, ids)
    assert all(g.hidden_ids == tuple(sorted(ids.tolist())) for g in pop)
    assert len({g.node_bias.tobytes() for g in pop}) == len(pop)
    assert all(similarity(pop[0], g) == 1.0 for g in pop)
    independent = random_population(params, np.random.default_rng(1), 5)
    assert np.mean([similarity(independent[0], g) for g in independent[1:]]) < 0.5
    assert FitnessRecord(0.0) == FitnessRecord(0.0)
