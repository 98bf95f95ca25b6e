"""The robot-state codecs refuse states no algorithm can reach (serials, slots,
weights of the pending offspring, step sizes, adoptions), in one line each,
as GenomeFormatError; states the algorithms do reach round-trip."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from swarmevo.algorithms.island import Island, IslandParams
from swarmevo.algorithms.medea import MedeaParams, MedeaRobot
from swarmevo.algorithms.mu1online import Mu1Online, Mu1OnlineParams
from swarmevo.genome import Genome
from swarmevo.io import GenomeFormatError, robot_state_from_dict, robot_state_to_dict


def _island(pending: bool) -> dict:
    island = Island.random(IslandParams(mu=4), 3)
    for score in (1.0, 5.0, 2.0, 7.0):
        island.next_offspring()
        island.report(score)
    if pending:
        island.next_offspring()
    return json.loads(json.dumps(robot_state_to_dict(island)))


def _mu1() -> dict:
    robot = Mu1Online.random(Mu1OnlineParams(mu=3), 4)
    for score in (1.0, 3.0, 2.0):
        robot.next_offspring()
        robot.report(score)
    robot.next_offspring()
    return json.loads(json.dumps(robot_state_to_dict(robot)))


def _medea() -> dict:
    robot = MedeaRobot(Genome.random(np.random.default_rng(1), "H"), MedeaParams(), 3)
    robot.receive(1, Genome.random(np.random.default_rng(2), "H"), 1.0)
    robot.report(2.0)
    return json.loads(json.dumps(robot_state_to_dict(robot)))


def test_reachable_states_round_trip():
    for doc in (_island(False), _island(True), _mu1(), _medea()):
        assert robot_state_to_dict(robot_state_from_dict(copy.deepcopy(doc))) == doc


def _set(path, value):
    def edit(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


CASES = [
    (lambda: _island(False), _set(("next_serial",), 10**6), "more than mu + evaluations"),
    (lambda: _island(False), _set(("last", "parent"), 10**6), "parent 1000000 is not a slot"),
    (lambda: _island(False), _set(("last", "replaced"), 4), "replaced 4 is not a slot"),
    (lambda: _island(False), _set(("last", "mate_similarity"), 2.0), "outside [0, 1]"),
    (lambda: _island(True), _set(("pending", "weight"), 1e4), "neither clone_weight"),
    (lambda: _island(True), _set(("pending", "parent_serials"), [10**6]),
     "parents are not serials of this island"),
    (_mu1, _set(("members", 0, "sigma"), 1e6), "sigma 1e+06 outside"),
    (_mu1, _set(("members", 1, "evaluations"), 10**6), "1000000 evaluations of"),
    (_mu1, _set(("next_serial",), 10**6), "more than mu + evaluations"),
    (_mu1, _set(("pending", "slot"), 10**6), "pending offspring names no slot"),
    (_medea, _set(("adoptions",), 5), "not one serial per adoption"),
    (_medea, _set(("next_serial",), 10**6), "not one serial per adoption"),
]


@pytest.mark.parametrize("make,edit,match", CASES)
def test_unreachable_states_are_refused_in_one_line(make, edit, match):
    doc = make()
    edit(doc)
    with pytest.raises(GenomeFormatError) as err:
        robot_state_from_dict(doc, "robot 0")
    message = str(err.value)
    assert "\n" not in message and match in message and message.startswith("robot 0"), message
