"""Station relocation, the ``relocate`` schedule entry (docs/spec.md §4.5)."""

from __future__ import annotations

import json
import tomllib
from importlib.resources import files

import numpy as np
import pytest
from pydantic import ValidationError

from swarmevo.analysis.load import ChangePoint, _change_points
from swarmevo.arena.batch import ArenaBatch, station_layout
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import box_arrays
from swarmevo.arena.schedule import (
    RELOCATE,
    Change,
    Relocate,
    ScheduleError,
    check_relocations,
    expand,
    parse_entries,
)
from swarmevo.errors import ConfigError
from swarmevo.experiment import load_experiment
from swarmevo.experiment.config import parse_experiment
from swarmevo.experiment.plan import ARENA, RunSpec, plan_runs
from swarmevo.genome import Genome
from tests.arena.reference import ref_proximity, ref_vision

ONE = {"boxes": (), "n_stations": 1, "n_robots": 1, "actuator_noise": 0.0}
STILL = np.zeros((1, 1, 2))
#: the fixed layout of the change suite's relocation treatment
LAYOUT = [(0.2, 0.2), (1.0, 0.2), (1.8, 0.2), (1.0, 0.8), (0.2, 1.0), (0.5, 1.1), (1.5, 1.2),
          (1.8, 1.1), (0.4, 1.8), (1.4, 1.8)]


def _moves(tick, layout=LAYOUT):
    return [Relocate(tick=tick, station=s, x=x, y=y) for s, (x, y) in enumerate(layout)]


def _placed(cfg, schedule, pose, stations, seed=1):
    """A one-arena batch with its robots and stations put where a test wants them."""
    d = ArenaBatch(cfg, [seed], schedule).state_dict()
    d["state"]["pose"][0] = pose
    d["state"]["stations"][0] = stations
    return ArenaBatch.from_state_dict(d)


def _run(b, n):
    for _ in range(n):
        b.step_actions(STILL)


def _same_state(a, b, skip=()):
    sa, sb = a.state_dict(), b.state_dict()
    assert sa["tick"] == sb["tick"]
    for k in set(sa["state"]) - set(skip):
        np.testing.assert_array_equal(sa["state"][k], sb["state"][k], err_msg=k)


# ------------------------------------------------------------------ parsing, checks
def test_parsed_from_toml_data_and_its_errors():
    (e,) = parse_entries([{"kind": "relocate", "tick": 7, "station": 2, "x": 1, "y": 0.5}])
    assert e == Relocate(tick=7, station=2, x=1.0, y=0.5)
    for bad in ({"tick": 7, "station": 2, "x": 1.0},  # y missing
                {"tick": 7, "x": 1.0, "y": 1.0},  # station missing: no "all"
                {"tick": -1, "station": 0, "x": 1.0, "y": 1.0},
                {"tick": 7, "station": True, "x": 1.0, "y": 1.0},
                {"tick": 7, "station": 0, "x": "1", "y": 1.0},
                {"tick": 7, "station": 0, "x": float("nan"), "y": 1.0},
                {"tick": 7, "station": 0, "x": 1.0, "y": 1.0, "mode": "red_shining"}):
        with pytest.raises(ValidationError):
            parse_entries([{"kind": "relocate", **bad}])
    with pytest.raises(ScheduleError, match=r"schedule\[1\]\.station: station 4 does not exist"):
        expand([Change(tick=0, mode="red_shining"), Relocate(tick=3, station=4, x=1, y=1)], 4,
               np.random.default_rng(0))


def test_expansion_keeps_the_gradual_orders_and_the_modes():
    g = {"kind": "gradual", "start": 10, "end": 50, "mode": "blue_blinking"}
    plain = expand([g], 10, np.random.default_rng(3))
    moved = expand([Relocate(tick=20, station=1, x=1.0, y=1.0), g], 10, np.random.default_rng(3))
    keep = moved.mode != RELOCATE
    assert np.array_equal(moved.station[keep], plain.station)
    assert np.array_equal(moved.tick[keep], plain.tick)
    assert np.isnan(moved.x[keep]).all()
    for t in (0, 19, 20, 60):
        assert np.array_equal(moved.mode_at(t), plain.mode_at(t))
    pos = moved.positions_at(19, np.zeros((10, 2)))
    assert not pos.any()
    assert moved.positions_at(20, np.zeros((10, 2)))[1].tolist() == [1.0, 1.0]


