"""The compiled tick: order of the steps and agreement with the slow references (docs/spec.md §2, 4)."""

from __future__ import annotations

import numpy as np

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.sensors import sensor_scratch_size, sensors
from swarmevo.experiment.registry import paper_schedule
from swarmevo.genome import Genome
from swarmevo.network import Network


def _batch(seeds, seed=0):
    b = ArenaBatch(ArenaConfig(), seeds, paper_schedule("structural"))
    rng = np.random.default_rng(seed)
    genomes = [[Genome.random(rng) for _ in range(4)] for _ in seeds]
    b.set_genomes(genomes)
    return b, genomes


def test_tick_order_sensors_then_networks_then_motion():
    """Each tick: sensors of the current state -> 5 network updates -> motion.

    Replays the kernel with the slow Network reference driving step_actions on
    a copy: the trajectories agree bit for bit.
    """
    b, genomes = _batch([3, 4])
    replay = ArenaBatch.from_state_dict(b.state_dict())
    nets = [[Network(g) for g in row] for row in genomes]
    for _ in range(150):
        obs = replay.observations()
        motors = np.array([[nets[a][r].step(obs[a, r]) for r in range(4)] for a in range(2)])
        replay.step_actions(motors)
    b.run(150)
    assert np.array_equal(b.array("pose"), replay.array("pose"))
    assert np.array_equal(b.array("supply"), replay.array("supply"))


def test_observations_match_sensor_function():
    """observations() = the sensors module on the scene (stations first, then robots)."""
    b, _ = _batch([8])
    b.run(77)
    obs = b.observations()[0]
    s = b.scene(0)
    discs = np.array([[st["x"], st["y"], st["radius"]] for st in s["stations"]]
                     + [[r["x"], r["y"], r["radius"]] for r in s["robots"]])
    cols = np.array([st["color"] for st in s["stations"]] + [r["color"] for r in s["robots"]])
    boxes = np.array([[bx["x0"], bx["y0"], bx["x1"], bx["y1"]] for bx in s["boxes"]])
    box_col = np.array([bx["color"] for bx in s["boxes"]])
    wall_col = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    dirs = np.array([[np.cos(a), np.sin(a)] for a in s["robots"][0]["proximity_angles"]])
    scratch = np.zeros(sensor_scratch_size(len(discs), len(boxes)))
    for r, robot in enumerate(s["robots"]):
        out = np.zeros(12)
        sensors(robot["x"], robot["y"], robot["heading"], robot["radius"], 10 + r, 2.0, 2.0,
                0.25, wall_col, boxes, box_col, discs, cols, robot["fov"], dirs, 0.1, out,
                scratch)
        assert np.array_equal(out, obs[r])  # the same function on the same inputs
        assert np.array_equal(np.asarray(robot["sensors"]), obs[r])


def test_run_in_pieces_equals_one_call():
    a, _ = _batch([1, 2, 3])
    b, _ = _batch([1, 2, 3])
    ea = a.run(1000)
    parts = [b.run(n) for n in (1, 99, 400, 500)]
    assert np.array_equal(a.array("pose"), b.array("pose"))
    assert np.array_equal(a._net["act"], b._net["act"])
    assert len(ea) == sum(len(p) for p in parts)


def test_still_networks_before_set_genomes():
    b = ArenaBatch(ArenaConfig(actuator_noise=0.0), [5])
    pose = b.array("pose")
    b.run(100)
    assert np.array_equal(pose, b.array("pose"))  # zero net input: motors 0 (docs/spec.md §2)
    # with the default actuator noise the same robots drift (docs/spec.md §4.3)
    b = ArenaBatch(ArenaConfig(), [5])
    b.run(100)
    assert not np.array_equal(pose, b.array("pose"))
