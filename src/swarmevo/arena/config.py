"""Arena settings (docs/spec.md §4).

Everything here is plain, frozen, validated data so that an experiment file
(TOML) can embed it. Every default is a docs/spec.md §4 default. Schedule
entries are in :mod:`swarmevo.arena.schedule`. Geometry that the
simulation derives from these settings lives in :mod:`swarmevo.arena.layout`.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Color = tuple[float, float, float]



class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _check_color(value: Color) -> Color:
    if any(not (0.0 <= c <= 1.0) for c in value):
        raise ValueError(f"colour channels must lie in [0, 1], got {value}")
    return value


class Box(_Frozen):
    """An axis-aligned rectangular obstacle (SPEC 4 "obstacles")."""

    x: float = Field(description="lower-left corner x (m)", allow_inf_nan=False)
    y: float = Field(description="lower-left corner y (m)", allow_inf_nan=False)
    width: float = 0.3
    height: float = 0.3
    color: Color = (0.0, 0.35, 0.0)

    @field_validator("width", "height")
    @classmethod
    def _positive(cls, v: float) -> float:
        if not v > 0.0:
            raise ValueError(f"box width and height must be positive, got {v}")
        return v

    @field_validator("color")
    @classmethod
    def _color(cls, v: Color) -> Color:
        return _check_color(v)


def _paper_boxes() -> tuple[Box, ...]:
    # SPEC 4: three 0.3 m squares in three shades of green.
    return (
        Box(x=0.4, y=0.4, color=(0.0, 0.35, 0.0)),
        Box(x=1.3, y=0.5, color=(0.0, 0.55, 0.0)),
        Box(x=0.8, y=1.3, color=(0.0, 0.75, 0.0)),
    )


class ArenaConfig(_Frozen):
    """Every setting of the foraging arena; defaults are SPEC 4's.

    Validation rejects negative or zero sizes, boxes that leave the arena and
    station counts that cannot be placed (tried with a bounded number of
    attempts, see :func:`swarmevo.arena.layout.place_stations`).
    """

    # arena and walls (SPEC 4 table)
    width: float = 2.0
    height: float = 2.0
    stripe_length: float = 0.25
    stripe_colors: tuple[Color, Color] = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    boxes: tuple[Box, ...] = Field(default_factory=_paper_boxes)

    # robots and drive
    n_robots: int = 4
    robot_radius: float = 0.03
    robot_color: Color = (0.0, 0.0, 1.0)
    max_wheel_speed: float = 0.1
    axle_length: float = 0.05
    ticks_per_second: int = 50

    # power stations (SPEC 4 "Power stations")
    n_stations: int = 10
    station_radius: float = 0.05
    station_min_spacing: float = 0.2
    station_clearance: float = 0.1
    robot_start_clearance: float = 0.02
    max_supply: int = 20
    charge_ticks: int = 25
    recharge_ticks: int = 125
    charge_range_extra: float = 0.03
    blink_period: int = 10
    blink_black_ticks: int = 5
    red: Color = (1.0, 0.0, 0.0)
    blue: Color = (0.0, 0.0, 1.0)
    black: Color = (0.0, 0.0, 0.0)

    # noise (docs/spec.md §4.3): actuator noise sd as a fraction of the
    # max wheel speed per wheel per tick (0 = noise-free, the v1 setting);
    # sensor noise sd per input, clipped to [0, 1]
    actuator_noise: float = 0.05
    sensor_noise: float = 0.0

    # start and occupancy (docs/spec.md §4.1, §4.4)
    start_outside_charge_range: bool = True
    single_station: bool = True
    recharge_rule: Literal["nobody_in_range", "nobody_charging"] = "nobody_in_range"

    # sensors (SPEC 4 "Sensors")
    vision_fov_deg: float = 72.0
    # The pixel count cannot change the sensor values: vision is computed
    # exactly, and the mean of three equal groups of equal-width pixel means
    # is the mean over each group's angle. It is kept (validated as a
    # multiple of 3) so that configs and scene descriptions state the
    # paper's sensor, and for pixel-level drawing (vision.vision_bins).
    vision_pixels: int = 9
    proximity_angles_deg: tuple[float, float, float] = (24.0, 0.0, -24.0)
    proximity_range: float = 0.1

    # migration encounters (SPEC 3)
    migration_range: float = 0.25
    migration_grace: int = 2500

    # physics: overlap_tolerance is the promise the collision tests check
    # (SPEC 4: at most 1 mm after a tick); the resolution itself is far
    # stricter (physics.SLACK, 1e-7 m), so any positive value is kept.
    overlap_tolerance: float = 0.001
    placement_attempts: int = 200

    @field_validator(
        "width", "height", "stripe_length", "robot_radius", "max_wheel_speed", "axle_length",
        "station_radius", "proximity_range", "overlap_tolerance",
    )
    @classmethod
    def _positive(cls, v: float, info) -> float:
        if not (v > 0.0 and math.isfinite(v)):
            raise ValueError(f"{info.field_name} must be a positive number, got {v}")
        return v

    @field_validator(
        "station_min_spacing", "station_clearance", "robot_start_clearance",
        "charge_range_extra", "migration_range", "actuator_noise", "sensor_noise",
    )
    @classmethod
    def _non_negative(cls, v: float, info) -> float:
        if not (v >= 0.0 and math.isfinite(v)):
            raise ValueError(f"{info.field_name} must not be negative, got {v}")
        return v

    @field_validator(
        "n_robots", "ticks_per_second", "max_supply", "charge_ticks", "recharge_ticks",
        "blink_period", "vision_pixels", "placement_attempts",
    )
    @classmethod
    def _positive_int(cls, v: int, info) -> int:
        if v < 1:
            raise ValueError(f"{info.field_name} must be at least 1, got {v}")
        return v

    @field_validator("n_stations", "migration_grace", "blink_black_ticks")
    @classmethod
    def _non_negative_int(cls, v: int, info) -> int:
        if v < 0:
            raise ValueError(f"{info.field_name} must not be negative, got {v}")
        return v

    @field_validator("robot_color", "red", "blue", "black")
    @classmethod
    def _colors(cls, v: Color) -> Color:
        return _check_color(v)

    @field_validator("stripe_colors")
    @classmethod
    def _stripes(cls, v: tuple[Color, Color]) -> tuple[Color, Color]:
        return (_check_color(v[0]), _check_color(v[1]))

    @field_validator("vision_fov_deg")
    @classmethod
    def _fov(cls, v: float) -> float:
        if not 0.0 < v < 180.0:
            raise ValueError(f"vision_fov_deg must lie in (0, 180), got {v}")
        return v

    @field_validator("vision_pixels")
    @classmethod
    def _pixels(cls, v: int) -> int:
        if v % 3:
            raise ValueError(f"vision_pixels must be a multiple of 3 (left/middle/right), got {v}")
        return v

    @model_validator(mode="after")
    def _geometry(self) -> ArenaConfig:
        if self.blink_black_ticks > self.blink_period:
            raise ValueError(
                f"blink_black_ticks ({self.blink_black_ticks}) exceeds blink_period "
                f"({self.blink_period})"
            )
        if 2 * self.robot_radius >= min(self.width, self.height):
            raise ValueError(
                f"robots of radius {self.robot_radius} m do not fit in a "
                f"{self.width} x {self.height} m arena"
            )
        for k, b in enumerate(self.boxes):
            if b.x < 0 or b.y < 0 or b.x + b.width > self.width or b.y + b.height > self.height:
                raise ValueError(
                    f"box {k} spans x {b.x}..{b.x + b.width}, y {b.y}..{b.y + b.height}, "
                    f"outside the {self.width} x {self.height} m arena"
                )
        # Imported here: layout needs this class, and placing once with a fixed
        # seed is the only reliable test of whether the stations fit.
        from swarmevo.arena.layout import check_feasible

        check_feasible(self)
        return self

    # derived values used by the kernel
    @property
    def dt(self) -> float:
        return 1.0 / self.ticks_per_second

    @property
    def charge_range(self) -> float:
        """Centre distance at which a robot charges (SPEC 4)."""
        return self.station_radius + self.robot_radius + self.charge_range_extra

    @property
    def vision_fov(self) -> float:
        return math.radians(self.vision_fov_deg)

    @property
    def proximity_angles(self) -> tuple[float, float, float]:
        return tuple(math.radians(a) for a in self.proximity_angles_deg)  # type: ignore[return-value]
