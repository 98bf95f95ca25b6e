"""A PettingZoo ParallelEnv over one arena, for people who drive it themselves.

``swarmevo.envs.parallel_env(seed=..., max_ticks=..., schedule=..., **arena_settings)``:
agents ``robot_0`` .. ``robot_{n-1}``; observation = the 12 sensor values of
docs/spec.md §4 (Box [0, 1], float64, exactly the network inputs); action = the 2 motor
commands (Box [-1, 1]; left, right); reward = points gained in the tick;
truncation after ``max_ticks`` ticks; no termination (the life is continuous,
docs/spec.md §4.2). ``scene()`` returns the scene description (docs/design.md).

Seeding: all randomness of an episode comes from one SeedSequence. The
constructor's ``seed`` (or ``reset(seed=...)``) fixes a base sequence; each
reset without a seed takes the next child of it, so a seeded env repeats
exactly and never reads global random state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig


class ArenaParallelEnv(ParallelEnv):
    """One foraging arena (docs/spec.md §4) as a PettingZoo parallel environment."""

    metadata = {"name": "swarmevo_arena_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, seed: int | None = None, max_ticks: int = 10_000,
                 schedule: list | None = None, render_mode: str | None = None,
                 **arena_settings: Any) -> None:
        if max_ticks < 1:
            raise ValueError(f"max_ticks must be at least 1, got {max_ticks}")
        if render_mode is not None:
            raise ValueError("no render modes; use env.scene() and swarmevo.viz")
        self.config = ArenaConfig(**arena_settings)
        self.max_ticks = int(max_ticks)
        self.schedule = list(schedule or [])
        self.render_mode = None
        n = self.config.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._obs_space = {a: spaces.Box(0.0, 1.0, (12,), np.float64) for a in self.possible_agents}
        self._act_space = {a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents}
        self._base = np.random.SeedSequence(seed)
        self._batch: ArenaBatch | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space[agent]

    def _observe(self) -> dict[str, np.ndarray]:
        obs = np.clip(self._batch.observations()[0], 0.0, 1.0)
        return {a: obs[i].copy() for i, a in enumerate(self.agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._base = np.random.SeedSequence(seed)
        (episode,) = self._base.spawn(1)
        self._batch = ArenaBatch(self.config, [episode], self.schedule)
        self.agents = list(self.possible_agents)
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if self._batch is None or not self.agents:
            raise RuntimeError("call reset() before step() (the episode has ended)")
        motors = np.zeros((1, self.config.n_robots, 2))
        for i, a in enumerate(self.possible_agents):
            if a in actions:
                motors[0, i] = np.clip(np.asarray(actions[a], dtype=np.float64).reshape(2),
                                       -1.0, 1.0)
        before = self._batch.scores[0]
        self._batch.step_actions(motors)
        gained = self._batch.scores[0] - before
        done = self._batch.tick >= self.max_ticks
        agents = self.agents
        obs = self._observe()
        rewards = {a: float(gained[i]) for i, a in enumerate(agents)}
        terminations = {a: False for a in agents}
        truncations = {a: done for a in agents}
        infos = {a: {} for a in agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def scene(self) -> dict:
        """Scene description of the arena (docs/design.md)."""
        if self._batch is None:
            raise RuntimeError("call reset() first")
        return self._batch.scene(0)

    def render(self) -> None:
        return None

    def close(self) -> None:
        self._batch = None


def parallel_env(seed: int | None = None, **settings: Any) -> ArenaParallelEnv:
    """Make the arena environment (``max_ticks``, ``schedule`` and ArenaConfig fields)."""
    return ArenaParallelEnv(seed=seed, **settings)
