"""swarmevo: online, distributed evolution of neural-network controllers in robot swarms.

An implementation of Schwarzer, Schlachter and Michiels, *Online Evolution in
Dynamic Environments using Neural Networks in Autonomous Robots*. The public
names are loaded lazily (PEP 562) so that ``import swarmevo`` stays cheap and
does not compile any Numba kernel until one is used.
"""

from __future__ import annotations

from swarmevo._lazy import lazy_exports

__version__ = "0.1.0"


# public name -> module that defines it
_EXPORTS = {
    "NeuronLayout": "swarmevo.genome",
    "NodeGene": "swarmevo.genome",
    "LinkGene": "swarmevo.genome",
    "Genome": "swarmevo.genome",
    "MutationParams": "swarmevo.genome",
    "similarity": "swarmevo.genome",
    "recombine": "swarmevo.genome",
    "mutate": "swarmevo.genome",
    "GenomeFormatError": "swarmevo.io",
    "Population": "swarmevo.io",
    "load_genome": "swarmevo.io",
    "save_genome": "swarmevo.io",
    "load_population": "swarmevo.io",
    "save_population": "swarmevo.io",
    "Network": "swarmevo.network",
    "pack": "swarmevo.network",
    "Island": "swarmevo.algorithms.island",
    "IslandParams": "swarmevo.algorithms.island",
    "FitnessRecord": "swarmevo.algorithms.base",
    "Emigrant": "swarmevo.algorithms.island",
    "OffspringInfo": "swarmevo.algorithms.base",
    "evolve": "swarmevo.envs.online",
    "random_controllers": "swarmevo.envs.online",
    "OnlineResult": "swarmevo.envs.online",
}

__getattr__, __dir__, _names = lazy_exports(__name__, globals(), _EXPORTS)
__all__ = [*_names, "__version__"]
