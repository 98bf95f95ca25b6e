"""Single-agent Gymnasium envs as PettingZoo ``ParallelEnv``s for ``evolve`` (docs/spec.md §3).

- :class:`SingleAgent`: one Gymnasium ``Env`` is one agent, ``"agent_0"``:
  one robot, one island. Termination and truncation pass through, so
  ``evolve`` resets the env as it resets any ParallelEnv.
- :class:`Copies`: ``n`` copies of a Gymnasium env, agent ``"copy_k"`` each,
  an island each. Every copy lives its own episodes: a copy that terminates
  or is truncated is reset at once (seeded from the copy's own generator,
  itself seeded by the ``seed`` of :meth:`Copies.reset`), the others go on;
  the adapter itself never ends. Copies do not meet in space, so they meet
  by schedule: every ``meet_every`` steps the copies are paired at random (a
  random perfect matching, drawn from the adapter's generator; one copy sits
  out when ``n`` is odd) and :func:`copies_encounter` returns those pairs:
  ``evolve`` migrates them as it migrates any encounter (its grace period
  applies).

Faults of the wrapped env are reported as the env's (:mod:`swarmevo.envs.faults`),
naming the copy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pettingzoo.utils.env import ParallelEnv

from swarmevo.envs.faults import EnvFault, call_env

__all__ = ["Copies", "SingleAgent", "copies_encounter", "is_gymnasium_env"]


def is_gymnasium_env(obj: Any) -> bool:
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium comes with pettingzoo
        return False
    return isinstance(obj, gymnasium.Env)


def _gym_name(env: Any) -> str:
    spec = getattr(env, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return str(spec.id)
    return type(getattr(env, "unwrapped", env)).__name__


def _gym_reset(env: Any, seed: int | None, who: str) -> tuple[Any, Any]:
    result = call_env(f"reset() of {who}", env.reset, seed=seed)
    if not isinstance(result, (tuple, list)) or len(result) != 2:
        got = "None" if result is None else type(result).__name__
        raise EnvFault(f"env fault in reset() of {who}: it returned {got}, not "
                       "(observation, info)")
    return result[0], result[1]


def _gym_step(env: Any, action: Any, who: str) -> tuple[Any, Any, bool, bool, Any]:
    result = call_env(f"step() of {who}", env.step, action)
    if not isinstance(result, (tuple, list)) or len(result) != 5:
        got = len(result) if isinstance(result, (tuple, list)) else type(result).__name__
        raise EnvFault(f"env fault in step() of {who}: it returned {got}"
                       f"{' values' if isinstance(got, int) else ''}, not (observation, "
                       "reward, terminated, truncated, info)")
    obs, reward, term, trunc, info = result
    return obs, reward, bool(term), bool(trunc), info


class SingleAgent(ParallelEnv):
    """One Gymnasium ``Env`` as a one-agent ``ParallelEnv`` (agent ``"agent_0"``)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.possible_agents = ["agent_0"]
        self.agents: list[str] = []
        self.metadata = {"name": _gym_name(env)}

    def observation_space(self, agent: str) -> Any:
        return self.env.observation_space

    def action_space(self, agent: str) -> Any:
        return self.env.action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = _gym_reset(self.env, seed, "the env")
        self.agents = list(self.possible_agents)
        return {"agent_0": obs}, {"agent_0": info}

    def step(self, actions: dict):
        obs, reward, term, trunc, info = _gym_step(self.env, actions["agent_0"], "the env")
        if term or trunc:
            self.agents = []
        return ({"agent_0": obs}, {"agent_0": reward}, {"agent_0": term},
                {"agent_0": trunc}, {"agent_0": info})

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if close is not None:
            close()


class Copies(ParallelEnv):
    """``n`` copies of a Gymnasium env (``make()`` called ``n`` times), each an agent
    ``"copy_k"`` living its own episodes; see the module docstring."""

    def __init__(self, make: Callable[[], Any], n: int, meet_every: int) -> None:
        if n < 1 or meet_every < 1:
            raise ValueError("Copies needs n >= 1 and meet_every >= 1")
        self.envs = [make() for _ in range(n)]
        self.possible_agents = [f"copy_{k}" for k in range(n)]
        self.agents: list[str] = []
        self.meet_every = int(meet_every)
        self.metadata = {"name": f"{_gym_name(self.envs[0])} x{n}"}
        self.meetings: list[tuple[str, str]] = []
        self._rng = np.random.default_rng(0)
        self._copy_rngs = [np.random.default_rng(k) for k in range(n)]
        self._t = 0

    def observation_space(self, agent: str) -> Any:
        return self.envs[self.possible_agents.index(agent)].observation_space

    def action_space(self, agent: str) -> Any:
        return self.envs[self.possible_agents.index(agent)].action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        root = np.random.SeedSequence(seed)
        meet, *copies = root.spawn(len(self.envs) + 1)
        self._rng = np.random.default_rng(meet)
        self._copy_rngs = [np.random.default_rng(s) for s in copies]
        self._t = 0
        self.meetings = []
        obs, infos = {}, {}
        for a, env, rng in zip(self.possible_agents, self.envs, self._copy_rngs, strict=True):
            obs[a], infos[a] = _gym_reset(env, int(rng.integers(2**31 - 1)), a)
        self.agents = list(self.possible_agents)
        return obs, infos

    def step(self, actions: dict):
        obs, rewards, infos = {}, {}, {}
        for a, env, rng in zip(self.possible_agents, self.envs, self._copy_rngs, strict=True):
            o, r, term, trunc, info = _gym_step(env, actions[a], a)
            if term or trunc:  # this copy's episode ends; its life goes on
                o, info = _gym_reset(env, int(rng.integers(2**31 - 1)), a)
            obs[a], rewards[a], infos[a] = o, r, info
        self._t += 1
        self.meetings = []
        n = len(self.envs)
        if n > 1 and self._t % self.meet_every == 0:
            order = self._rng.permutation(n)
            self.meetings = [(self.possible_agents[int(order[k])],
                              self.possible_agents[int(order[k + 1])])
                             for k in range(0, n - 1, 2)]
        done = dict.fromkeys(self.possible_agents, False)
        return obs, rewards, done, dict(done), infos

    def close(self) -> None:
        for env in self.envs:
            close = getattr(env, "close", None)
            if close is not None:
                close()


def copies_encounter(env: Any, infos: dict) -> list[tuple[str, str]]:
    """The pairs of :class:`Copies` that meet after this step (see the module docstring)."""
    return list(getattr(env, "meetings", []))
