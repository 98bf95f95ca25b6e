"""ArenaBatch: the Python owner of the arena state arrays (docs/design.md "Arena").

One arena per seed. Every random choice of an arena (station positions, robot
poses, blink phases, gradual-change orders) is drawn at construction from
children of that arena's own SeedSequence, so the state afterwards holds no
random generator at all: a snapshot is just arrays, and an arena is the same
whether it is built alone or among 63 others (docs/spec.md §4).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from swarmevo.arena import kernel as K
from swarmevo.arena import ranges
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.grid import box_grid, grid_shape
from swarmevo.arena.layout import box_arrays, place_robots, place_stations, station_gaps
from swarmevo.arena.noise import noise_key
from swarmevo.arena.physics import CONTACTS, substeps
from swarmevo.arena.proximity import proximity_dirs
from swarmevo.arena.schedule import (
    RELOCATE,
    ScheduleError,
    blink_phases,
    check_relocations,
    expand,
)
from swarmevo.arena.sensors import sensor_grid_scratch_size, sensor_scratch_size
from swarmevo.arena.stations import RECHARGE_RULES, palette
from swarmevo.arena.vision_grid import GRID_MIN_OBJECTS
from swarmevo.network.packed import group_lanes, group_scratch_size

# Names of the per-arena state arrays, in snapshot order.
_STATE = ("stations", "pose", "supply", "occupant", "in_range", "since", "charge", "recharge",
          "mode", "phase", "score", "dispensed", "last_mig", "ev_ptr", "noise_key")
_EVENTS = ("ev_start", "ev_tick", "ev_station", "ev_mode", "ev_x", "ev_y")
_NET = ("node_start", "bias", "act", "w_start", "w", "row_start", "link_src", "link_w")
# sensing records no encounters: empty buffers of the kernel's types
_NO_ENCOUNTERS = (np.zeros((1, 1, 3), np.int64), np.zeros(1, np.int64), np.zeros(1, np.int64))
_NO_CONTACTS = (np.zeros((1, 1, 1), np.uint64), np.zeros(1))
#: 2: networks with dense weight blocks and links merged and sorted by source; 3: the
#: arrival ticks in each robot's slot table (swarmevo.arena.ranges), where 2 held one
#: per station and robot (``since[A, S, R]``, still read).
_SNAPSHOT_VERSION = 3
_NET_GROUPS = 16  # groups of networks in an arena whose threads share its work
_MIN_NET_GROUP = 16  # fewer networks per group share too few vector blocks
_PARALLEL_WORK = 4096  # robot-ticks per call from which threads pay off
_MAX_ENCOUNTERS = 1 << 20  # per arena and run() call; more is reported as an error
_WIDE_ROBOTS = 256  # robots per arena from which an arena's work is split over threads


@dataclass(frozen=True)
class Encounters:
    """Migration encounters in tick order (then arena, then pair order; docs/spec.md §3)."""

    arena: np.ndarray    # int64[n]
    tick: np.ndarray     # int64[n]
    robot_a: np.ndarray  # int64[n], robot_a < robot_b
    robot_b: np.ndarray  # int64[n]

    def __len__(self) -> int:
        return int(self.tick.shape[0])


def _seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)


def _child(ss: np.random.SeedSequence, k: int) -> np.random.Generator:
    # Like ss.spawn() but without mutating ss, so the same seed object can be
    # reused and always gives the same arena.
    return np.random.default_rng(np.random.SeedSequence(
        ss.entropy, spawn_key=(*ss.spawn_key, k), pool_size=ss.pool_size))


def station_layout(config: ArenaConfig, seed: int | np.random.SeedSequence) -> np.ndarray:
    """The initial station centres ``(n_stations, 2)`` of the arena of ``seed``, as
    :class:`ArenaBatch` places them (without building the arena)."""
    return place_stations(config, _child(_seed_sequence(seed), 0))


def _still_networks(n_nets: int, n_in: int = 12, n_out: int = 2) -> dict[str, np.ndarray]:
    """Networks without links: motor commands 0 (before set_genomes; docs/spec.md §2)."""
    n = n_in + n_out
    bias = np.zeros(n_nets * n)
    bias.reshape(n_nets, n)[:, n_in:] = -0.5
    return {"node_start": np.arange(n_nets + 1, dtype=np.int64) * n, "bias": bias,
            "act": np.zeros(n_nets * n), "w_start": np.zeros(n_nets + 1, np.int64),
            "w": np.zeros(0), "row_start": np.zeros(n_nets * n + 1, np.int64),
            "link_src": np.zeros(0, np.int32), "link_w": np.zeros(0)}


def _slot_tables(config: ArenaConfig, st: dict, state: dict, version: int
                 ) -> dict[str, np.ndarray]:
    """``in_range`` and ``since`` of a snapshot's state, repacked (a robot's stations
    ascending): from its slot tables, or from version 2's arrival tick per station
    and robot. A snapshot whose stations stand closer than their spacing (put there
    by hand) gets the slots its layout may need (:func:`ranges.layout_slots`)."""
    n_a, S, R = st["supply"].shape[0], config.n_stations, config.n_robots
    if version == 2:
        dense = np.array(state["since"], dtype=np.int64)
        if dense.shape != (n_a, S, R):
            raise ValueError(f"a version 2 snapshot's since must have shape {(n_a, S, R)}, "
                             f"got {dense.shape}")
        a, s, r = np.nonzero(dense >= 0)
        row, station, tick = a * R + r, s, dense[a, s, r]
    else:
        in_range = np.array(state["in_range"], dtype=np.int64)
        since = np.array(state["since"], dtype=np.int64)
        if in_range.ndim != 3 or in_range.shape[:2] != (n_a, R) or since.shape != in_range.shape:
            raise ValueError(f"a snapshot's in_range and since must have shape {(n_a, R)} + "
                             f"(slots,), got {in_range.shape} and {since.shape}")
        a, r, k = np.nonzero((in_range >= 0) & (since >= 0))
        row, station, tick = a * R + r, in_range[a, r, k], since[a, r, k]
        if (station >= S).any():
            raise ValueError(f"a snapshot's in_range names a station beyond the {S} stations")
        pair = row * S + station
        if np.unique(pair).size != pair.size:
            raise ValueError("a snapshot's in_range names a station twice in one robot's slots")
    k = ranges.slots(config)
    _, spacing = station_gaps(config)
    for stations in st["stations"]:
        if not ranges.keeps_spacing(stations, spacing):
            k = max(k, min(S, ranges.layout_slots(stations, config.charge_range)))
    counts = np.bincount(row, minlength=1)
    k = max(k, int(counts.max()))
    in_range, since = ranges.pack(row, station, tick, n_a * R, k)
    return {"in_range": in_range.reshape(n_a, R, k), "since": since.reshape(n_a, R, k)}


def net_group(n_robots: int, grid: bool) -> int:
    """Networks per group (kernel.Params.net_group): an arena's robots together, or,
    in an arena that may split its work over threads (a grid arena of at least
    ``_WIDE_ROBOTS`` robots), the largest divisor of them that leaves at least
    ``_NET_GROUPS`` groups, if it is at least ``_MIN_NET_GROUP``."""
    if not grid or n_robots < _WIDE_ROBOTS:
        return n_robots
    best = n_robots
    for g in range(n_robots // _NET_GROUPS, _MIN_NET_GROUP - 1, -1):
        if n_robots % g == 0:
            best = g
            break
    return best


def _is_entry_list(x: Any) -> bool:
    return len(x) == 0 or not isinstance(x[0], list | tuple)


class ArenaBatch:
    """Many independent arenas stepped together by the compiled kernel.

    ``ArenaBatch(config, seeds, schedules=None)``: one arena per seed (int or
    SeedSequence). ``schedules``: one list of schedule entries per arena, or a
    single list used for every arena, or None (red shining throughout).
    """

    def __init__(self, config: ArenaConfig, seeds: Sequence[int | np.random.SeedSequence],
                 schedules: Sequence[Any] | None = None) -> None:
        seeds = list(seeds)
        if not seeds:
            raise ValueError("ArenaBatch needs at least one seed (one arena per seed)")
        n_a = len(seeds)
        if schedules is None:
            schedules = [[]] * n_a
        elif _is_entry_list(schedules):
            schedules = [list(schedules)] * n_a
        if len(schedules) != n_a:
            raise ValueError(f"{len(schedules)} schedules for {n_a} arenas")
        c = config
        S, R = c.n_stations, c.n_robots
        st: dict[str, np.ndarray] = {
            "stations": np.zeros((n_a, S, 2)), "pose": np.zeros((n_a, R, 3)),
            "phase": np.zeros((n_a, S), np.int64), "noise_key": np.zeros(n_a, np.uint64)}
        expanded = []
        for a, seed in enumerate(seeds):
            ss = _seed_sequence(seed)
            layout_rng = _child(ss, 0)
            st["stations"][a] = place_stations(c, layout_rng)
            sched = expand(schedules[a], S, _child(ss, 2))
            if (sched.mode == RELOCATE).any():
                try:
                    check_relocations(schedules[a], c, st["stations"][a])
                except ScheduleError as err:
                    raise ScheduleError(f"arena {a}: {err}") from None
            # robots start clear of the stations as they stand at tick 0
            st["pose"][a] = place_robots(c, layout_rng, sched.positions_at(0, st["stations"][a]))
            st["phase"][a] = blink_phases(S, c.blink_period, _child(ss, 1))
            expanded.append(sched)
            # its own stream (child 3): drawn even when the noise is off, so
            # switching noise on changes nothing else of the arena
            st["noise_key"][a] = noise_key(_child(ss, 3))
        st["supply"] = np.full((n_a, S), c.max_supply, np.int64)
        st["occupant"] = np.full((n_a, S), -1, np.int64)
        # placed stations keep their spacing: the geometry's bound holds
        k = ranges.slots(c)
        st["in_range"] = np.full((n_a, R, k), -1, np.int64)
        st["since"] = np.full((n_a, R, k), -1, np.int64)
        for name in ("charge", "recharge", "mode"):
            st[name] = np.zeros((n_a, S), np.int64)
        st["score"] = np.zeros((n_a, R), np.int64)
        st["dispensed"] = np.zeros(n_a, np.int64)
        st["last_mig"] = np.full((n_a, R), K.NEVER, np.int64)
        st["ev_ptr"] = np.zeros(n_a, np.int64)
        counts = [len(e.tick) for e in expanded]
        ev = {"ev_start": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)}
        for name, attr in (("ev_tick", "tick"), ("ev_station", "station"), ("ev_mode", "mode")):
            ev[name] = np.concatenate([getattr(e, attr) for e in expanded]).astype(np.int64)
        for name, attr in (("ev_x", "x"), ("ev_y", "y")):
            ev[name] = np.concatenate([getattr(e, attr) for e in expanded]).astype(np.float64)
        st["ev_ptr"][:] = ev["ev_start"][:-1]
        self._setup(c, 0, st, ev, _still_networks(n_a * R))
        K.init_events(self._state, self._events, 0)

    # ------------------------------------------------------------------ setup
    def _setup(self, config: ArenaConfig, tick: int, st: dict, ev: dict, net: dict) -> None:
        self.config = config
        self._tick = int(tick)
        self._st = st
        self._ev = ev
        c = config
        n_a, S, R = st["pose"].shape[0], c.n_stations, c.n_robots
        self.n_arenas, self.n_robots, self.n_stations = n_a, R, S
        self._params = K.Params(
            width=c.width, height=c.height, stripe=c.stripe_length, robot_r=c.robot_radius,
            station_r=c.station_radius, vmax=c.max_wheel_speed, axle=c.axle_length, dt=c.dt,
            charge_range=c.charge_range, fov=c.vision_fov, prox_range=c.proximity_range,
            mig_range=c.migration_range, act_noise=c.actuator_noise,
            sensor_noise=c.sensor_noise,
            substeps=substeps(c.max_wheel_speed, c.dt, c.robot_radius),
            max_supply=c.max_supply, charge_ticks=c.charge_ticks,
            recharge_ticks=c.recharge_ticks, blink_period=c.blink_period,
            blink_black=c.blink_black_ticks, grace=c.migration_grace, net_scratch=1,
            net_group=R,
            single_station=bool(c.single_station),
            recharge_rule=RECHARGE_RULES.index(c.recharge_rule),
            contacts=CONTACTS.index(c.robot_contacts), grid=False, grid_h=1.0, grid_nx=1,
            grid_ny=1, r_max=max(c.robot_radius, c.station_radius))
        boxes, box_col = box_arrays(c)
        # a large arena keeps its discs and boxes in a grid (docs/design.md "Arena")
        self._grid = S + R + len(boxes) >= GRID_MIN_OBJECTS
        n_d = S + R
        if self._grid:
            reach = max(c.robot_radius + c.proximity_range, c.migration_range,
                        c.charge_range) + self._params.r_max
            gh, gnx, gny = grid_shape(c.width, c.height, n_d, self._params.r_max, reach)
            self._params = self._params._replace(grid=True, grid_h=gh, grid_nx=gnx, grid_ny=gny)
            box_start, box_item = box_grid(boxes, gh, gnx, gny)
        else:
            gnx = gny = 1
            box_start, box_item = np.zeros(2, np.int64), np.zeros(0, np.int64)
        self._geo = K.Geometry(np.array(c.stripe_colors, dtype=np.float64), boxes, box_col,
                               palette(c), proximity_dirs(c.proximity_angles), box_start,
                               box_item)
        self._cell_start = np.zeros((n_a, gnx * gny + 1), np.int64)
        self._cell_item = np.zeros((n_a, n_d if self._grid else 1), np.int64)
        self._near = np.zeros((n_a, 2 * (n_d + len(boxes) + 1)), np.int64)
        # [0]: how far a robot has moved since the grid was built; [1]: 1 until the
        # station rules have run in full once (after construction, a restored
        # snapshot or a relocation: see kernel.arena_ticks)
        self._moved = np.zeros((n_a, 2))
        self._moved[:, 1] = 1.0
        self._held = np.zeros((n_a, R), np.int64)
        self._anyone = np.zeros((n_a, S), np.bool_)
        self._range_lost = np.zeros(n_a, np.int64)
        self.n_slots = int(st["in_range"].shape[2])
        # the broadcast contacts (docs/spec.md §3.8): one bit per pair of robots
        self._heard = np.zeros((n_a, R, (R + 63) // 64), np.uint64)
        self._contact_range = np.zeros(n_a)
        self._wide: np.ndarray | None = None
        # vision's disc list: stations then robots (x, y, r) with their colours
        self._discs = np.zeros((n_a, S + R, 3))
        self._discs[:, :S, :2] = st["stations"]
        self._discs[:, :S, 2] = c.station_radius
        self._discs[:, S:, 2] = c.robot_radius
        self._disc_col = np.zeros((n_a, S + R, 3))
        self._disc_col[:, S:] = c.robot_color
        self._inputs = np.zeros((n_a, R, 12))
        self._motors = np.zeros((n_a, R, 2))
        self._state = K.State(**{k: st[k] for k in K.State._fields
                                 if k not in ("discs", "disc_col")},
                              discs=self._discs, disc_col=self._disc_col)
        self._events = K.Events(*(ev[name] for name in _EVENTS))
        self._set_net(net)

    def _set_net(self, net: dict) -> None:
        self._net = net
        # what the sparse steps read: derived (and checked), never read from a snapshot;
        # the networks of an arena stepped together (network.packed.group_step), in
        # groups a large swarm's threads can share
        group = net_group(self.n_robots, self._grid)
        derived = group_lanes(net["node_start"], net["w_start"], net["row_start"],
                              net["link_src"], net["link_w"], net["bias"], group)
        n_net = group_scratch_size(net["node_start"], derived[0])
        self._params = self._params._replace(net_scratch=n_net, net_group=group)
        size = sensor_grid_scratch_size if self._grid else sensor_scratch_size
        n_vis = size(self.n_stations + self.n_robots, len(self._geo.boxes))
        self._scratch = np.zeros((self.n_arenas, n_net + n_vis))
        self._nets = K.Nets(*(net[name] for name in _NET), *derived)

    # ---------------------------------------------------------------- genomes
    def set_genomes(self, genomes: Sequence[Sequence[Any]], output_bias: float = -0.5) -> None:
        """Pack ``genomes[a][r]`` into the robots' networks, activations 0 (docs/spec.md §2);
        ``output_bias`` is the outputs' fixed bias (docs/spec.md §2)."""
        from swarmevo.network import pack

        if len(genomes) != self.n_arenas or any(len(g) != self.n_robots for g in genomes):
            raise ValueError(
                f"set_genomes needs {self.n_arenas} lists of {self.n_robots} genomes")
        self.set_networks(pack([g for row in genomes for g in row], output_bias=output_bias))

    def set_networks(self, packed: Any) -> None:
        """Use an already packed set (network a*n_robots + r drives robot r of arena a)."""
        if packed.node_start.shape[0] - 1 != self.n_arenas * self.n_robots:
            raise ValueError(
                f"{packed.node_start.shape[0] - 1} networks for "
                f"{self.n_arenas * self.n_robots} robots")
        if packed.n_inputs != 12 or packed.n_outputs != 2:
            raise ValueError("arena networks need 12 inputs and 2 outputs")
        self._set_net({name: np.ascontiguousarray(getattr(packed, name)) for name in _NET})

    # -------------------------------------------------------------- stepping
    def _kernel(self, n_ticks: int, use_networks: bool, actions: np.ndarray) -> Encounters:
        grace = self.config.migration_grace
        R = self.n_robots
        per_robot = n_ticks if grace <= 0 else (n_ticks - 1) // grace + 1
        bound = R * (R - 1) // 2 * n_ticks if grace <= 0 else R * per_robot // 2
        cap = max(1, min(bound, _MAX_ENCOUNTERS))
        enc = np.zeros((self.n_arenas, cap, 3), np.int64)
        enc_n = np.zeros(self.n_arenas, np.int64)
        enc_lost = np.zeros(self.n_arenas, np.int64)
        buf = K.Buffers(self._inputs, self._motors, self._scratch, enc, enc_n, enc_lost,
                        *self._grid_buffers(), self._heard, self._contact_range)
        args = (n_ticks, self._tick, use_networks, actions, self._params, self._geo,
                self._state, self._events, self._nets, buf)
        threads = numba.get_num_threads()
        if self._grid and threads > 1 and self.n_arenas < threads and \
                self.n_robots >= _WIDE_ROBOTS:
            # fewer arenas than threads: the robots of an arena share them
            if self._wide is None or self._wide.shape[0] != threads:
                vis = self._scratch.shape[1] - self._params.net_scratch
                self._wide = np.zeros((threads, max(vis, self._params.net_scratch)))
            K.run_ticks_wide(*args, self._wide)
        elif self._parallel(n_ticks):
            K.run_ticks(*args)
        else:
            K.run_ticks_serial(*args)
        self._tick += n_ticks
        if self._range_lost.any():
            a = int(np.flatnonzero(self._range_lost)[0])
            self._range_lost[:] = 0
            raise RuntimeError(
                f"arena {a}: a robot came within charging range of more stations than its "
                f"{self.n_slots} slots hold; its stations stand closer than the spacing the "
                "placement and the relocations keep (moved in a snapshot?): this batch "
                "cannot continue")
        if enc_lost.any():
            raise RuntimeError(
                f"encounter buffer overflow: {int(enc_lost.sum())} encounters lost; "
                "run fewer ticks per call")
        arena = np.repeat(np.arange(self.n_arenas, dtype=np.int64), enc_n)
        rows = np.concatenate([enc[a, :enc_n[a]] for a in range(self.n_arenas)]) \
            if enc_n.sum() else np.zeros((0, 3), np.int64)
        order = np.lexsort((np.arange(len(arena)), arena, rows[:, 0]))
        return Encounters(arena[order], rows[order, 0].copy(), rows[order, 1].copy(),
                          rows[order, 2].copy())

    def _grid_buffers(self) -> tuple[np.ndarray, ...]:
        """The grid's and the station rules' work arrays, in Buffers order."""
        return (self._cell_start, self._cell_item, self._near, self._moved, self._held,
                self._anyone, self._range_lost)

    def _parallel(self, n_ticks: int) -> bool:
        # Starting the worker threads costs tens of microseconds (more on a busy
        # machine): small calls run on the calling thread. Both paths compute
        # the same bits (tests/arena/test_batch.py).
        return self.n_arenas > 1 and self.n_arenas * self.n_robots * n_ticks >= _PARALLEL_WORK

    def run(self, n_ticks: int) -> Encounters:
        """Advance every arena ``n_ticks`` ticks under its networks (compiled)."""
        if n_ticks < 0:
            raise ValueError(f"n_ticks must not be negative, got {n_ticks}")
        return self._kernel(int(n_ticks), True, self._motors)

    def step_actions(self, actions: np.ndarray) -> Encounters:
        """One tick with motor commands ``actions[n_arenas, n_robots, 2]`` in [-1, 1]."""
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.n_arenas, self.n_robots, 2):
            raise ValueError(
                f"actions must have shape {(self.n_arenas, self.n_robots, 2)}, got {a.shape}")
        return self._kernel(1, False, a)

    def observations(self) -> np.ndarray:
        """The 12 sensor values of every robot in the current state, ``(A, R, 12)``."""
        sense = K.sense_all if self._parallel(4) else K.sense_all_serial
        buf = K.Buffers(self._inputs, self._motors, self._scratch, *_NO_ENCOUNTERS,
                        *self._grid_buffers(), *_NO_CONTACTS)
        sense(self._tick, self._params, self._geo, self._state, buf)
        return self._inputs.copy()

    # -------------------------------------------------------- broadcast contacts
    def set_contact_ranges(self, ranges: Sequence[float]) -> None:
        """Record, from now on, every pair of robots of arena a within ``ranges[a]``
        (m) at every tick, with no grace and no cap (the broadcasts of mEDEA and
        MONEE, docs/spec.md §3.8); 0 records none. The migration encounters are
        unchanged. The contacts are not part of a snapshot: they are taken
        (:meth:`take_contacts`) within an evaluation period."""
        r = np.array(ranges, dtype=np.float64)
        if r.shape != (self.n_arenas,) or not bool(np.isfinite(r).all()) or bool((r < 0).any()):
            raise ValueError(f"contact ranges must be {self.n_arenas} finite values >= 0")
        self._contact_range[:] = r

    def take_contacts(self) -> np.ndarray:
        """``heard[a, i, j]`` (bool, ``(A, R, R)``, symmetric): robots i and j of arena
        a were within its contact range at some tick since the last call (or the
        ranges were set); the record starts empty again."""
        bits = np.unpackbits(self._heard.view(np.uint8), axis=-1, bitorder="little")
        out = bits[:, :, :self.n_robots].astype(bool)
        self._heard[:] = 0
        return out

    # ----------------------------------------------------------------- views
    @property
    def tick(self) -> int:
        return self._tick

    @property
    def scores(self) -> np.ndarray:
        """Points per robot since the last :meth:`reset_scores`, int64 (A, R)."""
        return self._st["score"].copy()

    def reset_scores(self) -> None:
        self._st["score"][:] = 0

    @property
    def dispensed(self) -> np.ndarray:
        """Points dispensed per arena since tick 0, int64 (A,)."""
        return self._st["dispensed"].copy()

    def array(self, name: str) -> np.ndarray:
        """Copy of one state array (e.g. ``pose``, ``supply``, ``occupant``, ``mode``)."""
        return self._st[name].copy()

    def scene(self, a: int) -> dict:
        """Scene description of arena ``a`` (docs/design.md), plain JSON data."""
        from swarmevo.arena.scene import scene

        return scene(self, a)

    # -------------------------------------------------------------- snapshot
    def state_dict(self) -> dict[str, Any]:
        """Exact snapshot (arrays copied; includes network activations; no RNG)."""
        return {"format": "swarmevo-arena-batch", "version": _SNAPSHOT_VERSION,
                "config": json.loads(self.config.model_dump_json()), "tick": self._tick,
                "state": {k: v.copy() for k, v in self._st.items()},
                "events": {k: v.copy() for k, v in self._ev.items()},
                "networks": {k: v.copy() for k, v in self._net.items()}}

    @classmethod
    def from_state_dict(cls, d: dict[str, Any]) -> ArenaBatch:
        """Rebuild a batch from :meth:`state_dict`; it continues bit-identically."""
        if d.get("format") != "swarmevo-arena-batch":
            raise ValueError("not a swarmevo-arena-batch snapshot")
        version = d.get("version")
        if version not in (2, _SNAPSHOT_VERSION):
            raise ValueError(
                f"a swarmevo-arena-batch snapshot of version {version!r}: this swarmevo "
                f"reads versions 2 and {_SNAPSHOT_VERSION} (version 1 packed its networks "
                "in the summation order before docs/spec.md §2's present one)")
        self = cls.__new__(cls)
        config = ArenaConfig.model_validate(d["config"])
        # explicit dtypes: a snapshot that went through JSON/msgpack comes back as lists
        floats = {"stations", "pose", "bias", "act", "w", "link_w"}
        state = dict(d["state"])
        state.setdefault("noise_key", np.zeros(len(state["pose"]), np.uint64))  # older snapshots
        tables = ("in_range", "since")
        st = {k: np.array(state[k], dtype=np.float64 if k in floats else
                          (np.uint64 if k == "noise_key" else np.int64))
              for k in _STATE if k not in tables}
        st.update(_slot_tables(config, st, state, version))
        events = dict(d["events"])
        for k in ("ev_x", "ev_y"):  # older snapshots had mode events only
            events.setdefault(k, np.full(len(events["ev_tick"]), np.nan))
        ev = {k: np.array(events[k], dtype=np.float64 if k in ("ev_x", "ev_y") else np.int64)
              for k in _EVENTS}
        net = {k: np.array(d["networks"][k], dtype=np.float64 if k in floats else
                           (np.int32 if k == "link_src" else np.int64))
               for k in _NET}
        self._setup(config, int(d["tick"]), st, ev, net)
        return self
