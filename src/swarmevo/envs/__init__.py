"""The PettingZoo door (docs/spec.md §4, §3): the arena as a ``ParallelEnv``
(:mod:`swarmevo.envs.arena`, ``parallel_env``) and the paper's algorithm on any
``ParallelEnv`` (:mod:`swarmevo.envs.online`, ``evolve``)."""

from swarmevo._extras import require
from swarmevo._lazy import lazy_exports

require("swarmevo.envs", "envs", "pettingzoo", "gymnasium")

_EXPORTS = {
    "ArenaParallelEnv": "swarmevo.envs.arena",
    "parallel_env": "swarmevo.envs.arena",
    "evolve": "swarmevo.envs.online",
    "random_controllers": "swarmevo.envs.online",
    "OnlineResult": "swarmevo.envs.online",
    "arena_encounter": "swarmevo.envs.online",
}

__getattr__, __dir__, _names = lazy_exports(__name__, globals(), _EXPORTS)
__all__ = list(_names)
