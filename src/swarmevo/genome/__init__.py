"""The genome (docs/spec.md §1): node and link genes with random, inheritable ids.

``genes`` holds the values and the operators (similarity, recombination,
mutation, with their slow NumPy references); ``kernels`` the compiled
operators they run; ``keys`` how a link gene is keyed. Nothing here reads
global state or holds a counter of ids.
"""

from swarmevo.genome.genes import (
    MAX_REDRAWS,
    MAX_VALUE_RANGE,
    Genome,
    LinkGene,
    MutationParams,
    NetworkType,
    NeuronLayout,
    NodeGene,
    mutate,
    mutate_reference,
    recombine,
    recombine_reference,
    similarity,
)

__all__ = ["MAX_REDRAWS", "MAX_VALUE_RANGE", "Genome", "LinkGene", "MutationParams", "NetworkType",
           "NeuronLayout", "NodeGene", "mutate", "mutate_reference", "recombine",
           "recombine_reference", "similarity"]
