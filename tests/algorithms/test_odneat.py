"""docs/spec.md §3.9: odNEAT on hand-built genomes and scripted lifetimes with
known outcomes: species, the tabu list, energy and maturation, exchange."""

from __future__ import annotations

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmevo.algorithms.odneat import OdneatParams, OdneatRobot, value_distance
from swarmevo.algorithms.registry import exchange
from swarmevo.errors import GenomeFormatError
from swarmevo.genome import Genome, MutationParams, similarity
from swarmevo.io import robot_state_from_dict, robot_state_to_dict

COPY = MutationParams(point_rate=0.0, structural_rate=0.0)  # offspring = its parent
# A, B share five genes (similarity 10/12): one species; C shares none with them;
# D is similar to B (8/12) but not to A (4/10)
A = Genome([(1, 0.0), (2, 0.0)], [(1000, 1, 1.0), (1, 1012, 1.0), (2, 1013, 1.0)])
B = Genome([(1, 0.0), (2, 0.0), (3, 0.0)],
           [(1000, 1, 1.0), (1, 1012, 1.0), (2, 1013, 1.0), (3, 1012, 1.0)])
C = Genome([(50, 0.0)], [(1000, 50, 1.0), (50, 1012, 1.0)])
D = Genome([(2, 0.0), (3, 0.0)], [(1001, 3, 1.0), (2, 1013, 1.0), (3, 1012, 1.0)])


def params(**kw) -> OdneatParams:
    base = dict(population_size=4, mutation=COPY, recombination=False, period_ticks=100,
                initial_energy=100.0, max_energy=150.0, energy_per_point=2.0, energy_cost=0.5,
                maturation=0)
    return OdneatParams(**{**base, **kw})


def shifted(g: Genome, by: float) -> Genome:
    """``g`` with its first link weight moved by ``by``."""
    w = g.link_weight.copy()
    w[0] += by
    return Genome.from_arrays(g.node_ids, g.node_bias, g.link_src, g.link_dst, w)


def test_the_hand_built_genomes_are_what_the_tests_say():
    assert similarity(A, B) == pytest.approx(10 / 12) and similarity(A, C) == 0.0
    assert similarity(D, B) == pytest.approx(8 / 12) and similarity(D, A) == pytest.approx(0.4)


# -- species ------------------------------------------------------------------------
def test_species_by_similarity_to_the_representative():
    robot = OdneatRobot([A, C, B, D], params(compatibility=0.5), 0)
    # B joins A's species; C and D found their own: D is compared with A (the
    # species' member in the lowest slot), not with B
    assert robot.species == (0, 1, 0, 2)
    assert OdneatRobot([A, B], params(compatibility=0.9), 0).species == (0, 1)
    assert OdneatRobot([A, C], params(compatibility=0.0), 0).species == (0, 0)


def test_species_ids_are_never_reused():
    robot = OdneatRobot([A, C], params(population_size=2), 0, fitness=[5.0, 1.0])
    assert robot.accept(D, 2.0) == 1  # C, the only member of species 1, leaves
    assert robot.species == (0, 2)  # D founds species 2; 1 is not handed out again
    assert robot.serials == (0, 2)


def test_the_species_is_chosen_by_average_adjusted_fitness():
    # species 0 (A, B: fitness 8 each) has average adjusted fitness 8 / 2 = 4,
    # species 1 (C: fitness 12) has 12: C's species is chosen 3 times in 4
    robot = OdneatRobot([A, B, C], params(population_size=3), 7, fitness=[8.0, 8.0, 12.0])
    picks = []
    for _ in range(2000):
        picks.append(robot.next_offspring() == C)
        robot._active = None  # breed again from the same population
    assert sum(picks) / len(picks) == pytest.approx(0.75, abs=0.03)


# -- the tabu list -----------------------------------------------------------------
def end_lifetime(robot: OdneatRobot) -> Genome:
    """Run one controller until its energy is gone: a failure."""
    g = robot.next_offspring()
    while not robot.lifetime_ended:
        robot.report(0.0)
    return g


def test_a_failed_genome_enters_the_tabu_list_and_is_refused():
    robot = OdneatRobot([A], params(), 0)
    assert end_lifetime(robot) == A
    assert robot.tabu == (A,)
    assert robot.is_tabu(A) and robot.is_tabu(shifted(A, 0.1))  # 0.1 / 5 genes = 0.02
    assert not robot.is_tabu(shifted(A, 1.0))  # 0.2 > tabu_value_distance 0.05
    assert not robot.is_tabu(C) and not robot.is_tabu(B)  # B: similarity 0.83 < 0.98
    assert robot.accept(A, 99.0) is None and robot.accept(shifted(A, 0.1), 99.0) is None
    assert robot.accept(shifted(A, 1.0), 99.0) is not None


