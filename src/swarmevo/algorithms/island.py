"""The island: one robot's (mu + 1) online evolutionary algorithm (docs/spec.md §3).

An island is self-contained: its population, fitness records, its own
``numpy.random.Generator`` and per-island member serial numbers. It needs no
global innovation database or id counter, so an island in another process or
on a real robot behaves the same (docs/spec.md §3, last paragraph).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmevo.algorithms.base import (
    FitnessRecord,
    OffspringInfo,
    count,
    finite,
    generator_from_state,
    random_genome,
)
from swarmevo.genome import Genome, MutationParams, NeuronLayout, mutate, recombine, similarity

__all__ = ["Emigrant", "FitnessRecord", "Island", "IslandParams", "IslandState", "OffspringInfo",
           "PendingOffspring", "random_genome", "random_population", "shared_hidden_ids"]


#: The largest population an island accepts (docs/spec.md §4.9).
MAX_MU = 10_000
#: ``mate_similarity = "per_genome"``: the point mutation of a desired mate
#: similarity is U(-DESIRED_STEP, DESIRED_STEP) (docs/spec.md §6.3)
DESIRED_STEP = 0.05


@dataclass(frozen=True)
class IslandParams:
    """Settings of one island (docs/spec.md §3). ``similarity_window`` is inclusive."""

    mu: int = 10
    recombination: bool = True
    similarity_window: tuple[float, float] = (0.5, 0.98)
    own_weight: float = 2.0
    clone_weight: float = 1.0
    recombinant_weight: float = 0.5
    mutation: MutationParams = field(default_factory=MutationParams)
    layout: NeuronLayout = field(default_factory=NeuronLayout)
    #: survivor selection when the offspring's score equals the lowest fitness:
    #: "discard" the offspring or "replace" that member (docs/spec.md §3, §6)
    survivor_ties: str = "discard"
    #: "window": every parent takes its mates from ``similarity_window``;
    #: "per_genome": each genome carries a desired mate similarity m, starting at the
    #: window's centre, and takes its mates from [m - h, m + h], h the window's
    #: half width (docs/spec.md §6.3)
    mate_similarity: str = "window"

    def __post_init__(self) -> None:
        if int(self.mu) != self.mu or not 1 <= self.mu <= MAX_MU:
            raise ValueError(f"IslandParams.mu must be an integer in [1, {MAX_MU}]")
        object.__setattr__(self, "mu", int(self.mu))  # 3.0 -> 3
        lo, hi = self.similarity_window
        object.__setattr__(self, "similarity_window", (float(lo), float(hi)))
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError("IslandParams.similarity_window must be 0 <= low <= high <= 1")
        if not self.own_weight > 0:
            raise ValueError("IslandParams.own_weight must be > 0")
        if not (self.clone_weight >= 0 and self.recombinant_weight >= 0):
            raise ValueError("IslandParams offspring weights must be >= 0")
        if self.survivor_ties not in ("discard", "replace"):
            raise ValueError("IslandParams.survivor_ties must be 'discard' or 'replace'")
        if self.mate_similarity not in ("window", "per_genome"):
            raise ValueError("IslandParams.mate_similarity must be 'window' or 'per_genome'")

    @property
    def per_genome(self) -> bool:
        """Whether every member carries its own desired mate similarity."""
        return self.mate_similarity == "per_genome"

    @property
    def initial_desired(self) -> float:
        """A new genome's desired mate similarity: the window's centre (0.74)."""
        lo, hi = self.similarity_window
        return (lo + hi) / 2

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["similarity_window"] = list(self.similarity_window)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IslandParams:
        d = dict(d)
        d["similarity_window"] = tuple(d["similarity_window"])
        d["mutation"] = MutationParams(**d["mutation"])
        d["layout"] = NeuronLayout(**d["layout"])
        return cls(**d)


@dataclass(frozen=True)
class Emigrant:
    """The sending half of a migration: a member, its record and which slot it held.

    ``serial`` names the member in its island (serials are per island and never
    reused), so ``Island.immigrate`` can tell whether the slot changed since.
    """

    genome: Genome
    record: FitnessRecord
    slot: int
    serial: int
    #: its desired mate similarity (``mate_similarity = "per_genome"``), else None
    desired: float | None = None


@dataclass(frozen=True)
class _Pending:
    genome: Genome
    parent_serials: tuple[int, ...]
    weight: float
    info: OffspringInfo
    desired: float | None = None


def _desired_value(value: float, what: str) -> float:
    value = finite(value, what)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{what} must be in [0, 1], got {value!r}")
    return value


def random_population(params: IslandParams, rng: np.random.Generator,
                      hidden: int = 5, hidden_ids=None) -> list[Genome]:
    """``mu`` random initial genomes (docs/spec.md §1.5) for ``params``'s network type,
    drawn one after another from ``rng``; ``hidden_ids``: the ids every H genome
    uses (``initial_hidden_ids = "shared"``, docs/spec.md §6.3), else each draws its own."""
    return [random_genome(params.mutation, params.layout, rng, hidden, hidden_ids)
            for _ in range(params.mu)]


def shared_hidden_ids(params: IslandParams, rng: np.random.Generator,
                      hidden: int = 5) -> np.ndarray:
    """One set of ``hidden`` distinct hidden ids for all random genomes of a run
    (``initial_hidden_ids = "shared"``, docs/spec.md §6.3): ``rng.choice(id_space,
    hidden, replace=False)``, the draw :meth:`Genome.random` makes per genome."""
    return rng.choice(params.layout.id_space, size=hidden, replace=False).astype(np.int64)


class Island:
    """A population of ``mu`` genomes with fitness records and one active genome (docs/spec.md §3).

    ``rng`` is a Generator, a SeedSequence or an int (turned into a Generator
    with ``numpy.random.default_rng``). Initial members without ``records`` get
    ``FitnessRecord(own_score=0.0)`` and no offspring (our choice; docs/spec.md §3 is
    silent): an untested member counts as having scored nothing.

    Cycle: ``genome = island.next_offspring()``, the caller evaluates it,
    ``island.report(score)``. Migration: ``ticket = island.emigrant()``, send
    ``ticket.genome`` and ``ticket.record``, then ``island.immigrate(genome,
    record, ticket)`` with what came back.

    With ``params.mate_similarity = "per_genome"`` every member carries a desired
    mate similarity (``desired``: one per member, default the window's centre;
    ignored with ``"window"``), inherited by its offspring and sent with it when
    it migrates (docs/spec.md §6.3).
    """

    def __init__(
        self,
        population: Sequence[Genome],
        params: IslandParams,
        rng: np.random.Generator | np.random.SeedSequence | int,
        records: Sequence[FitnessRecord] | None = None,
        desired: Sequence[float] | None = None,
    ) -> None:
        if rng is None or not isinstance(rng, (np.random.Generator, np.random.SeedSequence,
                                               int, np.integer)):
            raise TypeError("rng must be a numpy Generator, SeedSequence or int")
        self._params = params
        self._rng = np.random.default_rng(rng)
        genomes = list(population)
        if len(genomes) != params.mu:
            raise ValueError(f"population has {len(genomes)} genomes, IslandParams.mu is {params.mu}")
        for i, g in enumerate(genomes):
            if not isinstance(g, Genome):
                raise TypeError(f"population member {i} is not a Genome")
        if records is None:
            records = [FitnessRecord(0.0)] * params.mu
        records = list(records)
        if len(records) != params.mu or not all(isinstance(r, FitnessRecord) for r in records):
            raise ValueError(f"records must be {params.mu} FitnessRecord values")
        self._genomes = genomes
        self._records = records
        self._desired: list[float] | None = None
        if params.per_genome:
            if desired is None:
                desired = [params.initial_desired] * params.mu
            desired = [_desired_value(m, "desired mate similarity") for m in desired]
            if len(desired) != params.mu:
                raise ValueError(f"desired must be {params.mu} values")
            self._desired = desired
        self._serials = list(range(params.mu))
        self._next_serial = params.mu
        self._pending: _Pending | None = None
        self._last: OffspringInfo | None = None
        self._migrations = 0
        self._evaluations = 0

    @classmethod
    def random(cls, params: IslandParams, rng, hidden: int = 5) -> Island:
        """An island of :func:`random_population` drawn from ``rng``, which the
        island then goes on using."""
        gen = np.random.default_rng(rng)
        return cls(random_population(params, gen, hidden), params, gen)

    # -- read access ---------------------------------------------------------
    @property
    def params(self) -> IslandParams:
        return self._params

    @property
    def generator(self) -> np.random.Generator:
        return self._rng

    @property
    def population(self) -> tuple[Genome, ...]:
        return tuple(self._genomes)

    @property
    def records(self) -> tuple[FitnessRecord, ...]:
        return tuple(self._records)

    @property
    def desired(self) -> tuple[float, ...] | None:
        """Each member's desired mate similarity, aligned with ``population``
        (``mate_similarity = "per_genome"``), else None."""
        return None if self._desired is None else tuple(self._desired)

    @property
    def fitness(self) -> tuple[float, ...]:
        """Formula 2 for every member, aligned with ``population``."""
        w = self._params.own_weight
        return tuple(r.fitness_with(w) for r in self._records)

    @property
    def active(self) -> Genome | None:
        """The offspring under evaluation, or None between ``report`` and ``next_offspring``."""
        return None if self._pending is None else self._pending.genome

    @property
    def last_offspring(self) -> OffspringInfo | None:
        """The pending offspring's info, or the last reported one's (with score, replaced)."""
        return self._pending.info if self._pending is not None else self._last

    @property
    def serials(self) -> tuple[int, ...]:
        """Each member's serial, aligned with ``population``: per island, never reused;
        a member that enters (offspring or immigrant) gets the next one."""
        return tuple(self._serials)

    @property
    def active_parents(self) -> tuple[int, ...] | None:
        """The serials of the active offspring's parents (the selected parent first,
        then the mate), or None when no offspring is active."""
        return None if self._pending is None else self._pending.parent_serials

    @property
    def migrations(self) -> int:
        """Completed immigrations into this island."""
        return self._migrations

    @property
    def evaluations(self) -> int:
        """Offspring reported so far."""
        return self._evaluations

    # -- the cycle -----------------------------------------------------------
    def next_offspring(self) -> Genome:
        """Parent selection, mate selection, recombination or cloning, mutation (docs/spec.md §3 1-3).

        Draws from the island's generator, in order: the parent index
        (``integers(mu)``); if recombination is on and some other member has
        similarity to the parent inside the window, the mate's position among
        those candidates (``integers(n_candidates)``, candidates in index order);
        the recombination's draws; the mutation's draws. With ``mate_similarity
        = "per_genome"`` the window is [m - h, m + h] around the parent's m, and
        last the offspring's m (the parent's) is point-mutated: ``random()`` <
        point_rate, then ``uniform(-DESIRED_STEP, DESIRED_STEP)``, clipped to [0, 1].
        """
        if self._pending is not None:
            raise RuntimeError("an offspring is already active: report() its score first")
        p, rng = self._params, self._rng
        i = int(rng.integers(p.mu))
        parent = self._genomes[i]
        mate, mate_sim = None, None
        if p.recombination:
            lo, hi = p.similarity_window
            if self._desired is not None:
                half = (hi - lo) / 2
                lo, hi = self._desired[i] - half, self._desired[i] + half
            cands = [(j, s) for j, g in enumerate(self._genomes) if j != i
                     for s in (similarity(parent, g),) if lo <= s <= hi]
            if cands:
                mate, mate_sim = cands[int(rng.integers(len(cands)))]
        if mate is None:
            child, weight, serials = parent, p.clone_weight, (self._serials[i],)
        else:
            child = recombine(parent, self._genomes[mate], rng)
            weight, serials = p.recombinant_weight, (self._serials[i], self._serials[mate])
        child = mutate(child, rng, p.mutation, p.layout)
        desired = None
        if self._desired is not None:
            desired = self._desired[i]
            if rng.random() < p.mutation.point_rate:
                desired = min(1.0, max(0.0, desired + rng.uniform(-DESIRED_STEP, DESIRED_STEP)))
        info = OffspringInfo(mate is not None, mate_sim, i, mate)
        self._pending = _Pending(child, serials, weight, info, desired)
        return child

    def report(self, score: float) -> int | None:
        """Formula 2 update of the parents, then survivor selection (docs/spec.md §3 4-5).

        Parents still in the population (same serial) add ``(w, w * score)`` to
        their records: ``w = clone_weight`` for a clone, ``recombinant_weight``
        for each parent of a recombinant; a parent replaced meanwhile (by
        migration) is not updated. Then, if ``score`` exceeds the lowest fitness,
        the offspring with ``FitnessRecord(score)`` replaces that member; if
        several share the lowest fitness, the lowest index is replaced (ours).
        A tie with the lowest fitness discards (``survivor_ties = "replace"``: replaces).
        Returns the replaced index or None.
        """
        if self._pending is None:
            raise RuntimeError("no active offspring: call next_offspring() first")
        score = finite(score, "score")
        pending = self._pending
        for serial in pending.parent_serials:
            if serial in self._serials:
                k = self._serials.index(serial)
                self._records[k] = self._records[k].with_offspring(pending.weight, score)
        fitness = self.fitness
        lowest = min(fitness)
        replaced = None
        if score > lowest or (score == lowest and self._params.survivor_ties == "replace"):
            replaced = fitness.index(lowest)
            self._put(replaced, pending.genome, FitnessRecord(score), pending.desired)
        self._last = dataclasses.replace(pending.info, score=score, replaced=replaced)
        self._pending = None
        self._evaluations += 1
        return replaced

    def _put(self, slot: int, genome: Genome, record: FitnessRecord,
             desired: float | None = None) -> None:
        self._genomes[slot] = genome
        self._records[slot] = record
        if self._desired is not None:
            self._desired[slot] = self._params.initial_desired if desired is None else desired
        self._serials[slot] = self._next_serial
        self._next_serial += 1

    # -- migration -----------------------------------------------------------
    def emigrant(self) -> Emigrant:
        """Choose the member to send: uniform over the population (``integers(mu)``).

        The island is unchanged until ``immigrate``; if the exchange never
        completes, simply do not call it. The active genome is never sent.
        """
        slot = int(self._rng.integers(self._params.mu))
        return Emigrant(self._genomes[slot], self._records[slot], slot, self._serials[slot],
                        None if self._desired is None else self._desired[slot])

    def immigrate(self, genome: Genome, record: FitnessRecord, ticket: Emigrant,
                  desired: float | None = None) -> bool:
        """Put the received member in the place of the one sent (docs/spec.md §3, migration).

        ``desired``: the immigrant's desired mate similarity (``mate_similarity =
        "per_genome"``); an immigrant that comes without one (a sender that keeps
        none) starts at the window's centre, as a new genome does.

        Returns True if it took the place. A stale ticket (the sent member was
        replaced since, by survivor selection or another immigration) finds its
        place already taken: the immigrant is dropped and False returned, so no
        member that was never sent is lost and the size stays ``mu`` (ours).
        """
        if not isinstance(genome, Genome) or not isinstance(record, FitnessRecord):
            raise TypeError("immigrate needs a Genome and a FitnessRecord")
        if not 0 <= ticket.slot < self._params.mu:
            raise ValueError(f"ticket slot {ticket.slot} is not a slot of this island")
        if self._serials[ticket.slot] != ticket.serial:
            return False
        if desired is not None:
            desired = _desired_value(desired, "immigrant's desired mate similarity")
        self._put(ticket.slot, genome, record, desired)
        self._migrations += 1
        return True

    # -- checkpoints ---------------------------------------------------------
    def state(self) -> IslandState:
        """Everything the island is, generator state and pending offspring included.

        ``Island.from_state(island.state())`` continues bit-identically. The
        file form (format ``swarmevo-island``) is :func:`swarmevo.io.island_state_to_dict`;
        this module knows no file format.
        """
        pending = self._pending
        return IslandState(
            params=self._params,
            members=tuple(zip(self._genomes, self._records, self._serials, strict=True)),
            next_serial=self._next_serial,
            generator=self._rng.bit_generator.state,
            pending=None if pending is None else PendingOffspring(
                pending.genome, pending.parent_serials, pending.weight, pending.info,
                pending.desired),
            last=self._last, migrations=self._migrations, evaluations=self._evaluations,
            desired=self.desired)

    @classmethod
    def from_state(cls, state: IslandState) -> Island:
        """Inverse of :meth:`state`; raises ``ValueError``/``TypeError`` for an
        inconsistent state (the codec turns them into its own error)."""
        members = list(state.members)
        island = cls([m[0] for m in members], state.params, 0, [m[1] for m in members],
                     state.desired)
        serials = [count(m[2], "member serial") for m in members]
        next_serial = count(state.next_serial, "next_serial")
        if len(set(serials)) != len(serials) or max(serials) >= next_serial:
            raise ValueError("member serials are not unique or not below next_serial")
        island._serials = serials
        island._next_serial = next_serial
        island._rng = generator_from_state(state.generator)
        pend = state.pending
        if pend is not None:
            if not isinstance(pend.genome, Genome) or not isinstance(pend.info, OffspringInfo):
                raise TypeError("pending offspring needs a Genome and an OffspringInfo")
            desired = pend.desired
            if island._desired is not None:
                desired = _desired_value(state.params.initial_desired if desired is None
                                         else desired, "pending desired mate similarity")
            island._pending = _Pending(pend.genome,
                                       tuple(count(s, "parent serial") for s in pend.parent_serials),
                                       finite(pend.weight, "pending weight"), pend.info,
                                       desired if island._desired is not None else None)
        if state.last is not None and not isinstance(state.last, OffspringInfo):
            raise TypeError("last offspring is not an OffspringInfo")
        island._last = state.last
        island._migrations = count(state.migrations, "migrations")
        island._evaluations = count(state.evaluations, "evaluations")
        _check_reachable(island.state())
        return island


def _check_reachable(st: IslandState) -> None:
    """Raise ValueError unless ``st`` is a state an island can reach (a state read
    from data is hostile input): serials below the next serial and no more of them
    than the members that ever entered, slots in range, the pending offspring's
    parents serials of this island and its weight one of the settings'."""
    p = st.params
    if st.next_serial > p.mu + st.evaluations + st.migrations:
        raise ValueError(f"next_serial {st.next_serial} is more than mu + evaluations "
                         "+ migrations (one serial per member that entered)")
    infos = [i for i in (st.last, None if st.pending is None else st.pending.info) if i]
    for info in infos:
        for name in ("parent", "mate", "replaced"):
            v = getattr(info, name)
            if v is not None and not 0 <= v < p.mu:
                raise ValueError(f"offspring info {name} {v} is not a slot (0..{p.mu - 1})")
        s = info.mate_similarity
        if s is not None and not 0.0 <= s <= 1.0:
            raise ValueError(f"mate similarity {s:g} is outside [0, 1]")
    if st.pending is not None:
        pend = st.pending
        if not 1 <= len(pend.parent_serials) <= 2 or any(
                s >= st.next_serial for s in pend.parent_serials):
            raise ValueError("pending offspring's parents are not serials of this island")
        if pend.weight not in (p.clone_weight, p.recombinant_weight):
            raise ValueError(f"pending offspring's weight {pend.weight:g} is neither "
                             "clone_weight nor recombinant_weight")


@dataclass(frozen=True)
class PendingOffspring:
    """The offspring under evaluation: its genome, its parents' serials, its
    weight in Formula 2 and its info (part of :class:`IslandState`)."""

    genome: Genome
    parent_serials: tuple[int, ...]
    weight: float
    info: OffspringInfo
    desired: float | None = None


@dataclass(frozen=True)
class IslandState:
    """An island as plain values (:meth:`Island.state`): ``members`` are
    ``(genome, record, serial)``; ``generator`` is ``bit_generator.state``;
    ``desired``: the members' desired mate similarities, or None."""

    params: IslandParams
    members: tuple[tuple[Genome, FitnessRecord, int], ...]
    next_serial: int
    generator: dict[str, Any]
    pending: PendingOffspring | None
    last: OffspringInfo | None
    migrations: int
    evaluations: int
    desired: tuple[float, ...] | None = None
