"""odNEAT on one robot (docs/spec.md §3.9; a benchmark algorithm beyond the paper).

Silva, Urbano, Correia & Christensen 2015, "odNEAT: an algorithm for
decentralised online evolution of robotic controllers", Evolutionary
Computation 23(3): each robot keeps an internal population of genomes grouped
into species, a tabu list of recently failed genomes, and a virtual energy
level that rises with the task's reward and falls with time. A controller
runs until its energy reaches 0 (after a maturation period in which it is
never replaced); its fitness is its average energy level; then a new
controller is bred from the population (a species chosen by average adjusted
fitness, parents by tournament within it, recombination and mutation), and it
must differ from every genome in the tabu list. At an encounter robots offer
their best genome, which the other accepts if it is not in its tabu list and
fitter than its worst member (or its population is not full).

On swarmevo's genome (ours): random neuron ids in place of NEAT's innovation
numbers, and our similarity (docs/spec.md §1.2) in place of NEAT's
compatibility distance: a genome joins the first species whose representative
(its member in the lowest slot) has similarity at least ``compatibility``;
recombination and mutation are docs/spec.md §1.3-§1.4. The runner's lifetime
is a whole number of evaluation periods, so the energy is updated once per
period, from the period's points: ``energy = clip(energy + energy_per_point *
score - energy_cost * period_ticks, 0, max_energy)``, sampled after each
period for the fitness; a controller whose energy is 0 at the end of a period,
and that has run at least ``maturation`` ticks, ends there.

The calling pattern is the others' (:class:`swarmevo.algorithms.base.OnBoardAlgorithm`):
``genome = robot.next_offspring()`` (the same controller again until its
lifetime ends), one evaluation period, ``robot.report(score)``; at an
encounter ``robot.offer()`` and the other's ``accept(genome, fitness)``.
"""

from __future__ import annotations

import dataclasses
import math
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
)
from swarmevo.genome import Genome, MutationParams, NeuronLayout, mutate, recombine, similarity

__all__ = ["ActiveController", "Offer", "OdneatMember", "OdneatParams", "OdneatRobot",
           "OdneatState", "value_distance"]

#: The largest internal population and tabu list a robot accepts (docs/spec.md §4.9).
MAX_POPULATION = 10_000


