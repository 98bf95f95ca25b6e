"""ArenaConfig defaults and validation (docs/spec.md §4 table)."""

from __future__ import annotations

import math

import pytest
from pydantic import TypeAdapter, ValidationError

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import LayoutError, check_feasible
from swarmevo.arena.schedule import Change, Gradual, ScheduleEntry
from swarmevo.errors import UsageError


def test_spec_defaults():
    c = ArenaConfig()
    assert (c.width, c.height, c.stripe_length) == (2.0, 2.0, 0.25)
    assert c.stripe_colors == ((0, 0, 0), (0, 1, 0))
    assert [(b.x, b.y, b.width, b.height, b.color) for b in c.boxes] == [
        (0.4, 0.4, 0.3, 0.3, (0, 0.35, 0)), (1.3, 0.5, 0.3, 0.3, (0, 0.55, 0)),
        (0.8, 1.3, 0.3, 0.3, (0, 0.75, 0))]
    assert (c.n_robots, c.robot_radius, c.robot_color) == (4, 0.03, (0, 0, 1))
    assert (c.max_wheel_speed, c.axle_length, c.ticks_per_second, c.dt) == (0.1, 0.05, 50, 0.02)
    assert (c.n_stations, c.station_radius, c.station_min_spacing, c.station_clearance) == (
        10, 0.05, 0.2, 0.1)
    assert c.robot_start_clearance == 0.02
    assert (c.max_supply, c.charge_ticks, c.recharge_ticks) == (20, 25, 125)
    assert c.charge_range == pytest.approx(0.11)
    assert (c.blink_period, c.blink_black_ticks) == (10, 5)
    assert c.vision_fov == pytest.approx(math.radians(72)) and c.vision_pixels == 9
    assert c.proximity_angles_deg == (24, 0, -24) and c.proximity_range == 0.1
    assert (c.migration_range, c.migration_grace, c.overlap_tolerance) == (0.25, 2500, 0.001)


def test_frozen_extra_forbid_and_round_trip():
    c = ArenaConfig()
    with pytest.raises(ValidationError):
        c.width = 3.0  # type: ignore[misc]
    with pytest.raises(ValidationError, match="extra"):
        ArenaConfig(widht=3.0)
    assert ArenaConfig.model_validate(c.model_dump()) == c
    assert ArenaConfig.model_validate_json(c.model_dump_json()) == c


@pytest.mark.parametrize("settings,message", [
    ({"width": -1.0}, "width must be a positive"),
    ({"robot_radius": 0.0}, "robot_radius must be a positive"),
    ({"station_clearance": -0.1}, "station_clearance must not be negative"),
    ({"n_robots": 0}, "n_robots must be at least 1"),
    ({"boxes": [{"x": 1.9, "y": 0.0}]}, "box 0 .* outside"),
    ({"boxes": [{"x": 0.1, "y": 0.1, "width": -0.3}]}, "must be positive"),
    ({"boxes": [{"x": float("nan"), "y": 0.5}]}, r"boxes\.0\.x\n.*finite number"),
    ({"n_stations": 80}, "could not place 80 stations"),
    ({"n_robots": 200, "robot_radius": 0.1}, "could not place 200 robots"),
    ({"blink_black_ticks": 11}, "exceeds blink_period"),
    ({"vision_pixels": 8}, "multiple of 3"),
    ({"red": (2.0, 0, 0)}, r"colour channels must lie in \[0, 1\]"),
])
def test_impossible_setups_name_the_problem(settings, message):
    with pytest.raises(ValueError, match=message):
        check_feasible(ArenaConfig(**settings))  # placement: where an arena is built


@pytest.mark.parametrize("settings,message", [
    ({"n_robots": True}, "n_robots"), ({"n_robots": 4.0}, "n_robots"),
    ({"width": "2"}, "width"), ({"single_station": 1}, "single_station"),
    ({"max_wheel_speed": 1e308}, "max_wheel_speed must be at most"),
    ({"width": 1e9}, "width must be at most"), ({"width": math.inf}, "width"),
    ({"stripe_length": 1e-9}, "wall stripes"), ({"placement_attempts": 10**9}, "at most"),
    ({"n_stations": 20000}, "n_stations must be at most"),
    ({"n_robots": 5000}, "n_robots must be at most"),
    ({"boxes": [{"x": 0.0, "y": 0.0, "width": 0.01, "height": 0.01}] * 4097},
     "at most 4096 boxes"),
    ({"robot_radius": 0.001, "max_wheel_speed": 10.0}, "sub-steps"),
])
def test_wrong_types_and_unbounded_values_are_refused(settings, message):
    with pytest.raises(ValidationError, match=message):
        ArenaConfig(**settings)


def test_config_is_data_placing_happens_where_an_arena_is_built():
    cfg = ArenaConfig(n_stations=80)  # cannot be placed, but is valid data
    with pytest.raises(LayoutError, match="could not place 80 stations"):
        ArenaBatch(cfg, [0])
    assert isinstance(LayoutError("x"), UsageError)


def test_schedule_entries_from_plain_data():
    ta = TypeAdapter(list[ScheduleEntry])
    entries = ta.validate_python([
        {"kind": "change", "tick": 0, "mode": "red_blinking"},
        {"kind": "gradual", "start": 100, "end": 900, "mode": "blue_blinking"},
        {"kind": "change", "tick": 5, "mode": "red_shining", "station": 2},
    ])
    assert isinstance(entries[0], Change) and entries[0].station is None
    assert isinstance(entries[1], Gradual)
    assert ta.validate_python(ta.dump_python(entries)) == entries
    for bad in ({"kind": "change", "tick": -1, "mode": "red_shining"},
                {"kind": "change", "tick": 0, "mode": "green"},
                {"kind": "change", "tick": 0, "mode": "red_shining", "colour": 1},
                {"kind": "gradual", "tick": 0, "mode": "red_shining"},
                {"kind": "change", "tick": 1.0, "mode": "red_shining"}):
        with pytest.raises(ValidationError):
            ta.validate_python([bad])
