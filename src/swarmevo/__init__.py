"""swarmevo: online, distributed evolution of neural-network controllers in robot swarms.

An implementation of Schwarzer, Schlachter and Michiels, *Online Evolution in
Dynamic Environments using Neural Networks in Autonomous Robots*. The public
names are loaded lazily (PEP 562) so that ``import swarmevo`` stays cheap and
does not compile any Numba kernel until one is used.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.util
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


def _configure_numba(numba: object) -> None:
    """Point Numba's cache at :func:`_numba_cache_dir` through ``numba.config``.

    ``import swarmevo`` changes no environment variable (a library should not
    change its host's environment, nor its child processes'): the folder is
    set in Numba's own config, which Numba reads when a ``cache=True``
    function is decorated. A ``NUMBA_CACHE_DIR`` the user set wins.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    try:
        numba.config.CACHE_DIR = _numba_cache_dir()  # type: ignore[attr-defined]
    except OSError:  # unreadable source or no home: keep Numba's default
        pass


class _ConfigureAfterExec(importlib.abc.Loader):
    """Numba's own loader, then :func:`_configure_numba` on the fresh module."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec):  # noqa: ANN001, ANN201 - importlib protocol
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:  # noqa: ANN001 - importlib protocol
        self._loader.exec_module(module)
        _configure_numba(module)

    def __getattr__(self, name: str):  # noqa: ANN204 - resources etc. of the real loader
        return getattr(self._loader, name)


class _WhenNumbaIsImported(importlib.abc.MetaPathFinder):
    """Configures Numba when it is first imported (then leaves ``sys.meta_path``),
    so that ``import swarmevo`` stays cheap and imports no Numba itself."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: ANN001, ANN201
        if fullname != "numba":
            return None
        while self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _ConfigureAfterExec(spec.loader)
        return spec


if "numba" in sys.modules:  # imported before us: set its config directly
    _configure_numba(sys.modules["numba"])
elif not any(isinstance(f, _WhenNumbaIsImported) for f in sys.meta_path):
    sys.meta_path.insert(0, _WhenNumbaIsImported())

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
