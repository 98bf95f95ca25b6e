"""Arena settings (docs/spec.md §4).

Everything here is plain, frozen, validated data so that an experiment file
(TOML) can embed it. Every default is a docs/spec.md §4 default. Schedule
entries are in :mod:`swarmevo.arena.schedule`. Geometry that the
simulation derives from these settings lives in :mod:`swarmevo.arena.layout`.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, field_validator, model_validator

Color = tuple[float, float, float]
# Strict scalars: `n_robots = true`, `n_robots = 4.0` or `width = "2"` are
# mistakes, not values (strict floats still take integers).
SInt = Annotated[int, Strict()]
SFloat = Annotated[float, Strict()]
SBool = Annotated[bool, Strict()]

#: Upper bounds of the numeric settings (docs/spec.md §4.9): far beyond any
#: sensible arena, low enough that no setting can make swarmevo hang, run out
#: of memory or overflow.
UPPER_BOUNDS: dict[str, float] = {
    "width": 100.0, "height": 100.0, "stripe_length": 100.0, "n_robots": 4096,
    "robot_radius": 1.0, "max_wheel_speed": 10.0, "axle_length": 1.0,
    "ticks_per_second": 1000, "n_stations": 16384, "station_radius": 1.0,
    "station_min_spacing": 10.0, "station_clearance": 10.0, "robot_start_clearance": 1.0,
    "max_supply": 1_000_000, "charge_ticks": 10_000_000, "recharge_ticks": 10_000_000,
    "charge_range_extra": 10.0, "blink_period": 1_000_000, "blink_black_ticks": 1_000_000,
    "actuator_noise": 10.0, "sensor_noise": 10.0, "vision_pixels": 300,
    "proximity_range": 10.0, "migration_range": 1000.0, "migration_grace": 10**9,
    "overlap_tolerance": 1.0, "placement_attempts": 100_000,
}
#: Lower bounds of lengths that must be positive (a 1e-300 m robot is no robot).
LOWER_BOUNDS: dict[str, float] = {
    "width": 0.01, "height": 0.01, "robot_radius": 1e-3, "axle_length": 1e-3,
    "station_radius": 1e-3, "proximity_range": 1e-4, "overlap_tolerance": 1e-9,
    "max_wheel_speed": 1e-6,
}
#: At most this many wall stripes, obstacles and sub-steps per tick.
MAX_STRIPES = 10_000
MAX_BOXES = 4096
MAX_SUBSTEPS = 100



def _shown(v: float) -> str:
    """A number for a message; an integer of hundreds of digits is no float."""
    if isinstance(v, int) and abs(v) >= 10**15:
        return f"an integer of {len(str(abs(v)))} digits"
    return f"{v:g}"


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _check_color(value: Color) -> Color:
    if any(not (0.0 <= c <= 1.0) for c in value):
        raise ValueError(f"colour channels must lie in [0, 1], got {value}")
    return value


class Box(_Frozen):
    """An axis-aligned rectangular obstacle (docs/spec.md §4.1)."""

    x: SFloat = Field(description="lower-left corner x (m)", allow_inf_nan=False)
    y: SFloat = Field(description="lower-left corner y (m)", allow_inf_nan=False)
    width: SFloat = 0.3
    height: SFloat = 0.3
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
    # docs/spec.md §4: three 0.3 m squares in three shades of green.
    return (
        Box(x=0.4, y=0.4, color=(0.0, 0.35, 0.0)),
        Box(x=1.3, y=0.5, color=(0.0, 0.55, 0.0)),
        Box(x=0.8, y=1.3, color=(0.0, 0.75, 0.0)),
    )


#: What ``scale_to_robots`` sets (docs/spec.md §4.9).
SCALED_FIELDS = ("width", "height", "n_robots", "n_stations", "boxes")
#: The paper's arena per 4 robots: 2 m x 2 m, 10 stations, 3 boxes (docs/spec.md §4).
_PAPER_ROBOTS, _PAPER_SIDE, _PAPER_STATIONS = 4, 2.0, 10


def scaled_arena(n_robots: int) -> dict:
    """The settings ``scale_to_robots = n_robots`` stands for (docs/spec.md §4.9): the
    paper's arena at its density of robots, stations and boxes. The side grows by
    ``s = sqrt(n_robots / 4)``; the stations are ``round(2.5 n_robots)``; the
    paper's three boxes repeat in each tile of an ``m x m`` tiling, ``m = max(1,
    round(s))``, at their places in a 2 m tile scaled to the tile's side."""
    s = math.sqrt(n_robots / _PAPER_ROBOTS)
    side = _PAPER_SIDE * s
    m = max(1, round(s))
    tile = side / m
    boxes = []
    for ty in range(m):
        for tx in range(m):
            for b in _paper_boxes():
                # the centre keeps its place in the tile; the size stays the paper's
                cx = (b.x + 0.5 * b.width) / _PAPER_SIDE * tile + tx * tile
                cy = (b.y + 0.5 * b.height) / _PAPER_SIDE * tile + ty * tile
                boxes.append(Box(x=cx - 0.5 * b.width, y=cy - 0.5 * b.height, width=b.width,
                                 height=b.height, color=b.color))
    return {"width": side, "height": side, "n_robots": n_robots,
            "n_stations": round(_PAPER_STATIONS * n_robots / _PAPER_ROBOTS),
            "boxes": tuple(boxes)}