def test_tabu_matching_needs_both_similarity_and_values():
    robot = OdneatRobot([A], params(tabu_similarity=0.8), 0)
    end_lifetime(robot)
    assert robot.is_tabu(B)  # similarity 0.83, the five shared values equal
    assert not OdneatRobot([A], params(), 0).is_tabu(A)  # nothing failed yet
    assert value_distance(A, C) == float("inf")


def test_new_genomes_must_differ_from_the_tabu_list():
    for seed in range(20):
        # a failure scores fitness 0, so both species stay equally likely
        robot = OdneatRobot([A, C], params(max_redraws=60, initial_energy=10.0), seed)
        first = end_lifetime(robot)
        other = C if first == A else A
        # the failed genome is tabu; bred again it is drawn again until it differs
        assert robot.next_offspring() == other, seed


def test_when_every_draw_is_tabu_the_last_is_kept():
    robot = OdneatRobot([A], params(max_redraws=3), 0)
    end_lifetime(robot)
    assert robot.next_offspring() == A  # only A can be bred: kept after the redraws


def test_tabu_entries_time_out_and_the_oldest_leave_first():
    big = MutationParams(point_rate=1.0, point_range=1.0, structural_rate=0.0)
    robot = OdneatRobot([A], params(mutation=big, tabu_timeout=2, tabu_size=10), 1)
    g1 = end_lifetime(robot)
    g2 = end_lifetime(robot)
    assert robot.tabu == (g1, g2)
    g3 = end_lifetime(robot)
    assert robot.tabu == (g2, g3)  # g1 stayed two lifetimes
    robot = OdneatRobot([A], params(mutation=big, tabu_timeout=100, tabu_size=2), 1)
    gs = [end_lifetime(robot) for _ in range(3)]
    assert robot.tabu == tuple(gs[1:])  # full: the oldest left


def test_a_failure_like_a_tabu_genome_refreshes_it():
    robot = OdneatRobot([A], params(tabu_timeout=2), 0)
    end_lifetime(robot)
    end_lifetime(robot)  # A again (the only genome): refreshed, not added twice
    end_lifetime(robot)
    assert robot.tabu == (A,) and robot.state().tabu[0][1] == 2


# -- energy and maturation -----------------------------------------------------------
def test_energy_rises_with_points_falls_with_time_and_is_capped():
    robot = OdneatRobot([A], params(), 0)
    g = robot.next_offspring()
    assert robot.energy == 100.0
    robot.report(10.0)  # 100 + 2 * 10 - 0.5 * 100
    assert robot.energy == 70.0
    robot.report(100.0)  # 70 + 200 - 50, capped at 150
    assert robot.energy == 150.0
    assert robot.next_offspring() == g and not robot.lifetime_ended
    assert robot.evaluations == 2 and robot.lifetimes == 0


def test_a_controller_is_not_replaced_before_its_maturation():
    robot = OdneatRobot([A], params(maturation=400), 0)
    g = robot.next_offspring()
    assert robot.report(0.0) is None and robot.energy == 50.0
    robot.report(0.0)
    robot.report(0.0)  # energy 0 at age 300 < 400: it goes on
    assert robot.energy == 0.0 and not robot.lifetime_ended and robot.next_offspring() is g
    robot.report(40.0)  # 0 + 80 - 50: it recovers, and lives on after maturing
    assert robot.energy == 30.0 and not robot.lifetime_ended
    slot = robot.report(0.0)  # 0 at age 500 >= 400: the lifetime ends
    assert robot.lifetime_ended and robot.energy is None and robot.lifetimes == 1
    # its fitness is the average energy level: (50 + 0 + 0 + 30 + 0) / 5
    assert slot == 1 and robot.fitness[slot] == pytest.approx(16.0)
    assert robot.last_offspring.score == pytest.approx(16.0)
    assert robot.last_offspring.replaced == 1


def test_the_effective_maturation_is_exact():
    # energy 100, 50 a period of 100 ticks: no controller can end before 200 ticks
    assert params().earliest_end() == 200
    assert [params(maturation=m).effective_maturation() for m in (0, 150, 200, 201, 400)] \
        == [200, 200, 200, 300, 400]
    assert params(initial_energy=120.0).earliest_end() == 300
    assert params(energy_cost=0.0).effective_maturation() is None
    # the benchmark's defaults: 100 energy, 0.02 x 2,500 a period: 2,500 and 5,000 are one
    d = OdneatParams()
    assert {OdneatParams(maturation=m).effective_maturation() for m in (0, 2500, 5000)} == {5000}
    assert d.effective_maturation() == 5000
    assert OdneatParams(maturation=10_000).effective_maturation() == 10_000


@settings(max_examples=60, deadline=None)
@given(maturation=st.integers(0, 1000), initial=st.floats(1.0, 150.0),
       cost=st.floats(0.05, 2.0), period=st.integers(1, 200))
