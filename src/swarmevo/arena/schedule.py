"""Appearance schedules expanded into per-station events (SPEC 4 "Schedules", SPEC 5).

A schedule is a list of :class:`ModeChange` / :class:`GradualChange` entries.
For one arena it expands into events ``(tick, station, mode)`` sorted by tick;
among events of the same tick the later entry wins (the sort is stable). Before
the first event every station is ``red_shining`` (mode 0); every paper schedule
sets the mode at tick 0 explicitly.

A gradual change's station order is a random permutation drawn from the
arena's own Generator, one permutation per gradual entry in entry order, so it
is fixed per replicate. Station k of the order changes at
``start + k * (end - start) // (n - 1)`` (integer ticks; all at ``start``
when there is one station).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import TypeAdapter

from swarmevo.arena.config import MODE_CODE, MODES, GradualChange, ModeChange, ScheduleEntry

_ENTRY = TypeAdapter(ScheduleEntry)


class ScheduleError(ValueError):
    """A schedule entry that does not fit the arena (e.g. a station index out of range)."""


def parse_entries(entries: Iterable[ScheduleEntry | dict]) -> list[ScheduleEntry]:
    """Validate entries given as models or plain dicts (as in a TOML file)."""
    return [e if isinstance(e, ModeChange | GradualChange) else _ENTRY.validate_python(e)
            for e in entries]


@dataclass(frozen=True)
class ExpandedSchedule:
    """Per-station events of one arena, sorted by tick (kernel input)."""

    n_stations: int
    tick: np.ndarray      # int64[n_events]
    station: np.ndarray   # int64[n_events]
    mode: np.ndarray      # int64[n_events], codes of config.MODES

    def mode_at(self, tick: int) -> np.ndarray:
        """Mode code of every station during ``tick`` (events at ``tick`` applied)."""
        modes = np.zeros(self.n_stations, dtype=np.int64)
        upto = int(np.searchsorted(self.tick, tick, side="right"))
        for k in range(upto):  # in order, so later events overwrite earlier ones
            modes[self.station[k]] = self.mode[k]
        return modes

    def mode_names_at(self, tick: int) -> list[str]:
        return [MODES[m] for m in self.mode_at(tick)]

    def station_changes(self, station: int) -> tuple[np.ndarray, np.ndarray]:
        """``(ticks, modes)`` of the events of one station, in application order."""
        sel = self.station == station
        return self.tick[sel], self.mode[sel]


def expand(
    entries: Sequence[ScheduleEntry | dict], n_stations: int, rng: np.random.Generator
) -> ExpandedSchedule:
    """Expand a schedule for one arena; ``rng`` fixes the gradual orders."""
    ticks: list[int] = []
    stations: list[int] = []
    modes: list[int] = []
    for e in parse_entries(entries):
        code = MODE_CODE[e.mode]
        if isinstance(e, ModeChange):
            if e.station is None:
                targets = range(n_stations)
            elif e.station >= n_stations:
                raise ScheduleError(
                    f"schedule names station {e.station}, but the arena has {n_stations} "
                    f"stations (0..{n_stations - 1})"
                )
            else:
                targets = (e.station,)
            for s in targets:
                ticks.append(e.tick)
                stations.append(s)
                modes.append(code)
        else:
            order = rng.permutation(n_stations)
            for k, s in enumerate(order):
                step = 0 if n_stations == 1 else k * (e.end - e.start) // (n_stations - 1)
                ticks.append(e.start + step)
                stations.append(int(s))
                modes.append(code)
    t = np.asarray(ticks, dtype=np.int64)
    idx = np.argsort(t, kind="stable")
    return ExpandedSchedule(
        n_stations,
        t[idx],
        np.asarray(stations, dtype=np.int64)[idx],
        np.asarray(modes, dtype=np.int64)[idx],
    )


def blink_phases(n_stations: int, blink_period: int, rng: np.random.Generator) -> np.ndarray:
    """Each station's own blink phase, integer ticks in [0, blink_period) (SPEC 4)."""
    return rng.integers(0, blink_period, n_stations, dtype=np.int64)


def paper_schedule(name: str) -> list[ScheduleEntry]:
    """The schedules of SPEC 5 by name.

    ``"preparation"``: red blinking throughout; ``"structural"``: red blinking,
    from 100,000 ticks every 100,000 ticks one more station blue blinking, all
    blue from 1,000,000; ``"A"``..``"D"``: the incremental-evolution treatments.
    """
    M, G = ModeChange, GradualChange
    table: dict[str, list[ScheduleEntry]] = {
        "preparation": [M(tick=0, mode="red_blinking")],
        "structural": [
            M(tick=0, mode="red_blinking"),
            G(start=100_000, end=1_000_000, mode="blue_blinking"),
        ],
        "A": [
            M(tick=0, mode="red_shining"),
            G(start=1_100_000, end=2_000_000, mode="red_blinking"),
            G(start=3_100_000, end=4_000_000, mode="blue_blinking"),
        ],
        "B": [
            M(tick=0, mode="red_shining"),
            M(tick=1_500_000, mode="red_blinking"),
            M(tick=3_500_000, mode="blue_blinking"),
        ],
        "C": [M(tick=0, mode="red_blinking"), M(tick=3_500_000, mode="blue_blinking")],
        "D": [M(tick=0, mode="blue_blinking")],
    }
    try:
        return list(table[name])
    except KeyError:
        raise ScheduleError(
            f"unknown paper schedule {name!r}; known: {', '.join(table)}"
        ) from None
