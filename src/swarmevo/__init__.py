"""swarmevo: online, distributed evolution of neural-network controllers in robot swarms.

An implementation of Schwarzer, Schlachter and Michiels, *Online Evolution in
Dynamic Environments using Neural Networks in Autonomous Robots*. The public
names are loaded lazily (PEP 562) so that ``import swarmevo`` stays cheap and
does not compile any Numba kernel until one is used.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

from swarmevo._lazy import lazy_exports

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """A Numba cache folder keyed by a hash of this package's source.

    Numba checks only the timestamp of the file that defines a cached
    function, not of the files its callees live in, so an edit to (say) the
    vision sensor would leave the cached arena kernel running the old code.
    Keying the whole cache by the package's source makes any edit start a
    fresh cache. Hashing the ~80 source files takes about a millisecond.
    """
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "swarmevo" / f"numba-{digest.hexdigest()[:16]}")


if "NUMBA_CACHE_DIR" not in os.environ:  # a user's own choice wins
    try:
        os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
        if "numba" in sys.modules:  # imported before us: set its config directly
            sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    except OSError:  # unreadable source or no home: keep Numba's default
        pass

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
    "evolve": "swarmevo.online",
    "random_controllers": "swarmevo.online",
    "OnlineResult": "swarmevo.online",
}

__getattr__, __dir__, _names = lazy_exports(__name__, globals(), _EXPORTS)
__all__ = [*_names, "__version__"]
