"""What every on-board algorithm shares (docs/spec.md §3, §3.6-§3.8): the protocol
the runner, the robot processes and the PettingZoo driver call, the fitness
record a member carries, what is known of the latest offspring, and the checks
a state restored from data goes through.

An on-board algorithm runs on one robot, from its own ``numpy.random.Generator``,
with no global state (docs/spec.md §3, last paragraph). Its cycle is
``genome = robot.next_offspring()``, one evaluation period (a lifetime) driving
the robot with that genome, ``robot.report(score)``. What it exchanges with the
robots it meets is its own rule: the paper's islands migrate members
(:class:`~swarmevo.algorithms.island.Island`, ``emigrant``/``immigrate``), mEDEA
and MONEE broadcast their active genome (``broadcast``/``receive``), (mu+1)-online
exchanges nothing. :mod:`swarmevo.algorithms.registry` names them;
:mod:`swarmevo.algorithms.testing` checks that one keeps this contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from swarmevo.genome import Genome, MutationParams, NeuronLayout

__all__ = ["FitnessRecord", "OffspringInfo", "OnBoardAlgorithm", "count", "finite",
           "generator_from_state", "random_genome"]


@runtime_checkable
class OnBoardAlgorithm(Protocol):
    """The contract of one robot's evolutionary algorithm (docs/spec.md §3.8).

    Read access the runner's tables and checkpoints use: ``population`` (the
    genomes it holds, the active one included where it has one), ``serials``
    (a per-robot serial number of each member, never reused), ``records`` (a
    :class:`FitnessRecord` per member), ``active_parents`` (the serials of the
    parents of the genome being evaluated), ``last_offspring``,
    ``migrations`` (genomes taken from other robots so far), ``evaluations``
    (evaluation periods reported so far). ``state()`` returns plain values
    (the generator's state included) and ``type(robot).from_state(state)``
    continues bit for bit.
    """

    @property
    def population(self) -> tuple[Genome, ...]: ...
    @property
    def serials(self) -> tuple[int, ...]: ...
    @property
    def records(self) -> tuple[FitnessRecord, ...]: ...
    @property
    def active_parents(self) -> tuple[int, ...] | None: ...
    @property
    def last_offspring(self) -> OffspringInfo | None: ...
    @property
    def migrations(self) -> int: ...
    @property
    def evaluations(self) -> int: ...

    def next_offspring(self) -> Genome:
        """The genome to evaluate next (the same one again until ``report``)."""

    def report(self, score: float) -> Any:
        """The performance score of the genome from ``next_offspring``."""

    def state(self) -> Any:
        """Everything the robot holds, as plain values and genomes."""


def finite(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{what} is not a number: {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} is not a finite number")
    return value


@dataclass(frozen=True)
class FitnessRecord:
    """A member's own performance score and the sums over its evaluated offspring.

    ``offspring_score_sum`` is the weighted sum ``sum w_i s_i`` of Formula 2
    (docs/spec.md §3 step 4) and ``offspring_weight_sum`` is ``sum w_i``.
    """

    own_score: float
    offspring_weight_sum: float = 0.0
    offspring_score_sum: float = 0.0

    def __post_init__(self) -> None:
        for name in ("own_score", "offspring_weight_sum", "offspring_score_sum"):
            object.__setattr__(self, name, finite(getattr(self, name), f"FitnessRecord.{name}"))
        if self.offspring_weight_sum < 0:
            raise ValueError("FitnessRecord.offspring_weight_sum must be >= 0")

    def fitness_with(self, own_weight: float = 2.0) -> float:
        """Formula 2 with the given weight of the member's own score."""
        return (own_weight * self.own_score + self.offspring_score_sum) / (
            own_weight + self.offspring_weight_sum
        )

    @property
    def fitness(self) -> float:
        """Formula 2, the paper's own weight 2: ``(2 s + sum w s_i) / (2 + sum w)``."""
        return self.fitness_with(2.0)

    def with_offspring(self, weight: float, score: float) -> FitnessRecord:
        """The record after one more evaluated offspring of weight ``weight``."""
        return FitnessRecord(self.own_score, self.offspring_weight_sum + weight,
                             self.offspring_score_sum + weight * score)


@dataclass(frozen=True)
class OffspringInfo:
    """About the latest offspring: indices at creation; ``score``/``replaced`` after report."""

    recombinant: bool
    mate_similarity: float | None
    parent: int
    mate: int | None
    score: float | None = None
    replaced: int | None = None


def random_genome(mutation: MutationParams, layout: NeuronLayout, rng: np.random.Generator,
                  hidden: int = 5, hidden_ids=None) -> Genome:
    """One random initial genome (docs/spec.md §1.5) of ``mutation``'s network type and
    initial ranges: the one place initial genomes of every algorithm are made;
    ``hidden_ids``: given ids instead of drawn ones (docs/spec.md §6.3, shared ids)."""
    return Genome.random(rng, mutation.network, hidden, layout,
                         weight_range=mutation.init_weight_range,
                         bias_range=mutation.init_bias_range,
                         output_links=mutation.perceptron_links == "output_output",
                         hidden_ids=hidden_ids)


def count(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{what} is not a non-negative integer: {value!r}")
    return int(value)


_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def generator_from_state(state: Any) -> np.random.Generator:
    """A Generator continuing from ``bit_generator.state`` (lists accepted for arrays)."""
    if not isinstance(state, dict):
        raise TypeError("generator state is not a dict")
    name = state.get("bit_generator")
    if name not in _BIT_GENERATORS:
        raise ValueError(f"unknown bit generator {name!r}")
    bit_generator = getattr(np.random, name)()
    if name == "MT19937":
        state = {**state, "state": {**state["state"],
                                    "key": np.asarray(state["state"]["key"], np.uint32)}}
    bit_generator.state = state
    return np.random.Generator(bit_generator)
