"""``swarmevo.env.parallel_env(seed=..., **arena_settings)``: the PettingZoo arena (docs/spec.md §4).

A re-export of :mod:`swarmevo.arena.env` so the environment has a short name.
"""

from swarmevo.arena.env import ArenaParallelEnv, parallel_env

__all__ = ["ArenaParallelEnv", "parallel_env"]