class ArenaConfig(_Frozen):
    """Every setting of the foraging arena; defaults are docs/spec.md §4's.

    Validation rejects wrong types, negative or zero sizes, values beyond
    :data:`UPPER_BOUNDS` and boxes that leave the arena. Whether the stations
    and robots can be placed is :func:`swarmevo.arena.layout.check_feasible`,
    run by :class:`~swarmevo.arena.batch.ArenaBatch` (placing them) and when an
    experiment is parsed.
    """

    # arena and walls (docs/spec.md §4 table)
    width: SFloat = 2.0
    height: SFloat = 2.0
    stripe_length: SFloat = 0.25
    stripe_colors: tuple[Color, Color] = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    boxes: tuple[Box, ...] = Field(default_factory=_paper_boxes)

    # robots and drive
    n_robots: SInt = 4
    robot_radius: SFloat = 0.03
    robot_color: Color = (0.0, 0.0, 1.0)
    max_wheel_speed: SFloat = 0.1
    axle_length: SFloat = 0.05
    ticks_per_second: SInt = 50

    # power stations (docs/spec.md §4.4)
    n_stations: SInt = 10
    station_radius: SFloat = 0.05
    station_min_spacing: SFloat = 0.2
    station_clearance: SFloat = 0.1
    robot_start_clearance: SFloat = 0.02
    max_supply: SInt = 20
    charge_ticks: SInt = 25
    recharge_ticks: SInt = 125
    charge_range_extra: SFloat = 0.03
    blink_period: SInt = 10
    blink_black_ticks: SInt = 5
    red: Color = (1.0, 0.0, 0.0)
    blue: Color = (0.0, 0.0, 1.0)
    black: Color = (0.0, 0.0, 0.0)

    # noise (docs/spec.md §4.3): actuator noise sd as a fraction of the
    # max wheel speed per wheel per tick (0 = noise-free, the v1 setting);
    # sensor noise sd per input, clipped to [0, 1]
    actuator_noise: SFloat = 0.05
    sensor_noise: SFloat = 0.0

    # start and occupancy (docs/spec.md §4.1, §4.4)
    start_outside_charge_range: SBool = True
    single_station: SBool = True
    recharge_rule: Literal["nobody_in_range", "nobody_charging"] = "nobody_in_range"

    # sensors (docs/spec.md §4.6)
    vision_fov_deg: SFloat = 72.0
    # The pixel count cannot change the sensor values: vision is computed
    # exactly, and the mean of three equal groups of equal-width pixel means
    # is the mean over each group's angle. It is kept (validated as a
    # multiple of 3) so that configs and scene descriptions state the
    # paper's sensor, and for pixel-level drawing (vision.vision_bins).
    vision_pixels: SInt = 9
    proximity_angles_deg: tuple[float, float, float] = (24.0, 0.0, -24.0)
    proximity_range: SFloat = 0.1

    # migration encounters (docs/spec.md §3)
    migration_range: SFloat = 0.25
    migration_grace: SInt = 2500

    # robot-robot contacts (docs/spec.md §4.2): "block" = robots never push each
    # other (kinematic; a squeezed robot keeps its position); "push" = a robot
    # driving into another pushes it by half the overlap along the line of
    # centres when the pushed one has room (equal masses, no friction or spin)
    robot_contacts: Literal["block", "push"] = "block"

    # physics: overlap_tolerance is the promise the collision tests check
    # (docs/spec.md §4: at most 1 mm after a tick); the resolution itself is far
    # stricter (physics.SLACK, 1e-7 m), so any positive value is kept.
    overlap_tolerance: SFloat = 0.001
    placement_attempts: SInt = 200

    # an input only: the paper's arena scaled to this many robots at constant
    # density (docs/spec.md §4.9; :func:`scaled_arena`); validation replaces it by
    # the settings it stands for, so the field itself always reads None
    scale_to_robots: SInt | None = None

    @model_validator(mode="before")
    @classmethod
    def _scale(cls, data):
        if not isinstance(data, dict) or data.get("scale_to_robots") is None:
            return data
        n = data["scale_to_robots"]
        if isinstance(n, bool) or not isinstance(n, int):
            raise ValueError(f"scale_to_robots must be an integer, got {n!r}")
        hi = int(UPPER_BOUNDS["n_robots"])
        if not 1 <= n <= hi:
            raise ValueError(f"scale_to_robots must lie in 1..{hi}, got {_shown(n)}")
        given = [k for k in SCALED_FIELDS if k in data]
        if given:
            raise ValueError(f"scale_to_robots sets {', '.join(SCALED_FIELDS)}; do not give "
                             f"{', '.join(given)} as well")
        out = {k: v for k, v in data.items() if k != "scale_to_robots"}
        out.update(scaled_arena(n))
        return out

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
    def _bounds(self) -> ArenaConfig:
        for name, hi in UPPER_BOUNDS.items():
            v = getattr(self, name)
            if v > hi:
                raise ValueError(f"{name} must be at most {hi:g}, got {_shown(v)}")
        for name, lo in LOWER_BOUNDS.items():
            v = getattr(self, name)
            if v < lo:
                raise ValueError(f"{name} must be at least {lo:g}, got {_shown(v)}")
        stripes = 2 * (self.width + self.height) / self.stripe_length
        if stripes > MAX_STRIPES:
            raise ValueError(f"stripe_length {self.stripe_length:g} m gives {stripes:.0f} wall "
                             f"stripes; at most {MAX_STRIPES} (use longer stripes)")
        if len(self.boxes) > MAX_BOXES:
            raise ValueError(f"at most {MAX_BOXES} boxes, got {len(self.boxes)}")
        sub = math.ceil(self.max_wheel_speed / self.ticks_per_second / (0.25 * self.robot_radius))
        if sub > MAX_SUBSTEPS:
            raise ValueError(f"max_wheel_speed {self.max_wheel_speed:g} m/s moves a robot of "
                             f"radius {self.robot_radius:g} m too far per tick ({sub} collision "
                             f"sub-steps, at most {MAX_SUBSTEPS})")
        return self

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
        # Whether the stations and robots fit is checked where an arena is
        # built or an experiment parsed (layout.check_feasible): a config
        # stays plain data, and restoring a snapshot places nothing.
        return self

    # derived values used by the kernel
    @property
    def dt(self) -> float:
        return 1.0 / self.ticks_per_second

    @property
    def charge_range(self) -> float:
        """Centre distance at which a robot charges (docs/spec.md §4)."""
        return self.station_radius + self.robot_radius + self.charge_range_extra

    @property
    def vision_fov(self) -> float:
        return math.radians(self.vision_fov_deg)

    @property
    def proximity_angles(self) -> tuple[float, float, float]:
        return tuple(math.radians(a) for a in self.proximity_angles_deg)  # type: ignore[return-value]
