"""Evolve a network that tells a blinking input from a steady one (docs/spec.md §2, docs/spec.md §3)."""

import numpy as np

from swarmevo import FitnessRecord, Genome, Island, IslandParams, Network, NeuronLayout

LAYOUT = NeuronLayout(n_inputs=1, n_outputs=1)  # one light sensor, one "it blinks" output


def score(genome: Genome, ticks: int = 40) -> float:
    """Mean of target * output after 10 warm-up ticks: +1 wanted for blinking, -1 for steady."""
    total = 0.0
    for target, light in ((1.0, lambda t: float(t % 10 >= 5)), (-1.0, lambda t: 1.0)):
        net = Network(genome, layout=LAYOUT)  # activations start at 0 and persist
        outputs = [net.step([light(t)])[0] for t in range(ticks)]
        total += target * np.mean(outputs[10:])
    return float(total / 2)


def evolve(evaluations: int = 300, seed: int = 0) -> tuple[float, float]:
    """Best score of the initial population and of the population after evolution."""
    rng = np.random.default_rng(seed)
    population = [Genome.random(rng, "H", hidden=5, layout=LAYOUT) for _ in range(10)]
    first = [score(g) for g in population]  # every initial member is evaluated once
    island = Island(population, IslandParams(mu=10, layout=LAYOUT), rng,
                    records=[FitnessRecord(s) for s in first])
    for _ in range(evaluations):
        island.report(score(island.next_offspring()))  # one evaluation period each
    return max(first), max(score(g) for g in island.population)


if __name__ == "__main__":
    before, after = evolve()
    print(f"best score: initial {before:.3f}, evolved {after:.3f}")
