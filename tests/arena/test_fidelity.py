"""The arena's assumption settings (docs/spec.md §4, §6): noise, start, occupancy, recharge,
robot contacts.

The first test is the regression test of the zero-input trap that the v1
defaults created: a perceptron whose 12 inputs are all exactly 0 commands
exactly 0, so without actuator noise it never moves again.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.genome import Genome

EMPTY = {"boxes": (), "n_stations": 0}


def _placed(cfg, pose, stations=None, seed=1):
    """A one-arena batch with robots (and stations) put where a test wants them."""
    d = ArenaBatch(cfg, [seed]).state_dict()
    d["state"]["pose"][0] = pose
    if stations is not None:
        d["state"]["stations"][0] = stations
    return ArenaBatch.from_state_dict(d)


def _trapped(noise: float) -> ArenaBatch:
    """One perceptron robot 0.14 m in front of a black bottom-wall stripe, facing it."""
    cfg = ArenaConfig(n_robots=1, actuator_noise=noise, **EMPTY)
    b = _placed(cfg, np.array([[0.625, 0.14, -np.pi / 2]]))
    genome = Genome.random(np.random.default_rng(3), "P")
    b.set_genomes([[genome]])
    return b


def test_zero_input_trap_is_the_v1_standstill():
    b = _trapped(0.0)
    assert np.array_equal(b.observations(), np.zeros((1, 1, 12)))  # only black, wall out of range
    pose = b.array("pose")
    b.run(5000)
    assert np.array_equal(b.array("pose"), pose)  # never moves again


def test_actuator_noise_frees_the_trapped_robot():
    b = _trapped(0.05)
    pose = b.array("pose")
    b.run(10)
    assert np.hypot(*(b.array("pose")[0, 0, :2] - pose[0, 0, :2])) > 0
    # and within a few hundred ticks it sees something other than black
    seen = False
    for _ in range(50):
        b.run(10)
        seen |= bool(b.observations().any())
    assert seen


def test_actuator_noise_has_the_documented_sd():
    """Heading change per tick from noise alone: dt * (vr - vl) / axle with each
    wheel N(0, (0.05 vmax)^2), so sd = dt * sqrt(2) * 0.05 * vmax / axle."""
    cfg = ArenaConfig(n_robots=4, **EMPTY)
    pose = np.array([[0.5, 0.5, 0.0], [1.5, 0.5, 0.0], [0.5, 1.5, 0.0], [1.5, 1.5, 0.0]])
    b = _placed(cfg, pose)
    turns, steps = [], []
    for _ in range(3000):
        before = b.array("pose")[0]
        b.step_actions(np.zeros((1, 4, 2)))
        after = b.array("pose")[0]
        turns.append(np.angle(np.exp(1j * (after[:, 2] - before[:, 2]))))
        steps.append(np.hypot(*(after[:, :2] - before[:, :2]).T))
    turns = np.concatenate(turns)
    expected = cfg.dt * np.sqrt(2) * 0.05 * cfg.max_wheel_speed / cfg.axle_length
    assert abs(turns.mean()) < 4 * expected / np.sqrt(len(turns))
    assert turns.std() == pytest.approx(expected, rel=0.05)
    # forward speed 0.5 (vl + vr): |N(0, 0.5 sd^2 * 2)| has mean sd_v * sqrt(2/pi)
    sd_v = np.sqrt(0.5) * 0.05 * cfg.max_wheel_speed
    assert np.concatenate(steps).mean() == pytest.approx(cfg.dt * sd_v * np.sqrt(2 / np.pi),
                                                         rel=0.05)


def test_noisy_wheels_are_clipped_to_max_speed():
    cfg = ArenaConfig(n_robots=1, actuator_noise=0.5, **EMPTY)
    b = _placed(cfg, np.array([[1.0, 1.0, 0.0]]))
    for _ in range(200):
        before = b.array("pose")[0, 0]
        b.step_actions(np.ones((1, 1, 2)))
        after = b.array("pose")[0, 0]
        assert np.hypot(*(after[:2] - before[:2])) <= cfg.max_wheel_speed * cfg.dt * (1 + 1e-12)
        if not 0.2 < after[0] < 1.8 or not 0.2 < after[1] < 1.8:
            break


def test_noise_is_reproducible_and_per_arena():
    cfg = ArenaConfig()
    one = ArenaBatch(cfg, [11])
    two = ArenaBatch(cfg, [11, 12])
    one.run(500)
    two.run(500)
    assert np.array_equal(one.array("pose")[0], two.array("pose")[0])
    again = ArenaBatch.from_state_dict(two.state_dict())
    two.run(300)
    again.run(300)
    assert np.array_equal(two.array("pose"), again.array("pose"))


def test_sensor_noise():
    pose = np.array([[0.625, 0.14, -np.pi / 2]])
    clean = _placed(ArenaConfig(n_robots=1, actuator_noise=0.0, **EMPTY), pose)
    noisy = _placed(ArenaConfig(n_robots=1, actuator_noise=0.0, sensor_noise=0.1, **EMPTY), pose)
    assert not clean.observations().any()
    obs = noisy.observations()
    assert np.array_equal(obs, noisy.observations())  # one reading per tick
    values = []
    for _ in range(400):
        noisy.step_actions(np.zeros((1, 1, 2)))
        values.append(noisy.observations().ravel())
    values = np.concatenate(values)
    assert values.min() >= 0.0 and values.max() <= 1.0
    # clipped N(0, 0.1): half the readings stay 0, the others are |z| * 0.1
    assert np.mean(values == 0.0) == pytest.approx(0.5, abs=0.03)
    assert values[values > 0].mean() == pytest.approx(0.1 * np.sqrt(2 / np.pi), rel=0.06)


def test_robots_start_outside_every_charging_range():
    for outside in (True, False):
        cfg = ArenaConfig(start_outside_charge_range=outside)
        inside = 0
        for seed in range(150):
            b = ArenaBatch(cfg, [seed])
            st, pose = b.array("stations")[0], b.array("pose")[0]
            d = np.hypot(pose[:, None, 0] - st[None, :, 0], pose[:, None, 1] - st[None, :, 1])
            inside += int((d <= cfg.charge_range).any())
        if outside:
            assert inside == 0
        else:
            assert inside > 0  # the v1 placement: 0.02 m clearance is inside the 0.03 m margin


def _two_stations(single: bool) -> ArenaBatch:
    cfg = ArenaConfig(boxes=(), n_stations=2, n_robots=1, actuator_noise=0.0,
                      single_station=single)
    stations = np.array([[1.0, 1.0], [1.2, 1.0]])
    # in range of both (0.11 m), nearer to station 1
    return _placed(cfg, np.array([[1.105, 1.03, 0.0]]), stations)


def test_a_robot_occupies_at_most_one_station_the_nearer():
    b = _two_stations(True)
    for _ in range(100):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.array("occupant").tolist() == [[-1, 0]]
    assert b.scores.tolist() == [[4]] and b.array("supply").tolist() == [[20, 16]]


def test_v1_lets_a_robot_occupy_two_stations():
    b = _two_stations(False)
    for _ in range(100):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.array("occupant").tolist() == [[0, 0]]
    assert b.scores.tolist() == [[8]]


def _parked(rule: str) -> ArenaBatch:
    cfg = ArenaConfig(boxes=(), n_stations=1, n_robots=1, actuator_noise=0.0, recharge_rule=rule)
    return _placed(cfg, np.array([[1.1, 1.0, 0.0]]), np.array([[1.0, 1.0]]))


def test_paper_recharge_rule_an_occupied_empty_station_stays_empty():
    b = _parked("nobody_in_range")
    for _ in range(20 * 25 + 1000):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.scores.tolist() == [[20]] and b.array("supply").tolist() == [[0]]


def test_recharge_whenever_nobody_charges_refills_an_occupied_empty_station():
    b = _parked("nobody_charging")
    for _ in range(20 * 25):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.scores.tolist() == [[20]] and b.array("supply").tolist() == [[0]]
    for _ in range(125):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.array("supply").tolist() == [[1]]
    for _ in range(25):
        b.step_actions(np.zeros((1, 1, 2)))
    assert b.scores.tolist() == [[21]]  # the occupant charges again


def test_push_contacts_let_a_robot_push_another_block_does_not():
    """robot_contacts: robot 0 drives 100 ticks at full speed (2 mm per tick) into robot 1,
    1 cm ahead and at rest. "block": it stops at contact. "push": after 5 ticks
    they touch; then each tick's 2 mm overlap is shared, and the pair moves on at
    half speed (equal masses)."""
    r = ArenaConfig().robot_radius
    start = np.array([[0.5, 1.0, 0.0], [0.5 + 2 * r + 0.01, 1.0, 0.0]])
    drive = np.array([[[1.0, 1.0], [0.0, 0.0]]])
    end = {}
    for contacts in ("block", "push"):
        cfg = ArenaConfig(n_robots=2, actuator_noise=0.0, robot_contacts=contacts, **EMPTY)
        b = _placed(cfg, start)
        for _ in range(100):
            b.step_actions(drive)
        end[contacts] = b.array("pose")[0]
    assert np.array_equal(end["block"][1], start[1])
    assert end["block"][0, 0] == pytest.approx(0.51, abs=1e-9)
    assert end["push"][1, 0] == pytest.approx(start[1, 0] + 95 * 0.001, abs=1e-6)
    assert end["push"][0, 0] == pytest.approx(0.51 + 95 * 0.001, abs=1e-6)
    assert end["push"][1, 1] == pytest.approx(1.0, abs=1e-12) and end["push"][1, 2] == 0.0
