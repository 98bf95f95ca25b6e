"""swarmevo: online, distributed evolution of neural-network controllers in robot swarms.

An implementation of Schwarzer, Schlachter and Michiels, *Online Evolution in
Dynamic Environments using Neural Networks in Autonomous Robots*. The public
names are loaded lazily (PEP 562) so that ``import swarmevo`` stays cheap and
does not compile any Numba kernel until one is used.
"""

from __future__ import annotations

import importlib
from typing import Any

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
    "Island": "swarmevo.island",
    "IslandParams": "swarmevo.island",
    "FitnessRecord": "swarmevo.island",
    "Emigrant": "swarmevo.island",
    "OffspringInfo": "swarmevo.island",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'swarmevo' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return __all__