def test_infeasible_places_are_refused_naming_the_entry():
    cfg = ArenaConfig()  # boxes at (0.4, 0.4), (1.3, 0.5), (0.8, 1.3), 0.3 m squares
    check_relocations(_moves(100), cfg)
    cases = [
        (Relocate(tick=5, station=0, x=0.55, y=0.55), r"schedule\[0\]: station 0 .* box 0"),
        (Relocate(tick=5, station=3, x=0.1, y=1.0), r"schedule\[0\]: .* clear of the walls"),
        (Relocate(tick=5, station=0, x=2.5, y=1.0), r"clear of the walls"),
    ]
    for entry, match in cases:
        with pytest.raises(ScheduleError, match=match):
            check_relocations([entry], cfg)
    # two stations too close after the moves of one tick
    close = [Relocate(tick=5, station=0, x=1.0, y=0.9), Relocate(tick=5, station=1, x=1.0, y=1.0)]
    with pytest.raises(ScheduleError, match=r"schedule\[\d\]: .* from station \d"):
        check_relocations(close, cfg)
    # ... but apart when one moves away later, and the later entry of a tick wins
    check_relocations([*close, Relocate(tick=6, station=1, x=1.7, y=1.7)][::2], cfg)
    check_relocations([*close, Relocate(tick=5, station=1, x=1.7, y=1.7)], cfg)
    # two stations may swap places at one tick
    swap = _moves(5, LAYOUT[:2][::-1])
    check_relocations(swap, cfg, np.array(LAYOUT))
    # against an arena's own stations: the others' random places count
    with pytest.raises(ScheduleError, match=r"schedule\[0\]: station 0 .* from station 1"):
        check_relocations([Relocate(tick=5, station=0, x=1.0, y=0.3)], cfg, np.array(LAYOUT))


def test_an_arena_refuses_a_place_taken_by_one_of_its_own_stations():
    cfg = ArenaConfig()
    b = ArenaBatch(cfg, [4])
    x, y = b.array("stations")[0, 1]
    with pytest.raises(ScheduleError, match=r"arena 0: schedule\[0\]: station 0 cannot move"):
        ArenaBatch(cfg, [4], [Relocate(tick=9, station=0, x=float(x), y=float(y))])


def test_experiment_files_refuse_infeasible_relocations():
    data = tomllib.loads(files("swarmevo.experiment.builtin").joinpath("changes.toml")
                         .read_text("utf-8"))
    parse_experiment(data, "changes.toml")
    data["treatments"][3]["schedule"][4].update(x=0.55, y=0.55)
    with pytest.raises(ConfigError, match=r"^changes.toml: treatments\[3\]\.schedule\[4\]: "
                                          r"station 3 cannot move to \(0.55, 0.55\) at tick "
                                          r"1500000: .* box 0"):
        parse_experiment(data, "changes.toml")
    data["treatments"][3]["schedule"][4].update(x="a")
    with pytest.raises(ConfigError, match=r"treatments\[3\]\.schedule\[4\]\.x: "):
        parse_experiment(data, "changes.toml")


def test_scaling_scales_the_tick_and_the_report_counts_it_as_a_change():
    full = load_experiment("changes").treatments[3]
    small = load_experiment("changes", scale=0.01).treatments[3]
    moves = [e for e in small.schedule if isinstance(e, Relocate)]
    assert len(moves) == 10 and {e.tick for e in moves} == {15_000}
    assert [(e.x, e.y) for e in moves] == [(e.x, e.y) for e in full.schedule[1:]]
    points = _change_points([e.model_dump() for e in full.schedule])
    assert points == (ChangePoint(1_500_000, 1_500_000, "relocate"),)


# ---------------------------------------------------------------- the kernel
def _ref_inputs(b):
    """The 12 inputs of robot 0 of arena 0 from the slow references (tests/arena/reference.py)."""
    c = b.config
    sc = b.scene(0)
    boxes, box_col = box_arrays(c)
    discs = [(s["x"], s["y"], s["radius"]) for s in sc["stations"]]
    discs += [(r["x"], r["y"], r["radius"]) for r in sc["robots"]]
    scene = {"width": c.width, "height": c.height, "stripe_len": c.stripe_length,
             "wall_col": np.array(c.stripe_colors), "boxes": boxes, "box_col": box_col,
             "discs": np.array(discs),
             "disc_col": np.array([s["color"] for s in sc["stations"]]
                                  + [r["color"] for r in sc["robots"]])}
    r0 = sc["robots"][0]
    i = len(sc["stations"])
    return (ref_vision(scene, r0["x"], r0["y"], r0["heading"], i),
            ref_proximity(scene, r0["x"], r0["y"], r0["heading"], r0["radius"], i))


def test_sensors_see_the_station_at_its_new_place_from_the_exact_tick():
    cfg = ArenaConfig(**ONE)
    b = _placed(cfg, [Relocate(tick=5, station=0, x=1.15, y=1.0)], np.array([[1.0, 1.0, 0.0]]),
                np.array([[0.5, 1.7]]))
    _run(b, 4)
    assert b.array("stations")[0].tolist() == [[0.5, 1.7]]
    before = b.observations()[0, 0]
    assert before[3] == 0.0 and not before[9:].any()  # nothing red ahead, nothing in range
    _run(b, 1)
    assert b.tick == 5 and b.array("stations")[0].tolist() == [[1.15, 1.0]]
    assert b.scene(0)["stations"][0]["x"] == 1.15
    after = b.observations()[0, 0]
    vis, prox = _ref_inputs(b)
    np.testing.assert_allclose(after[:9], vis, atol=0.02)
    np.testing.assert_allclose(after[9:], prox, atol=1e-9)
    assert after[3] > 0.5 and after[10] == pytest.approx(0.3)  # red ahead, 0.07 m away