@dataclass(frozen=True)
class OdneatParams:
    """Settings of odNEAT (docs/spec.md §3.9; every default's source is named there)."""

    population_size: int = 20
    compatibility: float = 0.5
    tournament: int = 2
    tabu_size: int = 10
    tabu_timeout: int = 15
    tabu_similarity: float = 0.98
    tabu_value_distance: float = 0.05
    initial_energy: float = 100.0
    max_energy: float = 200.0
    energy_per_point: float = 10.0
    energy_cost: float = 0.02
    maturation: int = 5000
    period_ticks: int = 2500
    recombination: bool = True
    max_redraws: int = 10
    mutation: MutationParams = field(default_factory=MutationParams)
    layout: NeuronLayout = field(default_factory=NeuronLayout)

    def __post_init__(self) -> None:
        for name, lo, hi in (("population_size", 1, MAX_POPULATION), ("tournament", 1, 1000),
                             ("tabu_size", 0, MAX_POPULATION), ("tabu_timeout", 1, 10**9),
                             ("maturation", 0, 10**12), ("period_ticks", 1, 10**9),
                             ("max_redraws", 0, 1000)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"OdneatParams.{name} must be an integer in [{lo}, {hi}]")
        for name in ("compatibility", "tabu_similarity"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"OdneatParams.{name} must lie in [0, 1]")
        if not 0.0 <= self.tabu_value_distance < math.inf:
            raise ValueError("OdneatParams.tabu_value_distance must be a finite number >= 0")
        if not 0.0 < self.max_energy < math.inf:
            raise ValueError("OdneatParams.max_energy must be a finite number > 0")
        if not 0.0 < self.initial_energy <= self.max_energy:
            raise ValueError("OdneatParams.initial_energy must be > 0 and at most max_energy")
        for name in ("energy_per_point", "energy_cost"):
            if not 0.0 <= getattr(self, name) < math.inf:
                raise ValueError(f"OdneatParams.{name} must be a finite number >= 0")
        if not isinstance(self.recombination, bool):
            raise ValueError("OdneatParams.recombination must be a bool")

    def earliest_end(self) -> int | None:
        """The fewest ticks after which a controller's energy can be 0 (no point in
        any period); None when it never falls (``energy_cost`` 0)."""
        step = self.energy_cost * self.period_ticks
        if step <= 0.0:
            return None
        periods = math.ceil(self.initial_energy / step)
        if periods <= 100_000:  # report()'s float arithmetic with no points, period by period
            energy, periods = self.initial_energy, 0
            while energy > 0.0:
                energy, periods = max(energy - step, 0.0), periods + 1
        return periods * self.period_ticks

    def effective_maturation(self) -> int | None:
        """The age from which a lifetime may end: ``maturation`` rounded up to whole
        periods (the energy is checked once a period) and no earlier than
        :meth:`earliest_end`; two settings with the same value run the same
        lifetimes. None: no lifetime ever ends."""
        end = self.earliest_end()
        if end is None:
            return None
        return max(-(-self.maturation // self.period_ticks) * self.period_ticks, end)


@dataclass(frozen=True)
class OdneatMember:
    """A member of the internal population: its genome, fitness (average energy
    level over its lifetime, or as received), serial and species."""

    genome: Genome
    fitness: float
    serial: int
    species: int


@dataclass(frozen=True)
class ActiveController:
    """The controller driving the robot: its genome, its parents' serials, what
    is known of its making, its energy, age (ticks), and the energy samples so far."""

    genome: Genome
    parent_serials: tuple[int, ...]
    info: OffspringInfo
    energy: float
    age: int = 0
    energy_sum: float = 0.0
    samples: int = 0


@dataclass(frozen=True)
class Offer:
    """What a robot offers at an encounter: its fittest member, its fitness and serial."""

    genome: Genome
    fitness: float
    serial: int


@dataclass(frozen=True)
class OdneatState:
    """A robot as plain values (:meth:`OdneatRobot.state`); ``tabu`` holds
    ``(genome, lifetimes left)`` oldest first; ``generator`` is ``bit_generator.state``."""

    params: OdneatParams
    members: tuple[OdneatMember, ...]
    next_serial: int
    next_species: int
    tabu: tuple[tuple[Genome, int], ...]
    active: ActiveController | None
    last: OffspringInfo | None
    lifetime_ended: bool
    generator: dict[str, Any]
    migrations: int
    evaluations: int
    lifetimes: int


def value_distance(a: Genome, b: Genome) -> float:
    """Mean absolute difference of the values (bias, weight) of the similar gene
    pairs of ``a`` and ``b`` (docs/spec.md §1.2's pairs); ``inf`` when none pair."""
    nodes = dict(zip(b.node_ids.tolist(), b.node_bias.tolist(), strict=True))
    links: dict[tuple[int, int], float] = {}
    for s, d, w in zip(b.link_src.tolist(), b.link_dst.tolist(), b.link_weight.tolist(),
                       strict=True):
        links.setdefault((s, d), w)
    total, n = 0.0, 0
    for i, v in zip(a.node_ids.tolist(), a.node_bias.tolist(), strict=True):
        if i in nodes:
            total += abs(v - nodes[i])
            n += 1
    for s, d, w in zip(a.link_src.tolist(), a.link_dst.tolist(), a.link_weight.tolist(),
                       strict=True):
        if (s, d) in links:
            total += abs(w - links[(s, d)])
            n += 1
    return total / n if n else math.inf


class OdneatRobot:
    """One robot's odNEAT (docs/spec.md §3.9): internal population with species,
    tabu list, the active controller and its energy."""

    def __init__(self, population: Sequence[Genome], params: OdneatParams,
                 rng: np.random.Generator | np.random.SeedSequence | int,
                 fitness: Sequence[float] | None = None) -> None:
        if rng is None or not isinstance(rng, (np.random.Generator, np.random.SeedSequence,
                                               int, np.integer)):
            raise TypeError("rng must be a numpy Generator, SeedSequence or int")
        genomes = list(population)
        if not 1 <= len(genomes) <= params.population_size:
            raise ValueError(f"odNEAT starts from 1 to {params.population_size} genomes "
                             f"(odneat.population_size), got {len(genomes)}")
        for i, g in enumerate(genomes):
            if not isinstance(g, Genome):
                raise TypeError(f"population member {i} is not a Genome")
        values = [0.0] * len(genomes) if fitness is None else [
            finite(f, "member fitness") for f in fitness]
        if len(values) != len(genomes) or any(f < 0 for f in values):
            raise ValueError("one fitness >= 0 per starting genome")
        self._params = params
        self._rng = np.random.default_rng(rng)
        self._members: list[OdneatMember] = []
        self._next_serial = 0
        self._next_species = 0
        for g, f in zip(genomes, values, strict=True):
            self._members.append(self._member(g, f))
        self._tabu: list[tuple[Genome, int]] = []
        self._active: ActiveController | None = None
        self._last: OffspringInfo | None = None
        self._ended = False
        self._migrations = 0
        self._evaluations = 0
        self._lifetimes = 0

    # -- read access (docs/spec.md §3.8) ---------------------------------------
    @property
    def params(self) -> OdneatParams:
        return self._params

    @property
    def generator(self) -> np.random.Generator:
        return self._rng

    @property
    def population(self) -> tuple[Genome, ...]:
        return tuple(m.genome for m in self._members)

    @property
    def serials(self) -> tuple[int, ...]:
        """Each member's serial, aligned with ``population``: per robot, never
        reused; a genome that enters (a controller at its lifetime's end, an
        immigrant) gets the next one."""
        return tuple(m.serial for m in self._members)

    @property
    def fitness(self) -> tuple[float, ...]:
        return tuple(m.fitness for m in self._members)

    @property
    def records(self) -> tuple[FitnessRecord, ...]:
        """Every member's fitness (average energy level) as its own score."""
        return tuple(FitnessRecord(m.fitness) for m in self._members)

    @property
    def species(self) -> tuple[int, ...]:
        """Each member's species id, aligned with ``population``."""
        return tuple(m.species for m in self._members)

    @property
    def tabu(self) -> tuple[Genome, ...]:
        """The tabu list's genomes, oldest first."""
        return tuple(g for g, _ in self._tabu)

    @property
    def active(self) -> ActiveController | None:
        return self._active

    @property
    def energy(self) -> float | None:
        """The active controller's energy level (None between lifetimes)."""
        return None if self._active is None else self._active.energy

    @property
    def active_parents(self) -> tuple[int, ...] | None:
        return None if self._active is None else self._active.parent_serials

    @property
    def last_offspring(self) -> OffspringInfo | None:
        """The active controller's info, or the last ended one's (``score``: its
        fitness; ``replaced``: the slot it took, None when it was discarded)."""
        return self._active.info if self._active is not None else self._last

    @property
    def lifetime_ended(self) -> bool:
        """True when the last ``report`` ended a controller's lifetime."""
        return self._ended

    @property
    def migrations(self) -> int:
        """Genomes accepted from other robots."""
        return self._migrations

    @property
    def evaluations(self) -> int:
        """Evaluation periods reported."""
        return self._evaluations

    @property
    def lifetimes(self) -> int:
        """Controllers whose lifetime has ended."""
        return self._lifetimes

    # -- species and tabu list ----------------------------------------------
    def _species_of(self, genome: Genome) -> int:
        """The first species (by id) whose representative, its member in the
        lowest slot, has similarity >= compatibility; else a new species."""
        seen: set[int] = set()
        for m in self._members:
            if m.species in seen:
                continue
            seen.add(m.species)
        for sp in sorted(seen):
            rep = next(m for m in self._members if m.species == sp)
            if similarity(genome, rep.genome) >= self._params.compatibility:
                return sp
        sp = self._next_species
        self._next_species += 1
        return sp

    def _member(self, genome: Genome, fitness: float) -> OdneatMember:
        member = OdneatMember(genome, fitness, self._next_serial, self._species_of(genome))
        self._next_serial += 1
        return member

    def is_tabu(self, genome: Genome) -> bool:
        """True when ``genome`` is too close to a tabu genome: similarity >=
        ``tabu_similarity`` and value distance <= ``tabu_value_distance``."""
        p = self._params
        return any(similarity(genome, g) >= p.tabu_similarity
                   and value_distance(genome, g) <= p.tabu_value_distance
                   for g, _ in self._tabu)

    def _add_tabu(self, genome: Genome) -> None:
        """A lifetime ended in failure: every entry ages by one lifetime (gone at
        0); the failed genome refreshes an entry it matches, else joins last
        (the oldest dropped past ``tabu_size``)."""
        p = self._params
        self._tabu = [(g, t - 1) for g, t in self._tabu if t > 1]
        if p.tabu_size == 0:
            return
        for k, (g, _) in enumerate(self._tabu):
            if similarity(genome, g) >= p.tabu_similarity \
                    and value_distance(genome, g) <= p.tabu_value_distance:
                self._tabu[k] = (g, p.tabu_timeout)
                return
        self._tabu.append((genome, p.tabu_timeout))
        if len(self._tabu) > p.tabu_size:
            del self._tabu[0]

    def _place(self, genome: Genome, fitness: float) -> int | None:
        """Put ``genome`` into the population: a free slot while it is not full,
        else the place of the worst member (lowest fitness, lowest slot on ties)
        when ``fitness`` is higher. Returns the slot or None."""
        if len(self._members) < self._params.population_size:
            self._members.append(self._member(genome, fitness))
            return len(self._members) - 1
        worst = min(range(len(self._members)), key=lambda k: (self._members[k].fitness, k))
        if not fitness > self._members[worst].fitness:
            return None
        # the leaving member no longer represents its species: assign without it
        left = self._members.pop(worst)
        try:
            member = self._member(genome, fitness)
        finally:
            self._members.insert(worst, left)
        self._members[worst] = member
        return worst

    # -- the cycle -----------------------------------------------------------
    def next_offspring(self) -> Genome:
        """The active controller's genome; between lifetimes a new one is bred.

        Draws, in order, for each try (a bred genome in the tabu list is drawn
        again, at most ``max_redraws`` times, then kept): the species (``random()``,
        roulette on average adjusted fitness; ``integers(n_species)`` when all are
        0), the parent's and the mate's tournaments (``tournament`` times
        ``integers(n)`` each, over the species' members in slot order), the
        recombination's draws (when on and the two differ), the mutation's draws.
        """
        if self._active is not None:
            return self._active.genome
        for _ in range(self._params.max_redraws + 1):
            child, info, parents = self._breed()
            if not self.is_tabu(child):
                break
        self._active = ActiveController(child, parents, info, self._params.initial_energy)
        self._ended = False
        return child

    def _breed(self) -> tuple[Genome, OffspringInfo, tuple[int, ...]]:
        p, rng, members = self._params, self._rng, self._members
        ids = sorted({m.species for m in members})
        slots = {sp: [k for k, m in enumerate(members) if m.species == sp] for sp in ids}
        # fitness sharing: a member's adjusted fitness is f / |species|
        adjusted = [sum(members[k].fitness for k in slots[sp]) / len(slots[sp]) ** 2
                    for sp in ids]
        total = sum(adjusted)
        if total > 0:
            u, k = rng.random() * total, 0
            while k < len(ids) - 1 and u >= adjusted[k]:
                u -= adjusted[k]
                k += 1
            sp = ids[k]
        else:
            sp = ids[int(rng.integers(len(ids)))]
        parent, mate = self._tournament(slots[sp]), self._tournament(slots[sp])
        a = members[parent]
        if p.recombination and mate != parent:
            b = members[mate]
            child = recombine(a.genome, b.genome, rng)
            info = OffspringInfo(True, similarity(a.genome, b.genome), parent, mate)
            parents = (a.serial, b.serial)
        else:
            child, info, parents = a.genome, OffspringInfo(False, None, parent, None), (a.serial,)
        return mutate(child, rng, p.mutation, p.layout), info, parents

    def _tournament(self, slots: list[int]) -> int:
        best = None
        for _ in range(self._params.tournament):
            k = slots[int(self._rng.integers(len(slots)))]
            if best is None or self._members[k].fitness > self._members[best].fitness:
                best = k
        return best

    def report(self, score: float) -> int | None:
        """One evaluation period of the active controller scored ``score`` points:
        its energy is updated and sampled; when it is 0 and the controller has
        matured, the lifetime ends: the genome joins the tabu list and, with its
        fitness (the average energy), is offered to the population. Returns the
        slot it took (None: discarded, or the lifetime goes on; see
        ``lifetime_ended``)."""
        if self._active is None:
            raise RuntimeError("no active controller: call next_offspring() first")
        score = finite(score, "score")
        p, act = self._params, self._active
        energy = act.energy + p.energy_per_point * score - p.energy_cost * p.period_ticks
        energy = min(max(energy, 0.0), p.max_energy)
        act = dataclasses.replace(act, energy=energy, age=act.age + p.period_ticks,
                                  energy_sum=act.energy_sum + energy, samples=act.samples + 1)
        self._evaluations += 1
        if energy > 0.0 or act.age < p.maturation:
            self._active, self._ended = act, False
            return None
        fitness = act.energy_sum / act.samples
        self._add_tabu(act.genome)
        slot = self._place(act.genome, fitness)
        self._last = dataclasses.replace(act.info, score=fitness, replaced=slot)
        self._active, self._ended = None, True
        self._lifetimes += 1
        return slot

    # -- exchange at encounters -----------------------------------------------
    def offer(self) -> Offer:
        """The fittest member (lowest slot on ties): what this robot sends."""
        best = max(range(len(self._members)), key=lambda k: (self._members[k].fitness, -k))
        m = self._members[best]
        return Offer(m.genome, m.fitness, m.serial)

    def accept(self, genome: Genome, fitness: float) -> int | None:
        """A genome offered by a robot met: refused when it is in the tabu list
        or already a member, else placed as by survivor selection (a free slot,
        or the worst member's place when fitter). Returns the slot or None."""
        if not isinstance(genome, Genome):
            raise TypeError("accept needs a Genome")
        fitness = finite(fitness, "fitness")
        if fitness < 0:
            raise ValueError("fitness must be >= 0")
        if self.is_tabu(genome) or any(m.genome == genome for m in self._members):
            return None
        slot = self._place(genome, fitness)
        if slot is not None:
            self._migrations += 1
        return slot

    # -- checkpoints ---------------------------------------------------------
    def state(self) -> OdneatState:
        return OdneatState(
            params=self._params, members=tuple(self._members), next_serial=self._next_serial,
            next_species=self._next_species, tabu=tuple(self._tabu), active=self._active,
            last=self._last, lifetime_ended=self._ended,
            generator=self._rng.bit_generator.state, migrations=self._migrations,
            evaluations=self._evaluations, lifetimes=self._lifetimes)

    @classmethod
    def from_state(cls, state: OdneatState) -> OdneatRobot:
        """Inverse of :meth:`state`; ``ValueError``/``TypeError`` for an
        inconsistent state (the codec turns them into its own error)."""
        p = state.params
        members = list(state.members)
        if not all(isinstance(m, OdneatMember) and isinstance(m.genome, Genome)
                   for m in members):
            raise TypeError("members must be OdneatMember values with genomes")
        robot = cls([m.genome for m in members], p, 0, [m.fitness for m in members])
        serials = [count(m.serial, "member serial") for m in members]
        species = [count(m.species, "member species") for m in members]
        robot._next_serial = count(state.next_serial, "next_serial")
        robot._next_species = count(state.next_species, "next_species")
        if len(set(serials)) != len(serials) or max(serials) >= robot._next_serial:
            raise ValueError("member serials are not unique or not below next_serial")
        if max(species) >= robot._next_species:
            raise ValueError("member species are not below next_species")
        robot._members = [OdneatMember(m.genome, finite(m.fitness, "member fitness"), s, sp)
                          for m, s, sp in zip(members, serials, species, strict=True)]
        tabu = []
        for g, t in state.tabu:
            if not isinstance(g, Genome):
                raise TypeError("tabu entries need a Genome")
            tabu.append((g, count(t, "tabu lifetimes left")))
        if len(tabu) > p.tabu_size or any(t < 1 or t > p.tabu_timeout for _, t in tabu):
            raise ValueError("tabu list longer than tabu_size or a timeout out of range")
        robot._tabu = tabu
        act = state.active
        if act is not None:
            if not isinstance(act, ActiveController) or not isinstance(act.genome, Genome) \
                    or not isinstance(act.info, OffspringInfo):
                raise TypeError("the active controller needs a Genome and an OffspringInfo")
            energy = finite(act.energy, "energy")
            if not 0.0 <= energy <= p.max_energy:
                raise ValueError("energy outside [0, max_energy]")
            robot._active = ActiveController(
                act.genome, tuple(count(s, "parent serial") for s in act.parent_serials),
                act.info, energy, count(act.age, "age"), finite(act.energy_sum, "energy sum"),
                count(act.samples, "samples"))
        if state.last is not None and not isinstance(state.last, OffspringInfo):
            raise TypeError("last offspring is not an OffspringInfo")
        robot._last = state.last
        robot._ended = bool(state.lifetime_ended)
        robot._rng = generator_from_state(state.generator)
        robot._migrations = count(state.migrations, "migrations")
        robot._evaluations = count(state.evaluations, "evaluations")
        robot._lifetimes = count(state.lifetimes, "lifetimes")
        return robot
