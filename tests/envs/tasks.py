"""Small well-behaved envs for the evolve folder tests (importable from this folder too)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class Target(ParallelEnv):
    """Agent k sees ``[x, 1 - x]`` (x in {0.2, 0.8}, drawn per step) and earns
    ``1 - |a - (2x - 1)|``; episodes of ``max_steps`` steps. ``sizes`` gives agent k
    ``sizes[k]`` observations (the first two as above, the rest 0.5): agents of
    different sizes are different groups."""

    metadata = {"name": "target_v0"}

    def __init__(self, n: int = 2, max_steps: int = 5, sizes=None, sleep: float = 0.0,
                 marker: str | None = None) -> None:
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        self.max_steps = max_steps
        self.sizes = list(sizes) if sizes is not None else [2] * n
        self._obs = {a: spaces.Box(0.0, 1.0, (s,), np.float64)
                     for a, s in zip(self.possible_agents, self.sizes, strict=True)}
        self._act = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.sleep, self.marker = sleep, marker

    def observation_space(self, agent):
        return self._obs[agent]

    def action_space(self, agent):
        return self._act

    def _observe(self):
        self.x = self.rng.choice([0.2, 0.8], size=len(self.agents))
        out = {}
        for a, x, s in zip(self.agents, self.x, self.sizes, strict=True):
            o = np.full(s, 0.5)
            o[:2] = [x, 1.0 - x]
            out[a] = o
        return out

    def reset(self, seed=None, options=None):
        self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.t = 0
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions):
        if self.sleep:
            time.sleep(self.sleep)
        if self.marker and not os.path.exists(self.marker):
            Path(self.marker).write_text("stepping")
        rewards = {a: 1.0 - abs(float(actions[a][0]) - (2.0 * x - 1.0))
                   for a, x in zip(self.agents, self.x, strict=True)}
        self.t += 1
        done = self.t >= self.max_steps
        obs = self._observe()
        return (obs, rewards, dict.fromkeys(self.agents, done),
                dict.fromkeys(self.agents, False), {a: {} for a in self.agents})


class GymTarget(gymnasium.Env):
    """The same task for one agent, as a Gymnasium env (truncated after 5 steps)."""

    observation_space = spaces.Box(0.0, 1.0, (2,), np.float64)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.x = float(self.np_random.choice([0.2, 0.8]))
        return np.array([self.x, 1.0 - self.x]), {}

    def step(self, action):
        assert self.action_space.contains(action)
        reward = 1.0 - abs(float(action[0]) - (2.0 * self.x - 1.0))
        self.t += 1
        self.x = float(self.np_random.choice([0.2, 0.8]))
        return np.array([self.x, 1.0 - self.x]), reward, False, self.t >= 5, {}


def make_gym():
    return GymTarget()


def meet_all(env, infos):
    """Every pair of agents meets after every step."""
    names = env.possible_agents
    return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
