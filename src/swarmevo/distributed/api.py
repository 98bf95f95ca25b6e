"""Plain functions behind ``swarmevo arena-server``, ``swarmevo robot`` and ``swarmevo swarm``.

Keyword arguments only; the CLI layer (``cli.py``) maps options onto them.
Seeds (no global randomness): the arena server's arena is ``ArenaBatch(config,
[seed])``; a robot with ``seed=S`` draws its initial population from
``SeedSequence(S, spawn_key=(2,))`` and runs its island on
``SeedSequence(S, spawn_key=(1,))``; ``swarm(seed=S)`` gives the server ``S``
and robot ``k`` the seed :func:`robot_seed` ``(S, k)``.

``algorithm`` (docs/spec.md §3.8): ``"paper"`` (the island EA, the default),
``"mu1-online"``, ``"medea"`` or ``"monee"``; a baseline robot is
:func:`swarmevo.algorithms.make_robot`'s, from the same two streams.

Security (docs/wire-format.md, "Security"): both take ``key`` (this
member's key file) and ``swarm`` (the swarm file), or ``insecure=True``,
which is refused unless every address is loopback.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from swarmevo.algorithms.island import Island, IslandParams, random_population
from swarmevo.arena.config import ArenaConfig
from swarmevo.distributed.brain import (
    RobotBrain,
    checkpoint_tick,
    drop_orphan_rows,
    load_checkpoint,
)
from swarmevo.distributed.exchange import Endpoint, ImmigrationLimits
from swarmevo.distributed.security import check_address, resolve_security
from swarmevo.distributed.server import ArenaServer
from swarmevo.distributed.transport import ZmqTransport
from swarmevo.distributed.world import ArenaClient
from swarmevo.genome import MutationParams

__all__ = ["DEFAULT_ADDRESS", "arena_server", "baseline_settings", "island_params", "robot",
           "robot_seed", "robot_streams", "starting_island", "starting_robot"]

DEFAULT_ADDRESS = "tcp://127.0.0.1:5570"
log = logging.getLogger(__name__)


def robot_seed(seed: int, k: int) -> int:
    """Seed of robot ``k`` in ``swarm(seed=seed)``: 128 bits from a keyed SeedSequence."""
    state = np.random.SeedSequence(seed, spawn_key=(7, k)).generate_state(4, np.uint32)
    return int.from_bytes(state.astype("<u4").tobytes(), "little")


def robot_streams(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """(island stream, initial population stream) of a robot with ``seed``."""
    return (np.random.SeedSequence(seed, spawn_key=(1,)),
            np.random.SeedSequence(seed, spawn_key=(2,)))


def island_params(*, mu: int = 10, network: str = "H", structural: bool = True,
                  recombination: bool = True,
                  similarity_window: tuple[float, float] = (0.5, 0.98)) -> IslandParams:
    """docs/spec.md §3 defaults, with the treatment switches of docs/spec.md §5."""
    return IslandParams(mu=mu, recombination=recombination,
                        similarity_window=tuple(similarity_window),
                        mutation=MutationParams(structural=structural, network=network))


def arena_server(*, bind: str = DEFAULT_ADDRESS, seed: int = 0, ticks: int | None = None,
                 realtime: bool = False, rate: float = 50.0, robots: int | None = None,
                 wait_for: int | None = None, robot_timeout: float = 10.0,
                 lease: float = 3.0, ban_seconds: float = 5.0, arena: dict[str, Any] | None = None,
                 schedule: list | None = None, summary: str | Path | None = None,
                 key: str | Path | None = None, swarm: str | Path | None = None,
                 insecure: bool = False, stop_when=None, publish: str | None = None,
                 publish_rate: float = 60.0) -> dict[str, Any]:
    """Run the foraging arena for remote robots (see ``server.py``); returns its summary.

    ``bind`` is loopback by default; any other interface is an explicit choice.
    ``robots`` overrides ``ArenaConfig.n_robots``; ``arena`` holds other
    ArenaConfig fields (e.g. ``{"migration_grace": 500}``). ``stop_when``: a
    callable polled by the loop (a signal handler's flag); True ends the run
    cleanly (the robots are told to stop). ``publish``: an address for the
    read-only scene feed of ``swarmevo view --connect`` (``publish.py``), at
    most ``publish_rate`` scenes a second.
    """
    check_address(bind, "--bind", bind=True)
    # the scene feed is in the clear, so without keys it stays on loopback like --bind
    security = resolve_security(key=key, swarm=swarm, insecure=insecure, role="server",
                                addresses={"--bind": bind, "--publish": publish})
    fields = dict(arena or {})
    if robots is not None:
        fields["n_robots"] = robots
    server = ArenaServer(ArenaConfig(**fields), seed, schedule=schedule, bind=bind,
                         realtime=realtime, rate=rate, ticks=ticks, wait_for=wait_for,
                         robot_timeout=robot_timeout, lease=lease, ban_seconds=ban_seconds,
                         security=security, summary=summary, stop_when=stop_when,
                         publish=publish, publish_rate=publish_rate)
    return server.serve()


def starting_island(population: str | Path | None, seed: int | None, params: IslandParams,
                    index: int, hidden: int = 5) -> Island:
    """The island a robot starts from without a checkpoint; every mistake in
    the population file (wrong layout, empty or wrong-size island) is a
    one-line ValueError, so launchers can check it before starting anything."""
    if population is not None:
        from swarmevo.io import load_population

        pop = load_population(population, params.layout)
        if not pop.islands:
            raise ValueError(f"{population}: the population file has no islands")
        k = index % len(pop.islands)
        n = len(pop.genomes(k))
        if n != params.mu:
            raise ValueError(f"{population}: island {k} has {n} genomes, --mu is {params.mu}")
    return _island(population, None, seed, params, index, hidden)


def baseline_settings(*, mu: int = 10, similarity_window: tuple[float, float] = (0.5, 0.98),
                      hidden: int = 5, mu1_reevaluation: float = 0.2,
                      mu1_sigma_init: float = 1.0, monee_tournament: int = 2):
    """The experiment's ``EASettings`` a baseline robot is made from (the other
    keys at their defaults, as :func:`island_params` leaves them)."""
    from swarmevo.algorithms.settings import EASettings

    return EASettings(mu=mu, similarity_window=tuple(similarity_window), initial_hidden=hidden,
                      mu1_reevaluation=mu1_reevaluation, mu1_sigma_init=mu1_sigma_init,
                      monee_tournament=monee_tournament)


def starting_robot(algorithm: str, population: str | Path | None, seed: int | None,
                   params: IslandParams, index: int, hidden: int = 5,
                   checkpoint: Path | None = None, **settings: Any):
    """The robot of ``algorithm`` a robot process starts from: its ``checkpoint``
    if that exists, else :func:`starting_island` (the paper's) or
    ``make_robot``'s baseline from ``population`` (island ``index % islands``)
    or random genomes. Every mistake is a one-line ValueError (launchers check
    this before starting anything). ``settings``: :func:`baseline_settings`'s."""
    resume = checkpoint is not None and checkpoint.exists()
    if algorithm == "paper" and not resume:
        return starting_island(population, seed, params, index, hidden)
    from swarmevo.algorithms.registry import ALGORITHMS, make_robot

    # the robot processes know the encounters of these (brain.py); odNEAT runs in
    # the experiment runner only
    known = tuple(a for a in ALGORITHMS if a != "odneat")
    if algorithm not in known:
        raise ValueError(f"--algorithm must be one of {', '.join(known)}, got "
                         f"{str(algorithm)[:40]!r}")
    if resume:
        log.info("resuming from checkpoint %s", checkpoint)
        return load_checkpoint(checkpoint, params, algorithm)
    isl_ss, pop_ss = robot_streams(seed) if seed is not None else (
        np.random.SeedSequence(), np.random.SeedSequence())
    ea = baseline_settings(mu=params.mu, similarity_window=params.similarity_window,
                           hidden=hidden, **settings)
    start = None
    if population is not None:
        from swarmevo.io import load_population

        pop = load_population(population, params.layout)
        if not pop.islands:
            raise ValueError(f"{population}: the population file has no islands")
        k = index % len(pop.islands)
        start = (pop.genomes(k), pop.records(k))
    m = params.mutation
    return make_robot(algorithm, ea, m.network, m.structural, params.recombination,
                      np.random.default_rng(pop_ss), np.random.default_rng(isl_ss), start)


def _island(population: str | Path | None, checkpoint: Path | None, seed: int | None,
            params: IslandParams, index: int, hidden: int) -> Island:
    if checkpoint is not None and checkpoint.exists():
        log.info("resuming from checkpoint %s", checkpoint)
        return load_checkpoint(checkpoint, params)
    isl_ss, pop_ss = robot_streams(seed) if seed is not None else (
        np.random.SeedSequence(), np.random.SeedSequence())
    if population is not None:
        from swarmevo.io import load_population

        pop = load_population(population, params.layout)
        k = index % len(pop.islands)  # docs/spec.md §5: robot i starts from island i
        return Island(pop.genomes(k), params, isl_ss, pop.records(k))
    return Island(random_population(params, np.random.default_rng(pop_ss), hidden), params,
                  isl_ss)


def robot(*, connect: str = DEFAULT_ADDRESS, population: str | Path | None = None,
          seed: int | None = None, checkpoint: str | Path | None = None,
          log_path: str | Path | None = None, eval_ticks: int = 2500, mu: int = 10,
          network: str = "H", structural: bool = True, recombination: bool = True,
          similarity_window: tuple[float, float] = (0.5, 0.98), hidden: int = 5,
          migrate_bind: str = "tcp://127.0.0.1:0", migrate_advertise: str | None = None,
          exchange_timeout: float = 2.0, idle_timeout: float = 30.0,
          reconnect_timeout: float = 60.0, slot: int = -1, max_ticks: int | None = None,
          max_growth: float = 4.0, key: str | Path | None = None,
          swarm: str | Path | None = None, insecure: bool = False,
          stop_when=None, algorithm: str = "paper", mu1_reevaluation: float = 0.2,
          mu1_sigma_init: float = 1.0, monee_tournament: int = 2) -> dict[str, Any]:
    """One robot brain against the arena server at ``connect``; returns a summary.

    Starts from ``checkpoint`` if that file exists, else from ``population``
    (island ``robot index % islands``), else from random genomes drawn from
    ``seed``. ``seed=None`` takes fresh OS entropy (not reproducible).
    ``slot``: the robot index to ask the world for (-1: any free one).
    If the server goes away the robot keeps asking to rejoin (with backoff)
    for ``reconnect_timeout`` seconds after ``idle_timeout`` seconds of
    silence; a restarted server gets it back from its last checkpoint.
    Immigrants larger than ``max_growth`` times our largest member, or with a
    record no robot can earn, are refused (``ImmigrationLimits``).
    ``stop_when``: polled; True ends the robot cleanly (checkpoint written).
    ``algorithm``: the on-board algorithm (module docstring); its checkpoint
    must be of the same one. ``mu1_reevaluation``, ``mu1_sigma_init`` and
    ``monee_tournament``: the baselines' ``[ea]`` keys (docs/spec.md §3.8).
    """
    check_address(connect, "--connect", bind=False)
    check_address(migrate_bind, "--migrate-bind", bind=True)
    addresses = {"--connect": connect, "--migrate-bind": migrate_bind}
    if migrate_advertise is not None:
        addresses["--migrate-advertise"] = migrate_advertise
    security = resolve_security(key=key, swarm=swarm, insecure=insecure, role="robot",
                                addresses=addresses)
    params = island_params(mu=mu, network=network, structural=structural,
                           recombination=recombination, similarity_window=similarity_window)
    ckpt = None if checkpoint is None else Path(checkpoint)
    resume = ckpt is not None and ckpt.exists()
    settings = {"mu1_reevaluation": mu1_reevaluation, "mu1_sigma_init": mu1_sigma_init,
                "monee_tournament": monee_tournament}
    if algorithm != "paper" or not resume:  # check the population file before we join anything
        starting_robot(algorithm, population, seed, params, max(slot, 0), hidden, ckpt,
                       **settings)
    transport = ZmqTransport(migrate_bind, advertise=migrate_advertise, security=security)
    try:
        world = ArenaClient(connect, slot=slot, idle_timeout=idle_timeout,
                            reconnect_timeout=reconnect_timeout, security=security,
                            stop_when=stop_when)
    except BaseException:
        transport.close()
        raise
    try:
        index = world.connect(transport.address)
        if algorithm == "paper":
            island = _island(population, ckpt, seed, params, index, hidden)
        else:
            island = starting_robot(algorithm, population, seed, params, index, hidden, ckpt,
                                    **settings)
        # the most a robot can earn in one period, or our own starting records
        # if they claim more (a population from runs with longer periods)
        own = max([max(r.own_score, r.fitness) for r in island.records], default=0.0)
        max_score = max(float(world.max_rate or 0.0) * eval_ticks + 1.0, own)
        endpoint = Endpoint(island, transport, timeout=exchange_timeout,
                            immigration=ImmigrationLimits(max_growth=max_growth,
                                                          max_score=max_score))
        log.info("robot %d at %s (migration %s)%s", index, connect, transport.address,
                 " without authentication" if security.insecure else f" as {security.key.name}")
        resume_tick = checkpoint_tick(ckpt) if resume else 0
        if resume and log_path is not None:
            drop_orphan_rows(log_path, resume_tick)  # a kill between row and checkpoint
        brain = RobotBrain(world, island, endpoint, eval_ticks=eval_ticks, checkpoint=ckpt,
                           log_path=log_path, robot=index, resume_tick=resume_tick)
        summary = brain.run(max_ticks, stop_when)
        if ckpt is not None:
            from swarmevo.distributed.brain import save_checkpoint

            save_checkpoint(ckpt, brain.island, brain.last_tick)
        return summary
    finally:
        world.close()
        transport.close()
