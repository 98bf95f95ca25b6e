"""The PettingZoo door (docs/spec.md §4, §3): the arena as a ``ParallelEnv``
(:mod:`swarmevo.envs.arena`, ``parallel_env``), the paper's algorithm on any
``ParallelEnv`` or Gymnasium ``Env`` (:mod:`swarmevo.envs.online`, ``evolve``; the
adapters in :mod:`swarmevo.envs.adapters`), every env call checked
(:mod:`swarmevo.envs.faults`), and ``swarmevo evolve`` as an experiment with a
folder (:mod:`swarmevo.envs.folder`)."""

from swarmevo._extras import require
from swarmevo._lazy import lazy_exports

require("swarmevo.envs", "envs", "pettingzoo", "gymnasium")

_EXPORTS = {
    "ArenaParallelEnv": "swarmevo.envs.arena",
    "parallel_env": "swarmevo.envs.arena",
    "evolve": "swarmevo.envs.online",
    "random_controllers": "swarmevo.envs.online",
    "frozen_population": "swarmevo.envs.online",
    "EnvFault": "swarmevo.envs.faults",
    "SingleAgent": "swarmevo.envs.adapters",
    "Copies": "swarmevo.envs.adapters",
    "evolve_experiment": "swarmevo.envs.folder",
    "OnlineResult": "swarmevo.envs.online",
    "arena_encounter": "swarmevo.envs.online",
}

__getattr__, __dir__, _names = lazy_exports(__name__, globals(), _EXPORTS)
__all__ = list(_names)