def test_a_charging_robot_stops_scoring_and_the_station_keeps_its_appearance():
    cfg = ArenaConfig(**ONE)
    sched = [Change(tick=0, mode="blue_blinking"), Relocate(tick=100, station=0, x=0.5, y=0.5)]
    b = _placed(cfg, sched, np.array([[1.1, 1.0, 0.0]]), np.array([[1.0, 1.0]]))
    mode, phase = b.array("mode"), b.array("phase")
    _run(b, 100)
    assert b.scores.tolist() == [[4]] and b.array("occupant").tolist() == [[0]]
    _run(b, 1000)
    assert b.scores.tolist() == [[4]] and b.array("occupant").tolist() == [[-1]]
    assert np.array_equal(b.array("mode"), mode) and np.array_equal(b.array("phase"), phase)
    assert b.array("supply").tolist() == [[20]]  # recharged while nobody was in range
    # a short move that leaves it in range keeps it charging
    near = [Relocate(tick=100, station=0, x=1.0, y=0.99)]
    b = _placed(cfg, near, np.array([[1.1, 1.0, 0.0]]), np.array([[1.0, 1.0]]))
    _run(b, 200)
    assert b.scores.tolist() == [[8]]


def test_a_robot_the_station_lands_on_is_pushed_out_by_the_next_motion():
    cfg = ArenaConfig(**ONE)
    b = _placed(cfg, [Relocate(tick=3, station=0, x=1.02, y=1.0)], np.array([[1.0, 1.0, 0.0]]),
                np.array([[0.5, 0.5]]))
    _run(b, 3)
    assert np.isfinite(b.observations()).all()
    _run(b, 1)
    d = np.hypot(*(b.array("pose")[0, 0, :2] - (1.02, 1.0)))
    assert d >= cfg.station_radius + cfg.robot_radius - 1e-6


def _evolving(schedule, seed=7):
    cfg = ArenaConfig()
    b = ArenaBatch(cfg, [seed], schedule)
    rng = np.random.default_rng(seed)
    b.set_genomes([[Genome.random(rng, "H") for _ in range(cfg.n_robots)]])
    return b


def test_relocation_at_its_tick_is_a_manual_move_at_that_tick_and_no_other():
    T, N = 700, 1500
    reloc = _evolving(_moves(T))
    reloc.run(T + N)

    def manual(at):
        """No schedule; the stations moved by hand in a snapshot at tick ``at``
        (which holds the networks too)."""
        b = _evolving([])
        b.run(at)
        d = b.state_dict()
        d["state"]["stations"][0] = LAYOUT
        return ArenaBatch.from_state_dict(d)

    for at, same in ((T, True), (T - 1, False), (T + 1, False)):
        b = manual(at)
        b.run(T + N - at)
        equal = all(np.array_equal(b.array(k), reloc.array(k))
                    for k in ("pose", "score", "supply", "stations"))
        assert equal == same, at


def test_a_relocation_to_where_the_station_is_changes_nothing():
    plain = _evolving([])
    stations = plain.array("stations")[0]
    same = _evolving(_moves(300, [tuple(p) for p in stations.tolist()]))
    plain.run(1200)
    same.run(1200)
    _same_state(plain, same, skip=("ev_ptr",))  # the only difference: events read


def test_a_checkpoint_mid_run_continues_bit_identically():
    whole = _evolving(_moves(500))
    whole.run(1500)
    for cut in (250, 500, 900):  # before, at and after the move
        part = _evolving(_moves(500))
        part.run(cut)
        snap = json.loads(json.dumps(part.state_dict(), default=lambda a: a.tolist()))
        again = ArenaBatch.from_state_dict(snap)
        again.run(1500 - cut)
        _same_state(whole, again)


def test_older_snapshots_without_relocation_events_still_load():
    b = _evolving([Change(tick=10, mode="blue_blinking")])
    b.run(5)
    d = b.state_dict()
    for k in ("ev_x", "ev_y"):
        del d["events"][k]
    again = ArenaBatch.from_state_dict(d)
    b.run(100)
    again.run(100)
    _same_state(b, again)


def test_planning_refuses_a_relocation_onto_a_replicates_own_station():
    data = tomllib.loads(files("swarmevo.experiment.builtin").joinpath("changes.toml")
                         .read_text("utf-8"))
    data["treatments"] = data["treatments"][3:]
    exp = parse_experiment(data, "changes.toml")
    assert len(plan_runs(exp)) == 20  # the fixed layout fits every replicate
    run = RunSpec("main", "relocation", 2)
    b = ArenaBatch(exp.arena_config, [run.seed(exp.seed, ARENA)])
    x, y = b.array("stations")[0, 1]
    assert np.array_equal(station_layout(exp.arena_config, run.seed(exp.seed, ARENA)),
                          b.array("stations")[0])
    data["treatments"][0]["schedule"] = [
        {"kind": "relocate", "tick": 10, "station": 0, "x": float(x), "y": float(y)}]
    exp = parse_experiment(data, "changes.toml")  # the file alone cannot tell
    with pytest.raises(ConfigError, match=r"treatments\[0\] \(relocation\), replicate \d+: "
                                          r"schedule\[0\]: station 0 cannot move"):
        plan_runs(exp)
