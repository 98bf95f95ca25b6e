"""Appearance schedules: the one schedule entry type, and its expansion into
per-station events (docs/spec.md §4.5).

A schedule is a list of :class:`Change` / :class:`Gradual` / :class:`Cycle` /
:class:`Relocate` entries, the same models in an experiment file (TOML tags
``change`` / ``gradual`` / ``cycle`` / ``relocate``), the arena,
scaling and the visualisation. The paper's schedules are those of the built-in
experiment files (:func:`swarmevo.experiment.registry.paper_schedule`).
For one arena it expands into events ``(tick, station, mode, x, y)`` sorted by
tick: a mode event has a mode code >= 0 (``x``, ``y`` NaN), a relocation has
mode :data:`RELOCATE` and the new centre; among events of the same tick the
later entry wins (the sort is stable). Before the first event every station is
``red_shining`` (mode 0); every paper schedule sets the mode at tick 0
explicitly. A relocation keeps the station's mode, blink phase, supply and
counters; where it lands is checked by :func:`check_relocations` (the rules of
the initial placement, docs/spec.md §4.1).

A gradual change's station order is a random permutation drawn from the
arena's own Generator, one permutation per gradual entry in entry order, so it
is fixed per replicate. Station k of the order changes at
``start + k * (end - start) // (n - 1)`` (integer ticks; all at ``start``
when there is one station).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
    TypeAdapter,
    model_validator,
)

from swarmevo.arena.layout import station_spot_problem
from swarmevo.errors import ScheduleError

if TYPE_CHECKING:
    from swarmevo.arena.config import ArenaConfig

#: Station modes and their integer codes in the compiled kernel (docs/spec.md §4.5).
MODES: tuple[str, ...] = ("red_shining", "red_blinking", "blue_blinking")
MODE_CODE: dict[str, int] = {name: code for code, name in enumerate(MODES)}
#: The mode code of a relocation event (it moves the station and keeps its mode).
RELOCATE = -1
Mode = Literal["red_shining", "red_blinking", "blue_blinking"]
_Tick = Annotated[int, Strict(), Field(ge=0)]


class _Entry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Change(_Entry):
    """``{kind = "change", tick, mode, station}``: at ``tick`` station ``station``
    (None: every station) switches to ``mode`` (docs/spec.md §4.5)."""

    kind: Literal["change"] = "change"
    tick: _Tick
    mode: Mode
    station: Annotated[int, Strict(), Field(ge=0)] | None = None


class Gradual(_Entry):
    """``{kind = "gradual", start, end, mode}``: the stations switch to ``mode`` one
    after another, in a random order fixed per replicate, station k of that order
    at ``start + k * (end - start) // (n - 1)`` (docs/spec.md §4.5)."""

    kind: Literal["gradual"] = "gradual"
    start: _Tick
    end: _Tick
    mode: Mode

    @model_validator(mode="after")
    def _order(self) -> Gradual:
        if self.end < self.start:
            raise ValueError(f"end ({self.end}) is before start ({self.start}): the gradual "
                             "change ends before it starts")
        return self


#: Most switches one cycle entry may expand to (docs/spec.md §4.9 keeps every
#: input bounded): one every 1,000 ticks over 1e9 ticks.
MAX_CYCLE_SWITCHES = 1_000_000


class Cycle(_Entry):
    """``{kind = "cycle", start, end, period, modes}``: every station switches to
    ``modes[0]`` at ``start``, to ``modes[1]`` at ``start + period``, and so on
    round the list, the last switch at or before ``end`` (docs/spec.md §4.5): a
    cyclic change, e.g. stations alternating between two appearances."""

    kind: Literal["cycle"] = "cycle"
    start: _Tick
    end: _Tick
    period: Annotated[int, Strict(), Field(ge=1)]
    modes: Annotated[tuple[Mode, ...], Field(min_length=1, max_length=len(MODES) * 4)]

    @model_validator(mode="after")
    def _order(self) -> Cycle:
        if self.end < self.start:
            raise ValueError(f"end ({self.end}) is before start ({self.start}): the cycle ends "
                             "before it starts")
        if self.switches > MAX_CYCLE_SWITCHES:
            raise ValueError(f"the cycle switches {self.switches:,} times; at most "
                             f"{MAX_CYCLE_SWITCHES:,} (a longer period or a shorter span)")
        return self

    @property
    def switches(self) -> int:
        """Number of switches: ``start``, ``start + period``, ... up to ``end``."""
        return (self.end - self.start) // self.period + 1

    def ticks_and_modes(self) -> list[tuple[int, str]]:
        """``(tick, mode)`` of every switch, in order."""
        n = len(self.modes)
        return [(self.start + k * self.period, self.modes[k % n]) for k in range(self.switches)]


