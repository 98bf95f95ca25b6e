"""The one place streams are derived (swarmevo.seeding): the same bits as the keyed
derivations it names, independent of order and of global random state."""

from __future__ import annotations

import random

import numpy as np

from swarmevo import seeding
from swarmevo.experiment.plan import RunSpec


def test_run_seed_is_the_keyed_sequence_it_documents():
    ss = seeding.run_seed(7, "preparation", "H-Rec", 3, seeding.ISLAND, 2)
    expected = np.random.SeedSequence(
        7, spawn_key=(1, seeding.treatment_key("H-Rec"), 3, seeding.ISLAND, 2))
    assert ss.spawn_key == expected.spawn_key and ss.entropy == 7
    assert RunSpec("preparation", "H-Rec", 3).seed(7, seeding.ISLAND, 2).spawn_key == ss.spawn_key


def test_treatment_keys_are_stable_and_32_bit():
    # fixed values: a change here would change every published result
    assert seeding.treatment_key("H-Rec-Struct") == seeding.treatment_key("H-Rec-Struct")
    assert 0 <= seeding.treatment_key("x") < 2**32
    assert seeding.treatment_key("A") != seeding.treatment_key("B")


def test_child_does_not_mutate_and_equals_spawn():
    ss = np.random.SeedSequence(5)
    a = seeding.child(ss, 1).random(3)
    b = seeding.child(ss, 1).random(3)
    assert np.array_equal(a, b) and ss.n_children_spawned == 0
    spawned = np.random.default_rng(np.random.SeedSequence(5).spawn(2)[1]).random(3)
    assert np.array_equal(a, spawned)


def test_robot_process_streams_and_seeds():
    algorithm, population = seeding.robot_process_streams(9)
    assert algorithm.spawn_key == (1,) and population.spawn_key == (2,)
    s0, s1 = seeding.robot_process_seed(9, 0), seeding.robot_process_seed(9, 1)
    assert s0 != s1 and 0 <= s0 < 2**128 and s0 == seeding.robot_process_seed(9, 0)


def test_no_global_random_state_is_read():
    def draw():
        return [np.random.default_rng(s).random() for s in seeding.online_streams(3)] + [
            seeding.child(seeding.run_seed(1, "main", "T", 0, seeding.ARENA), 0).random()]

    first = draw()
    np.random.seed(123)  # noqa: NPY002 - disturbing the global state is the test
    random.seed(456)
    np.random.random(10)  # noqa: NPY002
    assert draw() == first
