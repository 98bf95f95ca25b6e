"""A checkpoint checked against the resolved experiment before anything compiled
reads it (docs/spec.md §5.6).

A checkpoint's fingerprints are SHA-256s of public data: anyone can write a
well-formed checkpoint that names this experiment and batch. So every value in
it is hostile input until it is shown to be one the rules could have made:

- what the experiment and seed fix is compared exactly: the tick (an
  evaluation boundary inside the run), the schedule's events, the event
  pointers, station centres and modes that the tick implies, blink phases,
  noise keys, the robots' settings, their generators' increments, their
  evaluation counts, the number and the bookkeeping columns of the result rows;
- what the rules tie together is checked for agreement: the points dispensed
  are the sum of the scores evaluated, the window counter the sum of the
  windows' performances, a station's arrival ticks say exactly which robots
  are within its charging range, its occupant is the earliest of them;
- everything else lies inside what the rules allow at that tick: indices in
  range (occupants, robots, slots, serials below each robot's next serial),
  counters below their limits, poses inside the arena, activations in [0, 1],
  scores at most the points an evaluation or a window can give, fitness
  records and genes no larger than ``tick / evaluation_ticks`` evaluations
  can make them from the starting populations (:class:`Limits`).

Every check runs once, at load: nothing here is on the simulation's path.
A failure raises :class:`~swarmevo.experiment.storage.CheckpointError` naming
the value; the runner turns it into one line and exit code 2.

What a robot's state must satisfy on its own, without an experiment, each
algorithm's ``from_state`` checks (so the codecs of :mod:`swarmevo.io.robots`
refuse it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmevo.experiment.storage import CheckpointError

#: Largest magnitude of one ``standard_normal`` draw counted on for a
#: (mu+1)-online step (sigma times a draw; docs/spec.md §3.7). NumPy's
#: ziggurat cannot reach 40 from 64-bit uniforms; the bound only has to keep
#: 1e308 weights out.
NORMAL_DRAW_MAX = 40.0
#: Slack of a robot's centre beyond ``robot_radius`` from a wall
#: (swarmevo.arena.physics.SLACK: the overlap the resolution accepts).
POSE_SLACK = 1e-7
#: Rounding slack of a sensor value beyond [0, 1] (vision adds angular fractions).
SENSOR_SLACK = 1e-9
#: Relative slack of the float sums of fitness records (Formula 2 adds products).
RECORD_SLACK = 1e-9


def _fail(message: str) -> CheckpointError:
    return CheckpointError(message)


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise _fail(f"{what} is not an integer")
    return int(value)


# -- what the experiment allows at a tick --------------------------------------------
@dataclass(frozen=True)
class Limits:
    """What the rules allow a run's state at a checkpoint's tick.

    ``points_per_evaluation``: the most points one robot can score in one
    evaluation (1 point per ``charge_ticks`` ticks of continuous charging, the
    first possibly after a count carried over; at one station at a time, or
    at every station without ``single_station``). ``gene``: the largest
    |weight| or |bias| a genome can have, from the starting population's
    largest (or the initial ranges) plus one mutation step per evaluation.
    ``own``, ``weight_sum``, ``score_sum``: the ranges of the fitness records'
    fields (Formula 2 adds at most ``max(clone_weight, recombinant_weight)``
    and that times a score per evaluation)."""

    tick: int
    evaluations: int
    points_per_evaluation: int
    gene: float
    own: tuple[float, float]
    weight_sum: float
    score_sum: tuple[float, float]
    #: the run's evaluation period (docs/spec.md §3.8)
    period: int = 2500


def points_in(ticks: int, charge_ticks: int, stations: int) -> int:
    """The most points ``stations`` stations can dispense in ``ticks`` ticks."""
    return stations * ((max(ticks, 0) + charge_ticks - 1) // charge_ticks)


def _genes_max(genomes: Sequence[Any]) -> float:
    out = 0.0
    for g in genomes:
        for a in (g.link_weight, g.node_bias):
            if a.size:
                out = max(out, float(np.abs(a).max()))
    return out


def run_limits(exp, treatment, start, tick: int) -> Limits:
    """:class:`Limits` of one run of ``treatment`` at ``tick`` (``start``: its
    starting populations, as :func:`swarmevo.experiment.worker.starting_populations`
    gives them, or None for random ones)."""
    from swarmevo.algorithms.island import IslandParams
    from swarmevo.algorithms.mu1online import SIGMA_MAX

    ea, c = exp.ea, exp.arena_config
    E = exp.period(treatment)
    n_eval = tick // E
    per_robot = 1 if c.single_station else c.n_stations
    p_max = points_in(E, c.charge_ticks, per_robot)
    gene0 = max(ea.init_weight_range, ea.init_bias_range)
    own0, ws0, ss0 = (0.0, 0.0), 0.0, (0.0, 0.0)
    for genomes, records in start or ():
        gene0 = max(gene0, _genes_max(genomes))
        for r in records or ():
            own0 = (min(own0[0], r.own_score), max(own0[1], r.own_score))
            ws0 = max(ws0, r.offspring_weight_sum)
            ss0 = (min(ss0[0], r.offspring_score_sum), max(ss0[1], r.offspring_score_sum))
    step = SIGMA_MAX * NORMAL_DRAW_MAX if treatment.algorithm == "mu1-online" else ea.point_range
    defaults = IslandParams()
    w_max = max(defaults.clone_weight, defaults.recombinant_weight)
    # the offspring of evaluation k has had at most k + 1 mutations (an mEDEA/
    # MONEE adoption mutates once more on arrival)
    gene = gene0 + (n_eval + 2) * step
    return Limits(tick, n_eval, p_max, gene, (min(own0[0], 0.0), max(own0[1], p_max)),
                  ws0 + w_max * n_eval, (ss0[0], ss0[1] + w_max * n_eval * p_max), E)


def _slack(x: float) -> float:
    return x + RECORD_SLACK * abs(x) + RECORD_SLACK


# -- the document ----------------------------------------------------------------
def check_tick(value: Any, exp, period: int | None = None) -> int:
    """The checkpoint's tick: an evaluation boundary inside the run (the runner
    checkpoints only after a full evaluation that did not end the run);
    ``period``: the batch's evaluation period (``ea.evaluation_ticks`` if None)."""
    tick = _int(value, "tick")
    E, T = period or exp.ea.evaluation_ticks, exp.ticks
    if not (E <= tick < T and tick % E == 0):
        raise _fail(f"tick {tick} is not one the run checkpoints at (a multiple of "
                    f"{E} in [{E}, {T}))")
    return tick