class Relocate(_Entry):
    """``{kind = "relocate", tick, station, x, y}``: at ``tick`` station ``station``
    moves to centre ``(x, y)`` (m, arena coordinates), keeping its mode, blink
    phase and supply; a robot it leaves out of range stops charging there
    (docs/spec.md §4.5)."""

    kind: Literal["relocate"] = "relocate"
    tick: _Tick
    station: Annotated[int, Strict(), Field(ge=0)]
    x: Annotated[float, Strict(), Field(allow_inf_nan=False)]
    y: Annotated[float, Strict(), Field(allow_inf_nan=False)]


def _kind(v) -> str | None:
    # the TOML tag; plain data without one is a change (tick) or a gradual (start)
    if isinstance(v, dict):
        return v.get("kind", "gradual" if "start" in v else "change")
    return getattr(v, "kind", None)


#: One schedule entry, told apart by its ``kind`` (the TOML tag).
ScheduleEntry = Annotated[Annotated[Change, Tag("change")] | Annotated[Gradual, Tag("gradual")]
                          | Annotated[Cycle, Tag("cycle")] | Annotated[Relocate, Tag("relocate")],
                          Discriminator(_kind)]
_ENTRY = TypeAdapter(ScheduleEntry)


Entry = Change | Gradual | Cycle | Relocate


def parse_entries(entries: Iterable[Entry | dict]) -> list[Entry]:
    """Validate entries given as models or plain dicts (as in a TOML file)."""
    return [e if isinstance(e, Entry) else _ENTRY.validate_python(e) for e in entries]


def check_stations(entries: Iterable[Entry], n_stations: int) -> None:
    """Raise :class:`ScheduleError` (with the entry's index) for a station that does not exist."""
    for j, e in enumerate(entries):
        if isinstance(e, Change | Relocate) and e.station is not None and e.station >= n_stations:
            raise ScheduleError(
                f"schedule[{j}].station: station {e.station} does not exist (the arena has "
                f"{n_stations} stations, 0..{n_stations - 1})")


def check_relocations(entries: Iterable[Entry | dict], config: ArenaConfig,
                      stations: np.ndarray | None = None) -> None:
    """Raise :class:`ScheduleError` (naming the entry) for a relocation that lands
    where no station may stand (docs/spec.md §4.5).

    The rules of the initial placement (:func:`swarmevo.arena.layout.station_spot_problem`)
    hold for the stations' positions after all relocations of each tick: the
    moved station is ``station_clearance`` clear of walls and boxes and at least
    the station spacing away from every other station whose position is known
    then. ``stations``: an arena's initial centres ``(n_stations, 2)``; without it
    (an experiment file, where they are random per replicate) only the stations
    moved before are known.
    """
    entries = parse_entries(entries)
    check_stations(entries, config.n_stations)
    moves = sorted(((e.tick, j, e) for j, e in enumerate(entries) if isinstance(e, Relocate)),
                   key=lambda m: m[:2])
    pos: dict[int, tuple[float, float]] = {} if stations is None else {
        s: (float(p[0]), float(p[1])) for s, p in enumerate(stations)}
    k = 0
    while k < len(moves):
        tick, last = moves[k][0], {}
        while k < len(moves) and moves[k][0] == tick:
            _, j, e = moves[k]
            pos[e.station] = (e.x, e.y)
            last[e.station] = j  # the later entry of the tick wins
            k += 1
        for s, j in last.items():
            x, y = pos[s]
            problem = station_spot_problem(config, x, y, {o: p for o, p in pos.items() if o != s})
            if problem:
                raise ScheduleError(f"schedule[{j}]: station {s} cannot move to ({x:g}, {y:g}) "
                                    f"at tick {tick}: {problem}")


