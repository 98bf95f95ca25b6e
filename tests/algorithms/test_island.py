"""docs/spec.md §3: the island's cycle, Formula 2, survivor selection, mate selection, migration."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from scipy import stats

from swarmevo.algorithms.island import FitnessRecord, Island, IslandParams
from swarmevo.genome import Genome, LinkGene, MutationParams, similarity
from swarmevo.io import island_state_from_dict, island_state_to_dict

# Distinct links from inputs to (dangling) hidden ids: genomes of any size and
# overlap, hence any exact similarity 2 n_s / (n_a + n_b).
PAIRS = [(1000 + k % 12, k // 12) for k in range(4000)]


def links(pairs) -> Genome:
    return Genome((), [LinkGene(s, d, 0.5) for s, d in pairs])


def pair_with_similarity(n: int, common: int) -> tuple[Genome, Genome]:
    a = links(PAIRS[:n])
    b = links(PAIRS[:common] + PAIRS[n: 2 * n - common])
    return a, b


def test_initial_records_and_aligned_views():
    island = Island.random(IslandParams(mu=4), 0)
    assert island.records == (FitnessRecord(0.0),) * 4
    assert island.fitness == (0.0,) * 4
    assert len(island.population) == 4 and island.active is None
    assert island.last_offspring is None and island.migrations == 0


def test_formula_2_on_a_scripted_sequence_of_clone_scores():
    g = Genome.random(np.random.default_rng(0))
    island = Island([g], IslandParams(mu=1), 1, records=[FitnessRecord(10.0)])
    # f = (2 * 10 + sum s_i) / (2 + k): 24/3, 30/4, 32/5
    for score, fitness in ((4.0, 8.0), (6.0, 7.5), (2.0, 6.4)):
        island.next_offspring()
        assert island.report(score) is None
        assert island.fitness == (pytest.approx(fitness, abs=1e-12),)
    assert island.records[0] == FitnessRecord(10.0, 3.0, 12.0)
    offspring = island.next_offspring()
    # the parent is updated first, (32 + 7) / 6 = 6.5, then 7 > 6.5 replaces it
    assert island.report(7.0) == 0
    assert island.population == (offspring,) and island.records == (FitnessRecord(7.0),)
    assert island.last_offspring.score == 7.0 and island.last_offspring.replaced == 0


def test_formula_2_gives_each_parent_of_a_recombinant_half_weight():
    a, b = pair_with_similarity(50, 25)
    island = Island([a, b], IslandParams(mu=2), 2,
                    records=[FitnessRecord(10.0), FitnessRecord(20.0)])
    island.next_offspring()
    info = island.last_offspring
    assert info.recombinant and info.mate_similarity == 0.5
    assert island.report(4.0) is None
    assert island.records == (FitnessRecord(10.0, 0.5, 2.0), FitnessRecord(20.0, 0.5, 2.0))
    assert island.fitness == (pytest.approx(22 / 2.5), pytest.approx(42 / 2.5))


def survivor_island(own_scores) -> Island:
    # clone_weight 0: the parent update leaves every fitness equal to its own score
    rng = np.random.default_rng(3)
    params = IslandParams(mu=len(own_scores), recombination=False, clone_weight=0.0)
    pop = [Genome.random(rng) for _ in own_scores]
    return Island(pop, params, 4, records=[FitnessRecord(s) for s in own_scores])


def test_survivor_selection_replaces_the_lowest_and_ties_discard():
    island = survivor_island([5.0, 3.0, 4.0])
    before = island.population
    island.next_offspring()
    assert island.report(3.0) is None  # equal to the lowest fitness: discarded
    assert island.population == before
    child = island.next_offspring()
    assert island.report(3.5) == 1
    assert island.population[1] is child and island.fitness == (5.0, 3.5, 4.0)


def test_survivor_selection_among_equal_lowest_takes_the_lowest_index():
    island = survivor_island([5.0, 3.0, 3.0, 3.0])
    island.next_offspring()
    assert island.report(4.0) == 1
    island.next_offspring()
    assert island.report(4.0) == 2


@pytest.mark.parametrize(
    ("n", "common", "recombinant"),
    [(50, 25, True), (50, 49, True), (1000, 499, False), (1000, 981, False),
     (50, 50, False), (50, 30, True)],
)
def test_mate_selection_window_is_inclusive(n, common, recombinant):
    a, b = pair_with_similarity(n, common)
    assert similarity(a, b) == common / n
    island = Island([a, b], IslandParams(mu=2), 5)
    for _ in range(5):
        island.next_offspring()
        info = island.last_offspring
        assert info.recombinant is recombinant
        assert info.mate_similarity == (common / n if recombinant else None)
        assert info.mate == (1 - info.parent if recombinant else None)
        island.report(-1.0)


def test_recombination_off_always_clones():
    a, b = pair_with_similarity(50, 40)
    island = Island([a, b], IslandParams(mu=2, recombination=False), 6)
    for _ in range(10):
        island.next_offspring()
        assert not island.last_offspring.recombinant
        island.report(-1.0)


def test_parent_and_mate_selection_are_uniform():
    shared = PAIRS[:60]
    pop = [links(shared + PAIRS[100 + 10 * k: 110 + 10 * k]) for k in range(4)]
    island = Island(pop, IslandParams(mu=4), 7)
    parents, ranks = np.zeros(4, int), np.zeros(3, int)
    for _ in range(1200):
        island.next_offspring()
        info = island.last_offspring
        assert info.recombinant
        parents[info.parent] += 1
        others = [j for j in range(4) if j != info.parent]
        ranks[others.index(info.mate)] += 1
        island.report(-1.0)
    assert stats.chisquare(parents).pvalue > 0.001
    assert stats.chisquare(ranks).pvalue > 0.001


def test_adaptive_fitness_purges_a_maladapted_champion():
    rng = np.random.default_rng(8)
    pop = [Genome.random(rng) for _ in range(10)]
    champion = pop[0]
    records = [FitnessRecord(100.0)] + [FitnessRecord(10.0)] * 9
    island = Island(pop, IslandParams(recombination=False), 9, records=records)
    assert max(island.fitness) == island.fitness[0]
    # the environment changed: the champion's offspring now score 0, others 10
    for cycle in range(600):  # noqa: B007
        island.next_offspring()
        from_champion = island.population[island.last_offspring.parent] is champion
        island.report(0.0 if from_champion else 10.0)
        if not any(g is champion for g in island.population):
            break
    else:
        pytest.fail("the maladapted champion was never replaced")
    # its fitness 200 / (2 + k) must have fallen below 10: at least 19 offspring
    assert 19 <= cycle < 600


def test_a_parent_replaced_by_migration_is_not_updated():
    a, b = pair_with_similarity(50, 30)
    island = Island([a, b], IslandParams(mu=2), 10, records=[FitnessRecord(5.0)] * 2)
    island.next_offspring()
    info = island.last_offspring
    ticket = island.emigrant()
    newcomer, record = links(PAIRS[500:520]), FitnessRecord(50.0, 1.0, 5.0)
    assert island.immigrate(newcomer, record, ticket)
    assert island.population[ticket.slot] is newcomer and island.migrations == 1
    island.report(1.0)
    assert island.records[ticket.slot] == record  # the newcomer is no parent
    other = 1 - ticket.slot
    assert info.recombinant and island.records[other] == FitnessRecord(5.0, 0.5, 0.5)


def test_migration_halves():
    island = Island.random(IslandParams(mu=3, recombination=False), 11)
    active = island.next_offspring()
    before = island.population
    ticket = island.emigrant()
    assert ticket.genome is before[ticket.slot] and ticket.genome is not active
    assert ticket.record == island.records[ticket.slot]
    assert island.population == before  # no immigrate call: the island stays whole
    island.report(-1.0)
    # a stale ticket: the slot's member was replaced by survivor selection since
    island = survivor_island([1.0])
    ticket = island.emigrant()
    island.next_offspring()
    assert island.report(9.0) == 0
    now = island.population
    assert not island.immigrate(links(PAIRS[:3]), FitnessRecord(2.0), ticket)
    assert island.population == now and island.migrations == 0
    with pytest.raises(TypeError):
        island.immigrate("genome", FitnessRecord(1.0), ticket)


def run(island: Island, peer: Island, cycles: int, scores) -> list:
    seen = []
    for t in range(cycles):
        if island.active is None:
            seen.append(island.next_offspring())
        if t % 4 == 1:
            mine, theirs = island.emigrant(), peer.emigrant()
            island.immigrate(theirs.genome, theirs.record, mine)
            peer.immigrate(mine.genome, mine.record, theirs)
        island.report(float(scores.integers(10)))
        seen.append(island.next_offspring())
        seen.append(island.fitness)
    return seen


def test_checkpoint_continues_bit_identically():
    params = IslandParams(mu=5, mutation=MutationParams(structural_rate=0.3))
    island = Island.random(params, np.random.SeedSequence(12))
    peer = Island.random(params, 13)
    run(island, peer, 20, np.random.default_rng(0))
    assert island.active is not None  # a pending offspring is captured too
    restored = island_state_from_dict(json.loads(json.dumps(island_state_to_dict(island))))
    peer_copy = island_state_from_dict(island_state_to_dict(peer))
    assert island_state_to_dict(restored) == island_state_to_dict(island)
    a = run(island, peer, 20, np.random.default_rng(1))
    b = run(restored, peer_copy, 20, np.random.default_rng(1))
    assert a == b and island_state_to_dict(island) == island_state_to_dict(restored)
    assert restored.migrations == island.migrations > 0


def test_global_random_state_changes_nothing():
    def trajectory(disturb: bool) -> list:
        island = Island.random(IslandParams(mu=4), 14)
        out = []
        for t in range(15):
            if disturb:
                random.seed(t)
                np.random.seed(t)  # noqa: NPY002 (the point: global state must not matter)
                np.random.random(7)  # noqa: NPY002
            out.append(island.next_offspring())
            island.report(float(t % 5))
        return out + [island.population]

    assert trajectory(False) == trajectory(True)


def test_generator_kinds_and_misuse():
    params = IslandParams(mu=2)
    pop = list(pair_with_similarity(20, 15))
    outs = [Island(pop, params, r).next_offspring()
            for r in (15, np.random.SeedSequence(15), np.random.default_rng(15))]
    assert outs[0] == outs[1] == outs[2]
    with pytest.raises(TypeError):
        Island(pop, params, None)
    with pytest.raises(ValueError, match="mu"):
        Island(pop, IslandParams(mu=3), 1)
    island = Island(pop, params, 1)
    with pytest.raises(RuntimeError):
        island.report(1.0)
    island.next_offspring()
    with pytest.raises(RuntimeError):
        island.next_offspring()
    with pytest.raises(ValueError):
        island.report(float("nan"))
    with pytest.raises(ValueError):
        IslandParams(similarity_window=(0.9, 0.5))
    assert len(Island.random(IslandParams(mu=3.0), 1).population) == 3  # integral float mu
    assert FitnessRecord(3.0, 1.0, 2.0).fitness == pytest.approx(8 / 3)


def test_offspring_is_the_mutated_clone_or_recombinant_with_the_island_params():
    # docs/spec.md §3 step 3: offspring = recombinant of parent and mate, or a clone,
    # then mutated with the island's own mutation settings (draw order as documented).
    from swarmevo.genome import mutate, recombine

    pop = [links(PAIRS[:60] + PAIRS[100 + 10 * k: 110 + 10 * k]) for k in range(3)]
    pop.append(links(PAIRS[2000:2030]))  # similarity 0 to the others: never a mate
    mutation = MutationParams(point_rate=0.5, structural_rate=0.3, init_weight_range=0.1)
    for recombination in (True, False):
        params = IslandParams(mu=4, recombination=recombination, mutation=mutation)
        island = Island(pop, params, 21)
        twin = np.random.default_rng(21)
        kinds = set()
        for _ in range(30):
            child = island.next_offspring()
            info = island.last_offspring
            i = int(twin.integers(4))
            assert info.parent == i
            cands = [j for j in range(4) if j != i
                     and 0.5 <= similarity(pop[i], pop[j]) <= 0.98] if recombination else []
            if cands:
                mate = cands[int(twin.integers(len(cands)))]
                assert info.mate == mate
                expect = recombine(pop[i], pop[mate], twin)
            else:
                assert info.mate is None and not info.recombinant
                expect = pop[i]
            expect = mutate(expect, twin, mutation, params.layout)
            assert child == expect and child != pop[i]
            kinds.add(info.recombinant)
            island.report(-1.0)  # never survives: the population stays pop
        assert kinds == ({True, False} if recombination else {False})


def test_emigrant_is_a_uniform_member_with_its_record():
    pop = [links(PAIRS[10 * k: 10 * k + 10]) for k in range(5)]
    records = [FitnessRecord(float(k), 0.5, 1.0) for k in range(5)]
    island = Island(pop, IslandParams(mu=5, recombination=False), 22, records=records)
    counts = np.zeros(5, int)
    for _ in range(1000):
        ticket = island.emigrant()
        assert ticket.genome is pop[ticket.slot] and ticket.record == records[ticket.slot]
        counts[ticket.slot] += 1
    assert stats.chisquare(counts).pvalue > 0.001