def _array(x: Any, ref: np.ndarray, what: str) -> np.ndarray:
    if not isinstance(x, np.ndarray) or x.shape != ref.shape or x.dtype != ref.dtype:
        raise _fail(f"arena {what} has another shape or type than this batch's "
                    f"({ref.shape} {ref.dtype})")
    return x


def _same(x: np.ndarray, ref: np.ndarray, what: str) -> None:
    if not np.array_equal(x, ref, equal_nan=x.dtype.kind == "f"):
        raise _fail(f"arena {what} differs from what the experiment and the tick fix")


def _within(a: np.ndarray, lo: float, hi: float, what: str) -> None:
    """Every value finite and in [lo, hi] (NaN fails both comparisons)."""
    if a.size and not bool(((a >= lo) & (a <= hi)).all()):
        bad = a.reshape(-1)[~((a.reshape(-1) >= lo) & (a.reshape(-1) <= hi))][0]
        raise _fail(f"arena {what} holds {bad.item()!r}, outside [{lo:g}, {hi:g}]")


def _events_applied(fresh: dict, tick: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Event pointers, station centres and modes after every schedule event up to
    ``tick`` (the kernel's _apply_events), from a fresh arena's state."""
    from swarmevo.arena.schedule import RELOCATE

    ev, st = fresh["events"], fresh["state"]
    start, ev_tick = ev["ev_start"], ev["ev_tick"]
    n_a, n_s = st["mode"].shape
    ptr = np.empty(n_a, np.int64)
    stations = st["stations"].copy()
    mode = np.zeros((n_a, n_s), np.int64)
    for a in range(n_a):
        lo, hi = int(start[a]), int(start[a + 1])
        p = lo + int(np.searchsorted(ev_tick[lo:hi], tick, side="right"))
        ptr[a] = p
        idx = np.arange(lo, p)
        for is_move, target in ((False, mode[a]), (True, stations[a])):
            sel = idx[(ev["ev_mode"][lo:p] == RELOCATE) == is_move]
            last = np.full(n_s, -1, np.int64)
            np.maximum.at(last, ev["ev_station"][sel], sel)
            has = last >= 0
            if is_move:
                target[has, 0] = ev["ev_x"][last[has]]
                target[has, 1] = ev["ev_y"][last[has]]
            else:
                target[has] = ev["ev_mode"][last[has]]
    return ptr, stations, mode


def _upgraded(raw: dict, fresh: dict) -> dict:
    """A version 2 snapshot (one arrival tick per station and robot, ``since[A, S,
    R]``) in the present layout, each robot's slot table (swarmevo.arena.ranges):
    every entry but -1 becomes a slot, so what the checks refuse in one layout they
    refuse in the other."""
    from swarmevo.arena.ranges import SlotError, from_dense

    state = raw.get("state")
    if not (isinstance(state, dict) and "since" in state and "in_range" not in state):
        return raw  # the checks below name what is wrong
    ref = fresh["state"]["since"]
    n_a, n_r, k = ref.shape
    dense = state["since"]
    shape = (n_a, fresh["state"]["supply"].shape[1], n_r)
    if not isinstance(dense, np.ndarray) or dense.shape != shape or dense.dtype != ref.dtype:
        raise _fail(f"arena since (version 2) has another shape or type than this batch's "
                    f"({shape} {ref.dtype})")
    try:
        in_range, since = from_dense(dense, dense != -1, k)
    except SlotError:
        raise _fail(f"arena since (version 2) has a robot within charging range of more than "
                    f"{k} stations") from None
    return {**raw, "version": fresh["version"],
            "state": {**state, "in_range": in_range, "since": since}}


def _slot_tables(pose: np.ndarray, stations: np.ndarray, cr: float, k: int
                 ) -> np.ndarray:
    """``in_range[A, R, k]`` of robots at ``pose`` and stations at ``stations``: each
    robot's stations within charging range, ascending, then -1."""
    from swarmevo.arena.ranges import SlotError, pack, pairs_within

    n_a, n_r = pose.shape[:2]
    out = np.empty((n_a, n_r, k), np.int64)
    for a in range(n_a):
        r, s = pairs_within(pose[a, :, :2], stations[a], cr)
        try:
            out[a] = pack(r, s, s, n_r, k)[0]
        except SlotError:  # the stations keep their spacing: cannot happen
            raise _fail(f"arena {a}: a robot is within charging range of more than {k} "
                        "stations") from None
    return out


def check_arena(raw: Any, fresh: dict, exp, tick: int, limits: Sequence[Limits]) -> dict:
    """A snapshot (:meth:`ArenaBatch.state_dict` as read from a checkpoint) that the
    compiled kernel may read: ``fresh`` is the state dict of a freshly built
    arena of the same batch, ``limits`` one :class:`Limits` per arena. Returns the
    snapshot in the present layout (one of version 2 converted, :func:`_upgraded`)."""
    from swarmevo.arena.kernel import NEVER

    if not isinstance(raw, dict):
        raise _fail("no arena state")
    if raw.get("version") == 2:
        raw = _upgraded(raw, fresh)
    for key in ("format", "version", "config"):
        if raw.get(key) != fresh[key]:
            raise _fail(f"arena {key} differs from this batch's")
    if _int(raw.get("tick"), "arena tick") != tick:
        raise _fail(f"arena tick {raw.get('tick')} is not the checkpoint's tick {tick}")
    for part in ("state", "events", "networks"):
        if not isinstance(raw.get(part), dict):
            raise _fail(f"no arena {part}")
    for part in ("state", "events"):
        if set(raw[part]) != set(fresh[part]):
            raise _fail(f"arena {part} arrays differ from this batch's")
    st = {k: _array(raw["state"][k], v, k) for k, v in fresh["state"].items()}
    for k, v in fresh["events"].items():
        _same(_array(raw["events"][k], v, k), v, k)  # the schedule: fixed by the seed
    c = exp.arena_config
    n_a, n_s, R = st["supply"].shape[0], st["supply"].shape[1], st["pose"].shape[1]
    fs = fresh["state"]
    for k in ("phase", "noise_key"):
        _same(st[k], fs[k], k)
    ptr, stations, mode = _events_applied(fresh, tick)
    _same(st["ev_ptr"], ptr, "ev_ptr")
    _same(st["stations"], stations, "stations")
    _same(st["mode"], mode, "mode")
    _same(st["score"], np.zeros_like(st["score"]), "score (0 after every evaluation)")
    pose = st["pose"]
    lo, hi = c.robot_radius - POSE_SLACK, POSE_SLACK - c.robot_radius
    _within(pose[..., 0], lo, c.width + hi, "pose x")
    _within(pose[..., 1], lo, c.height + hi, "pose y")
    _within(pose[..., 2], -math.pi - 1e-9, math.pi + 1e-9, "pose heading")
    _within(st["supply"], 0, c.max_supply, "supply")
    _within(st["occupant"], -1, R - 1, "occupant")
    _within(st["charge"], 0, c.charge_ticks - 1, "charge")
    _within(st["recharge"], 0, c.recharge_ticks - 1, "recharge")
    in_range, since = st["in_range"], st["since"]
    _within(np.where(since == -1, 0, since), 0, tick - 1, "since")
    _within(in_range, -1, n_s - 1, "in_range")
    last = st["last_mig"]
    _within(np.where(last == NEVER, 0, last), 0, tick - 1, "last_mig")
    # arrival ticks are set exactly for the robots within charging range of the
    # centres of the last station update (before the events of the new tick)
    _, before, _ = _events_applied(fresh, tick - 1)
    # (each robot's stations ascending, then empty slots: one table per state)
    expected = _slot_tables(pose, before, c.charge_range, in_range.shape[2])
    if not (np.array_equal(in_range, expected) and np.array_equal(since >= 0, in_range >= 0)):
        raise _fail("arena since disagrees with the robots within charging range")
    occ = st["occupant"]
    a_i, s_i = np.nonzero(occ >= 0)
    if not (in_range[a_i, occ[a_i, s_i]] == s_i[:, None]).any(axis=1).all():
        raise _fail("arena occupant is not within charging range of its station")
    # every (arena, robot, slot) in use: the station and the arrival tick
    e_a, e_r, e_k = np.nonzero(in_range >= 0)
    e_s, e_t = in_range[e_a, e_r, e_k], since[e_a, e_r, e_k]
    in_reach = np.zeros((n_a, n_s), bool)
    in_reach[e_a, e_s] = True
    if c.single_station:
        for a in range(n_a):
            held = occ[a][occ[a] >= 0]
            if np.unique(held).size != held.size:
                raise _fail("arena occupant: a robot occupies two stations")
    else:  # the occupant is the earliest arrival in range (ties: the lowest index)
        order = np.lexsort((e_r, e_t, e_s, e_a))
        station = e_a[order] * n_s + e_s[order]
        first = np.ones(station.size, bool)
        first[1:] = station[1:] != station[:-1]
        earliest = np.full(n_a * n_s, -1, np.int64)
        earliest[station[first]] = e_r[order][first]
        _same(occ, earliest.reshape(n_a, n_s), "occupant")
    if ((st["charge"] > 0) & ((occ < 0) | (st["supply"] <= 0))).any():
        raise _fail("arena charge counts a station nobody charges at")
    # a station recharges only while nobody is in range (or nobody charges), below
    # max_supply; a robot charges only while the station has supply
    busy = in_reach if c.recharge_rule == "nobody_in_range" else (
        (occ >= 0) & (st["supply"] > 0))
    if ((st["recharge"] > 0) & (busy | (st["supply"] >= c.max_supply))).any():
        raise _fail("arena recharge counts a station that cannot recharge")
    _within(st["dispensed"], 0, points_in(tick, c.charge_ticks, n_s), "dispensed")
    check_networks(raw["networks"], n_a * R, exp, limits, R)
    return raw


_NET_FLOATS = ("bias", "act", "w", "link_w")
_NET_INTS = ("node_start", "w_start", "row_start")


def check_networks(net: dict, n_nets: int, exp, limits: Sequence[Limits], per_arena: int
                   ) -> None:
    """Packed networks (:data:`swarmevo.arena.batch._NET` arrays) that the kernels
    may step: consistent compressed rows (``network.packed.check_packed``),
    inputs' biases 0 and outputs' the experiment's ``output_bias``, activations
    in [0, 1], hidden biases and weights no larger than the run's genes allow
    (a merged parallel link: the sum of at most ``MAX_LINKS`` genes)."""
    from swarmevo.io.schema import MAX_LINKS, MAX_NODES
    from swarmevo.network.packed import check_packed

    names = set(_NET_FLOATS) | set(_NET_INTS) | {"link_src"}
    if set(net) != names:
        raise _fail("arena networks arrays differ from this batch's")
    for k in names:
        a = net[k]
        dtype = np.float64 if k in _NET_FLOATS else (np.int32 if k == "link_src" else np.int64)
        if not isinstance(a, np.ndarray) or a.ndim != 1 or a.dtype != dtype:
            raise _fail(f"arena networks.{k} is not a 1-D array of {np.dtype(dtype)}")
    try:
        check_packed(net, n_nets, 12, 2)
    except (ValueError, IndexError, TypeError):
        raise _fail("arena networks are not consistent packed networks") from None
    node_start = net["node_start"]
    sizes = np.diff(node_start)
    if (sizes > 14 + MAX_NODES).any():
        raise _fail(f"arena networks have more than {MAX_NODES} hidden neurons")
    first = node_start[:-1]
    bias = net["bias"]
    if bias[(first[:, None] + np.arange(12)).ravel()].any():
        raise _fail("arena networks: an input neuron has a bias")
    if not (bias[(first[:, None] + 12 + np.arange(2)).ravel()] == exp.ea.output_bias).all():
        raise _fail("arena networks: an output's bias is not ea.output_bias")
    act = net["act"]
    inputs = (first[:, None] + np.arange(12)).ravel()
    computed = np.ones(act.shape[0], bool)
    computed[inputs] = False
    # a computed activation is clipped to [0, 1]; an input is a sensor value, in
    # [0, 1] up to the rounding of vision's sums
    _within(act[computed], 0.0, 1.0, "networks.act")
    _within(act[inputs], -SENSOR_SLACK, 1.0 + SENSOR_SLACK, "networks.act (inputs)")
    merged = MAX_LINKS if exp.ea.link_pairs == "parallel" else 1
    neuron_run = np.repeat(np.arange(n_nets) // per_arena, sizes)
    gene = np.array([lim.gene for lim in limits])[neuron_run]
    if not (np.abs(bias) <= gene).all():
        raise _fail("arena networks.bias holds a value no mutation can reach")
    run_gene = np.array([lim.gene for lim in limits])
    link_run = np.repeat(neuron_run, np.diff(net["row_start"]))
    if not (np.abs(net["link_w"]) <= merged * run_gene[link_run]).all():
        raise _fail("arena networks.link_w holds a value no mutation can reach")
    block = np.diff(net["w_start"])
    w_run = np.repeat(np.arange(n_nets) // per_arena, block)
    if not (np.abs(net["w"]) <= merged * run_gene[w_run]).all():
        raise _fail("arena networks.w holds a value no mutation can reach")


# -- robots ----------------------------------------------------------------------
def _genome_within(g, bound: float, what: str) -> None:
    for name, a in (("weight", g.link_weight), ("bias", g.node_bias)):
        if a.size and not (np.abs(a) <= bound).all():
            raise _fail(f"{what}: a {name} of {float(np.abs(a).max()):g} no mutation can "
                        f"reach by then (at most {bound:g})")


def _record_within(r, lim: Limits, what: str) -> None:
    own_lo, own_hi = lim.own
    ss_lo, ss_hi = lim.score_sum
    if not (-_slack(-own_lo) <= r.own_score <= _slack(own_hi)):
        raise _fail(f"{what}: own score {r.own_score:g} is not one an evaluation gives "
                    f"(at most {own_hi:g})")
    if not r.offspring_weight_sum <= _slack(lim.weight_sum):
        raise _fail(f"{what}: offspring weight sum {r.offspring_weight_sum:g} exceeds what "
                    f"{lim.evaluations} evaluations can add ({lim.weight_sum:g})")
    if not (-_slack(-ss_lo) <= r.offspring_score_sum <= _slack(ss_hi)):
        raise _fail(f"{what}: offspring score sum {r.offspring_score_sum:g} exceeds what "
                    f"{lim.evaluations} evaluations can add")


def _score_within(x: float | None, lim: Limits, what: str) -> None:
    if x is not None and not 0.0 <= x <= lim.points_per_evaluation:
        raise _fail(f"{what} {x:g} is not a score of one evaluation "
                    f"(0..{lim.points_per_evaluation})")


def check_robot(robot, fresh, lim: Limits, next_serials: Sequence[int], index: int,
                what: str) -> None:
    """A restored robot of any algorithm against a freshly built one of the same
    run (``fresh``: same settings, same generator stream) and the run's limits;
    ``next_serials``: every robot's of the run (an adopted genome's serial is
    one its sender gave)."""
    n_robots = len(next_serials)
    from swarmevo.algorithms.floors import FrozenRobot, RandomRobot
    from swarmevo.algorithms.island import Island
    from swarmevo.algorithms.medea import MedeaRobot
    from swarmevo.algorithms.mu1online import Mu1Online
    from swarmevo.algorithms.registry import name_of

    if type(robot) is not type(fresh):
        raise _fail(f"{what} is not a robot of this treatment's algorithm")
    st, ref = robot.state(), fresh.state()
    if st.params != ref.params:
        raise _fail(f"{what} has other settings than the experiment's")
    # a PCG64 stream's increment comes from its seed and never changes
    gen, gen0 = st.generator, ref.generator
    if gen.get("bit_generator") != gen0.get("bit_generator") or not isinstance(
            gen.get("state"), dict) or gen["state"].get("inc") != gen0["state"].get("inc"):
        raise _fail(f"{what}: its generator is not the stream of its seed")
    buffered, spare = gen.get("has_uint32"), gen.get("uinteger")
    if buffered not in (0, 1) or isinstance(spare, bool) or not isinstance(spare, int) or \
            not 0 <= spare < 1 << 32:
        raise _fail(f"{what}: its generator's buffered draw is not a 32-bit one")
    if isinstance(robot, Island):
        if st.evaluations != lim.evaluations or st.pending is not None:
            raise _fail(f"{what} has {st.evaluations} evaluations, the tick makes "
                        f"{lim.evaluations}")
        if st.migrations > lim.tick * max(n_robots - 1, 0):
            raise _fail(f"{what}: more immigrations than encounters possible")
        for k, (g, r, _) in enumerate(st.members):
            _genome_within(g, lim.gene, f"{what} member {k}")
            _record_within(r, lim, f"{what} member {k}")
        if st.last is not None:
            _score_within(st.last.score, lim, f"{what}: last score")
    elif isinstance(robot, Mu1Online):
        if st.evaluations != lim.evaluations or st.pending is not None:
            raise _fail(f"{what} has {st.evaluations} evaluations, the tick makes "
                        f"{lim.evaluations}")
        for k, (g, _, total, count, _) in enumerate(st.members):
            _genome_within(g, lim.gene, f"{what} member {k}")
            if not 0.0 <= total <= _slack(count * lim.points_per_evaluation):
                raise _fail(f"{what} member {k}: score sum {total:g} is not one of "
                            f"{count} evaluations")
    elif isinstance(robot, FrozenRobot | RandomRobot):
        if st.evaluations != lim.evaluations:
            raise _fail(f"{what} has {st.evaluations} evaluations, the tick makes "
                        f"{lim.evaluations}")
        if isinstance(robot, FrozenRobot) and (tuple(st.members) != tuple(ref.members)
                                               or st.records != ref.records):
            raise _fail(f"{what}: a frozen robot's genomes are not its starting ones")
        for k, g in enumerate(st.members):
            _genome_within(g, lim.gene, f"{what} member {k}")
        _score_within(st.last_score, lim, f"{what}: last score")
    elif isinstance(robot, MedeaRobot):
        if st.lifetimes != lim.evaluations or st.received:
            raise _fail(f"{what} has {st.lifetimes} lifetimes, the tick makes "
                        f"{lim.evaluations} (and nothing received between lifetimes)")
        if st.active is not None:
            _genome_within(st.active, lim.gene, f"{what} active genome")
        _score_within(st.last_score, lim, f"{what}: last score")
        # after a lifetime a robot adopted (and runs the genome, its sender's
        # serial its parent) or went inactive (nothing)
        adopted = st.adopted_from
        if (st.active is None) != (adopted is None) or (adopted is None) != (
                st.parent is None) or (adopted is not None and adopted[1] != st.parent):
            raise _fail(f"{what}: active genome, parent and adoption disagree")
        if adopted is not None and not (0 <= adopted[0] < n_robots and adopted[0] != index
                                        and -1 <= adopted[1] < next_serials[adopted[0]]):
            raise _fail(f"{what}: adopted from robot {adopted[0]} serial {adopted[1]}, not "
                        f"one another of the {n_robots} robots gave")
    elif name_of(robot) == "odneat":
        # every genome it holds came from the run's mutations (its own or a peer's)
        genomes = [m.genome for m in st.members] + [g for g, _ in st.tabu]
        if st.active is not None:
            genomes.append(st.active.genome)
        for k, g in enumerate(genomes):
            _genome_within(g, lim.gene, f"{what} genome {k}")


def robot_next_serial(robot) -> int:
    """The serial the robot gives next (every serial it gave is below it)."""
    return int(robot.state().next_serial)


# -- result rows and counters -------------------------------------------------------
def _col(rows: dict, k: str) -> np.ndarray:
    v = rows[k]
    return np.asarray(v) if v else np.zeros(0)


def _exact(got: np.ndarray, want: np.ndarray, what: str) -> None:
    if got.shape != want.shape or not np.array_equal(got, want):
        raise _fail(f"result rows {what} are not the ones the plan and the tick make")


def _rows_within(a: np.ndarray, lo: float, hi: float, what: str) -> None:
    if a.size and not bool(((a >= lo) & (a <= hi)).all()):
        raise _fail(f"result rows {what} hold a value outside [{lo:g}, {hi:g}]")


def check_rows(tables: dict, spec, exp, algorithm: str, lim: Limits, n_robots: int, mu: int,
               next_serials: Sequence[int], dispensed: int, window_dispensed: int) -> None:
    """One run's result rows so far (``_Rows.tables()`` of a checkpoint) against
    the plan: ``tick // window_ticks`` windows and ``evaluations x n_robots``
    evaluations with the bookkeeping columns the runner writes, the scores'
    sum the points dispensed, the windows' the window counter, gene-flow events
    numbered 0.. across both tables, robots, slots and serials in range."""
    from swarmevo.genome import NeuronLayout
    from swarmevo.io.schema import MAX_LINKS, MAX_NODES

    W, E, tick = exp.window_ticks, lim.period, lim.tick
    c = exp.arena_config
    n_w, n_e = tick // W, lim.evaluations
    w = tables["windows"]
    k = np.arange(n_w, dtype=np.int64)
    for name, want in (("window", k), ("tick_first", k * W), ("tick_last", (k + 1) * W - 1),
                       ("replicate", np.full(n_w, spec.replicate))):
        _exact(_col(w, name), want, f"windows.{name}")
    if any(t != spec.treatment for t in w["treatment"]):
        raise _fail("result rows windows.treatment are not the run's")
    perf = _col(w, "performance")
    _rows_within(perf, 0, points_in(W, c.charge_ticks, c.n_stations), "windows.performance")
    if int(perf.sum()) != window_dispensed:
        raise _fail("result rows windows.performance do not add up to the window counter")
    ev = tables["evaluations"]
    robots = np.tile(np.arange(n_robots, dtype=np.int64), n_e)
    for name, want in (("robot", robots),
                       ("tick", np.repeat(np.arange(n_e, dtype=np.int64) * E, n_robots)),
                       ("replicate", np.full(n_e * n_robots, spec.replicate))):
        _exact(_col(ev, name), want, f"evaluations.{name}")
    if any(t != spec.treatment for t in ev["treatment"]):
        raise _fail("result rows evaluations.treatment are not the run's")
    score = _col(ev, "score").astype(np.float64)
    _rows_within(score, 0, lim.points_per_evaluation, "evaluations.score")
    # MONEE's egg phase counts for no robot (docs/spec.md §3.6): its scores add up
    # to at most the points dispensed
    egg = algorithm == "monee" and exp.ea.monee.egg_ticks > 0
    total = int(score.sum())
    if (score != np.floor(score)).any() or (total > dispensed if egg else total != dispensed):
        raise _fail("result rows evaluations.score do not add up to the points dispensed")
    _rows_within(_col(ev, "hidden"), 0, MAX_NODES, "evaluations.hidden")
    _rows_within(_col(ev, "genome_size"), 0, MAX_NODES + MAX_LINKS, "evaluations.genome_size")
    _rows_within(_col(ev, "migrations"), 0, tick * max(n_robots - 1, 0),
                 "evaluations.migrations")
    sim = _col(ev, "mate_similarity").astype(np.float64)
    rec = _col(ev, "recombinant").astype(bool)
    # the paper's island and odNEAT have a mate's similarity exactly for a
    # recombinant (§3.9: the parents' similarity); the others never have one
    # (docs/spec.md §3.6-§3.8)
    mated = algorithm in ("paper", "odneat")
    if sim.size and ((np.isnan(sim) == rec).any() if mated else not np.isnan(sim).all()):
        raise _fail("result rows evaluations.mate_similarity disagree with recombinant")
    if algorithm in ("medea", "monee") and rec.any():
        raise _fail("result rows evaluations.recombinant: mEDEA/MONEE never recombine")
    _rows_within(sim[~np.isnan(sim)], 0.0, 1.0, "evaluations.mate_similarity")
    lin, mig = tables["lineage"], tables["migrations"]
    # an odNEAT robot's internal population may grow to population_size (spec §3.9)
    slots = exp.ea.odneat.population_size if algorithm == "odneat" else mu
    events = np.concatenate([_col(lin, "event"), _col(mig, "event")]).astype(np.int64)
    _exact(np.sort(events), np.arange(events.size, dtype=np.int64), "event numbers")
    nxt = np.asarray(next_serials, np.int64)
    id_space = NeuronLayout().id_space  # hidden ids lie below the inputs' and outputs'
    for name, rows in (("lineage", lin), ("migrations", mig)):
        n = len(rows["event"])
        _exact(_col(rows, "replicate"), np.full(n, spec.replicate), f"{name}.replicate")
        if any(t != spec.treatment for t in rows["treatment"]):
            raise _fail(f"result rows {name}.treatment are not the run's")
        _rows_within(_col(rows, "tick"), 0, tick - 1, f"{name}.tick")
        _rows_within(_col(rows, "slot"), -1, max(slots, 1) - 1, f"{name}.slot")
        for ids in rows["hidden_ids"]:
            if len(ids) > MAX_NODES or any(not 0 <= i < id_space for i in ids):
                raise _fail(f"result rows {name}.hidden_ids are not node ids")
    robot = _col(lin, "robot").astype(np.int64)
    _rows_within(robot, 0, n_robots - 1, "lineage.robot")
    if robot.size:
        _rows_within(_col(lin, "serial") - nxt[robot], -np.inf, -1, "lineage.serial")
        _rows_within(_col(lin, "serial"), -1, np.inf, "lineage.serial")
    for r, parents in zip(robot.tolist(), lin["parents"], strict=True):
        if len(parents) > 2 or any(not 0 <= p < nxt[r] for p in parents):
            raise _fail("result rows lineage.parents are not serials of the robot")
    for name in ("origin", "destination"):
        _rows_within(_col(mig, name), 0, n_robots - 1, f"migrations.{name}")
    if len(mig["event"]):
        o, d = _col(mig, "origin").astype(np.int64), _col(mig, "destination").astype(np.int64)
        _rows_within(_col(mig, "origin_serial") - nxt[o], -np.inf, -1,
                     "migrations.origin_serial")
        _rows_within(_col(mig, "origin_serial"), -1, np.inf, "migrations.origin_serial")
        _rows_within(_col(mig, "serial") - nxt[d], -np.inf, -1, "migrations.serial")
        _rows_within(_col(mig, "serial"), -1, np.inf, "migrations.serial")


def check_windows(window_start: Any, window_dispensed: Any, dispensed: np.ndarray, exp,
                  tick: int) -> tuple[int, np.ndarray]:
    """The window counters: the last window boundary at or before the tick, and
    per run the points dispensed by then (at most the points dispensed now, and
    no more below them than the stations can give since)."""
    start = _int(window_start, "window_start")
    W, c = exp.window_ticks, exp.arena_config
    if start != tick // W * W:
        raise _fail(f"window_start {start} is not the last window boundary before tick {tick}")
    wd = window_dispensed
    if not isinstance(wd, np.ndarray) or wd.dtype != np.int64 or wd.shape != dispensed.shape:
        raise _fail("window counters of the wrong shape or type")
    gap = dispensed - wd
    if (wd < 0).any() or (gap < 0).any() or (
            gap > points_in(tick - start, c.charge_ticks, c.n_stations)).any():
        raise _fail("window counters disagree with the points dispensed")
    return start, wd.copy()