@dataclass(frozen=True)
class ExpandedSchedule:
    """Per-station events of one arena, sorted by tick (kernel input)."""

    n_stations: int
    tick: np.ndarray      # int64[n_events]
    station: np.ndarray   # int64[n_events]
    mode: np.ndarray      # int64[n_events], codes of MODES, or RELOCATE
    x: np.ndarray         # float64[n_events], a relocation's new centre (NaN otherwise)
    y: np.ndarray         # float64[n_events]

    def _upto(self, tick: int) -> int:
        return int(np.searchsorted(self.tick, tick, side="right"))

    def mode_at(self, tick: int) -> np.ndarray:
        """Mode code of every station during ``tick`` (events at ``tick`` applied)."""
        modes = np.zeros(self.n_stations, dtype=np.int64)
        for k in range(self._upto(tick)):  # in order, so later events overwrite earlier ones
            if self.mode[k] != RELOCATE:
                modes[self.station[k]] = self.mode[k]
        return modes

    def mode_names_at(self, tick: int) -> list[str]:
        return [MODES[m] for m in self.mode_at(tick)]

    def positions_at(self, tick: int, initial: np.ndarray) -> np.ndarray:
        """Station centres ``(n_stations, 2)`` during ``tick`` from the initial ones."""
        out = np.array(initial, dtype=np.float64, copy=True)
        for k in range(self._upto(tick)):
            if self.mode[k] == RELOCATE:
                out[self.station[k]] = (self.x[k], self.y[k])
        return out

    def station_changes(self, station: int) -> tuple[np.ndarray, np.ndarray]:
        """``(ticks, modes)`` of the mode events of one station, in application order."""
        sel = (self.station == station) & (self.mode != RELOCATE)
        return self.tick[sel], self.mode[sel]


def expand(
    entries: Sequence[ScheduleEntry | dict], n_stations: int, rng: np.random.Generator
) -> ExpandedSchedule:
    """Expand a schedule for one arena; ``rng`` fixes the gradual orders (a
    relocation draws nothing from it)."""
    events: list[tuple[int, int, int, float, float]] = []  # tick, station, mode, x, y
    nan = float("nan")
    entries = parse_entries(entries)
    check_stations(entries, n_stations)
    for e in entries:
        if isinstance(e, Relocate):
            events.append((e.tick, e.station, RELOCATE, e.x, e.y))
        elif isinstance(e, Cycle):
            for tick, mode in e.ticks_and_modes():
                events += [(tick, s, MODE_CODE[mode], nan, nan) for s in range(n_stations)]
        elif isinstance(e, Change):
            targets = range(n_stations) if e.station is None else (e.station,)
            events += [(e.tick, s, MODE_CODE[e.mode], nan, nan) for s in targets]
        else:
            order = rng.permutation(n_stations)
            for k, s in enumerate(order):
                step = 0 if n_stations == 1 else k * (e.end - e.start) // (n_stations - 1)
                events.append((e.start + step, int(s), MODE_CODE[e.mode], nan, nan))
    cols = list(zip(*events, strict=True)) if events else [()] * 5
    t = np.asarray(cols[0], dtype=np.int64)
    idx = np.argsort(t, kind="stable")
    return ExpandedSchedule(
        n_stations,
        t[idx],
        np.asarray(cols[1], dtype=np.int64)[idx],
        np.asarray(cols[2], dtype=np.int64)[idx],
        np.asarray(cols[3], dtype=np.float64)[idx],
        np.asarray(cols[4], dtype=np.float64)[idx],
    )


def blink_phases(n_stations: int, blink_period: int, rng: np.random.Generator) -> np.ndarray:
    """Each station's own blink phase, integer ticks in [0, blink_period) (docs/spec.md §4.5)."""
    return rng.integers(0, blink_period, n_stations, dtype=np.int64)