def test_a_pointless_controller_ends_at_the_effective_maturation(maturation, initial, cost,
                                                                 period):
    p = params(maturation=maturation, initial_energy=initial, energy_cost=cost,
               period_ticks=period)
    end = p.effective_maturation()
    assume(end // period <= 2000)
    robot = OdneatRobot([A], p, 0)
    robot.next_offspring()
    age = 0
    while not robot.lifetime_ended:  # brute force: report no points until it ends
        robot.report(0.0)
        age += period
    assert age == end


def test_a_lifetime_ends_by_survivor_selection_into_the_population():
    robot = OdneatRobot([A, C], params(population_size=2), 3, fitness=[5.0, 30.0])
    g = robot.next_offspring()
    parents = robot.active_parents
    robot.report(40.0)  # 100 + 80 - 50 = 130
    while not robot.lifetime_ended:
        robot.report(0.0)
    # fitness > the worst member's (5): it takes A's slot with a new serial
    fit = robot.last_offspring.score
    assert fit > 5.0 and robot.population[0] == g and robot.serials[0] == 2
    assert parents in ((0,), (1,))
    weak = OdneatRobot([A, C], params(population_size=2, initial_energy=10.0), 3,
                       fitness=[50.0, 60.0])
    end_lifetime(weak)  # fitness 0: discarded, the population unchanged
    assert weak.last_offspring.replaced is None and weak.population == (A, C)


# -- exchange at encounters -----------------------------------------------------------
def test_the_offer_is_the_fittest_member():
    robot = OdneatRobot([A, C, B], params(), 0, fitness=[5.0, 9.0, 9.0])
    offer = robot.offer()
    assert offer.genome == C and offer.fitness == 9.0 and offer.serial == 1  # ties: first


def test_acceptance_rules():
    robot = OdneatRobot([A, C], params(population_size=3), 0, fitness=[5.0, 1.0])
    assert robot.accept(D, 0.0) == 2  # a free slot takes any genome not tabu
    assert robot.accept(D, 9.0) is None  # already a member
    assert robot.accept(shifted(B, 1.0), 0.0) is None  # full, not fitter than the worst (0)
    assert robot.accept(shifted(B, 1.0), 0.1) == 2  # fitter than D (0): takes D's slot
    assert robot.migrations == 2 and robot.serials == (0, 1, 3)


def test_robots_that_meet_exchange_their_best_genomes():
    a = OdneatRobot([A, B], params(population_size=2), 0, fitness=[3.0, 7.0])
    b = OdneatRobot([C, D], params(population_size=2), 1, fitness=[1.0, 6.0])
    t_ab, t_ba = exchange("odneat", a, b, 0, 1, 0.0, 0.0)
    # a got D (6 > its worst, A's 3) in slot 0; b got B (7 > C's 1) in slot 0
    assert (t_ab.origin, t_ab.destination, t_ab.origin_serial) == (1, 0, 1)
    assert (t_ab.slot, t_ab.serial, t_ab.genome) == (0, 2, D)
    assert (t_ba.origin, t_ba.destination, t_ba.slot, t_ba.genome) == (0, 1, 0, B)
    assert a.population == (D, B) and b.population == (B, D)
    # again: each offers B (7), already a member of both: refused
    again = exchange("odneat", a, b, 0, 1, 0.0, 0.0)
    assert [(t.slot, t.serial) for t in again] == [(-1, -1), (-1, -1)]


# -- state ----------------------------------------------------------------------------
def test_bad_settings_and_starts_are_refused():
    with pytest.raises(ValueError, match="initial_energy must be > 0 and at most max_energy"):
        params(initial_energy=300.0)
    with pytest.raises(ValueError, match="compatibility"):
        params(compatibility=1.5)
    with pytest.raises(ValueError, match="1 to 4 genomes"):
        OdneatRobot([A] * 5, params(), 0)


def test_a_checkpoint_with_impossible_values_is_refused():
    robot = OdneatRobot([A, C], params(), 0)
    robot.next_offspring()
    data = robot_state_to_dict(robot)
    assert robot_state_from_dict(data).state() == robot.state()
    for path, value in ((("active", "energy"), 1e9), (("next_serial",), 1),
                        (("members", 0, "species"), 99), (("tabu",), [{"genome": data[
                            "members"][0]["genome"], "lifetimes_left": 99}])):
        bad = robot_state_to_dict(robot)
        target = bad
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        with pytest.raises(GenomeFormatError):
            robot_state_from_dict(bad)


def test_params_round_trip_through_the_codec():
    p = params(tabu_size=3, compatibility=0.7, mutation=MutationParams(network="P",
                                                                       structural=False))
    robot = OdneatRobot([Genome(links=[(1000, 1012, 0.5)])], p, 0)
    assert robot_state_from_dict(robot_state_to_dict(robot)).params == p
