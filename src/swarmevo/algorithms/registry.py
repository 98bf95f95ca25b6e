"""The on-board algorithms a treatment can choose (docs/spec.md §3, §3.6, §3.7).

``algorithm = "paper"`` is the paper's (mu+1) island EA (:class:`~swarmevo.algorithms.island.Island`);
the baselines are ``"mu1-online"`` (:class:`~swarmevo.algorithms.mu1online.Mu1Online`),
``"medea"`` and ``"monee"`` (:class:`~swarmevo.algorithms.medea.MedeaRobot`). Every one
follows the same cycle, ``genome = robot.next_offspring()``, a lifetime (an
evaluation period), ``robot.report(score)``, and offers the same read access
(``population``, ``serials``, ``records``, ``active_parents``,
``last_offspring``, ``migrations``, ``evaluations``), so the runner, the
robot processes and the results tables treat them alike. What differs is
made here: the starting robots of a treatment, and what happens when two
robots meet (:func:`meet`).

Each robot draws from its own generator, from the same streams as the
paper's islands (the ``ISLAND`` stream for the algorithm, ``POPULATION`` for
random starting genomes), so one seed fixes every algorithm's run.
"""

from __future__ import annotations

import numpy as np

from swarmevo.algorithms.island import FitnessRecord, Island, random_genome, random_population
from swarmevo.genome import Genome

__all__ = ["ALGORITHMS", "algorithm_name", "fittest", "make_robot", "meet", "start_island", "takes_population",
           "uses_islands"]

#: The names a treatment's ``algorithm`` takes (docs/spec.md §3.6-§3.7).
ALGORITHMS = ("paper", "mu1-online", "medea", "monee")


def uses_islands(algorithm: str) -> bool:
    """True for the paper's algorithm: migration between islands at encounters."""
    return algorithm == "paper"


def algorithm_name(robot) -> str:
    """The name in :data:`ALGORITHMS` of a robot that :func:`make_robot` made
    (what checkpoints record); a ValueError for any other object."""
    from swarmevo.algorithms.medea import MedeaRobot
    from swarmevo.algorithms.mu1online import Mu1Online

    if isinstance(robot, Island):
        return "paper"
    if isinstance(robot, Mu1Online):
        return "mu1-online"
    if isinstance(robot, MedeaRobot):
        return robot.params.name
    raise ValueError(f"{type(robot).__name__} is not a robot of a registered algorithm")


def takes_population(algorithm: str) -> bool:
    """False for (mu+1)-online, whose robots start from random weights of one
    topology (docs/spec.md §3.7); the others start from a population file."""
    return algorithm != "mu1-online"


def start_island(robot: int, islands: int) -> int:
    """The island of a starting population that robot ``robot`` starts from
    (docs/spec.md §5: robot i starts from island i), cycling through the
    islands when there are fewer than robots: ``robot mod islands``. The
    runner, the robot processes and the viz all place robots by this rule."""
    if islands < 1:
        raise ValueError("a starting population needs at least one island")
    return int(robot) % int(islands)


def fittest(genomes: list[Genome], records: list[FitnessRecord] | None) -> Genome:
    """The member with the highest Formula-2 fitness (the first on ties), or the
    first without records: what an mEDEA robot starts from when its treatment
    starts from a population file."""
    if not records:
        return genomes[0]
    best = max(range(len(genomes)), key=lambda k: (records[k].fitness, -k))
    return genomes[best]


def make_robot(algorithm: str, ea, network: str, structural: bool, recombination: bool,
               population_rng: np.random.Generator, robot_rng: np.random.Generator,
               start: tuple[list[Genome], list[FitnessRecord] | None] | None):
    """One robot of a treatment. ``ea``: the experiment's ``EASettings``;
    ``start``: its starting genomes and records, or None for random ones drawn
    from ``population_rng``; ``robot_rng`` becomes the robot's own generator."""
    if algorithm == "paper":
        params = ea.island_params(network, structural, recombination)
        if start is None:
            genomes, records = random_population(params, population_rng, ea.initial_hidden), None
        else:
            genomes, records = start
        return Island(genomes, params, robot_rng, records)
    from swarmevo.genome import NeuronLayout

    mutation = ea.mutation_params(network, structural)
    if algorithm == "mu1-online":
        from swarmevo.algorithms.mu1online import Mu1Online, Mu1OnlineParams, same_topology

        if start is not None:
            raise ValueError("mu1-online starts from random weights of one topology")
        params = Mu1OnlineParams(mu=ea.mu, reevaluation=ea.mu1_reevaluation,
                                 sigma_init=ea.mu1_sigma_init, crossover=recombination)
        base = random_genome(mutation, NeuronLayout(), population_rng, ea.initial_hidden)
        members = same_topology(base, ea.mu, population_rng, ea.init_weight_range,
                                ea.init_bias_range)
        return Mu1Online(members, params, robot_rng)
    if algorithm in ("medea", "monee"):
        from swarmevo.algorithms.medea import MedeaParams, MedeaRobot

        params = MedeaParams(task_selection=algorithm == "monee", tournament=ea.monee_tournament,
                             mutation=mutation, layout=NeuronLayout())
        genome = random_genome(mutation, NeuronLayout(), population_rng, ea.initial_hidden) \
            if start is None else fittest(*start)
        return MedeaRobot(genome, params, robot_rng)
    raise ValueError(f"unknown algorithm {algorithm!r}; one of {', '.join(ALGORITHMS)}")


def meet(algorithm: str, a, b, i: int, j: int, score_a: float, score_b: float) -> bool:
    """Robots ``a`` (robot ``i``) and ``b`` (robot ``j``) met (a migration
    encounter, docs/spec.md §4.6), for the algorithms without islands:
    mEDEA/MONEE robots broadcast their active genome to each other, with the
    score of their current lifetime (MONEE's selection criterion); (mu+1)-online
    robots exchange nothing. Returns True when something was exchanged.
    The paper's migration is the runner's (tickets, records, docs/spec.md §3.4)."""
    if algorithm in ("medea", "monee"):
        sent_a, sent_b = a.broadcast(score_a), b.broadcast(score_b)
        if sent_a is not None:
            b.receive(i, sent_a.genome, sent_a.score, sent_a.serial)
        if sent_b is not None:
            a.receive(j, sent_b.genome, sent_b.score, sent_b.serial)
        return sent_a is not None or sent_b is not None
    if algorithm == "mu1-online":
        return False
    raise ValueError(f"meet() is not for algorithm {algorithm!r}")
