"""A bounded corpus of faulty envs: each does one thing wrong (tests/envs/test_faults.py).

``CORPUS`` maps a name to ``(factory, words)``: ``factory()`` makes the env (or
raises, as a faulty factory does) and ``words`` are what the one-line error
must say (the call, the agent, what was wrong).
"""

from __future__ import annotations

import sys

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class Good(ParallelEnv):
    """Two agents, 2 observations in [0, 1], 1 action in [-1, 1]; every action must be
    finite and in its space (a NaN sent here fails the test)."""

    metadata = {"name": "good_v0"}
    bad_agent = "agent_1"

    def __init__(self) -> None:
        self.possible_agents = ["agent_0", "agent_1"]
        self.agents: list[str] = []
        self._obs = spaces.Box(0.0, 1.0, (2,), np.float64)
        self._act = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.t = 0

    def observation_space(self, agent):
        return self._obs

    def action_space(self, agent):
        return self._act

    def observe(self, agent):
        return np.array([0.25, 0.75])

    def reward(self, agent):
        return 0.5

    def reset(self, seed=None, options=None):
        self.agents = list(self.possible_agents)
        self.t = 0
        return {a: self.observe(a) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions):
        for act in actions.values():
            assert np.all(np.isfinite(act)) and self._act.contains(act), act
        self.t += 1
        obs = {a: self.observe(a) for a in self.agents}
        rewards = {a: self.reward(a) for a in self.agents}
        done = {a: self.t >= 4 for a in self.agents}
        return obs, rewards, done, dict.fromkeys(self.agents, False), {a: {} for a in self.agents}


def _step_obs(value):
    class Env(Good):
        def observe(self, agent):
            if self.t > 0 and agent == self.bad_agent:
                return value
            return super().observe(agent)
    return Env


def _reward(value):
    class Env(Good):
        def reward(self, agent):
            return value if agent == self.bad_agent else 0.5
    return Env


class ResetObsShape(Good):
    def observe(self, agent):
        return np.zeros(3) if agent == self.bad_agent else super().observe(agent)


class ResetNone(Good):
    def reset(self, seed=None, options=None):
        super().reset(seed)


class ResetObsOnly(Good):
    def reset(self, seed=None, options=None):
        return super().reset(seed)[0]


class ResetRaises(Good):
    def reset(self, seed=None, options=None):
        raise RuntimeError("the simulator is not running")


class StepRaises(Good):
    def step(self, actions):
        raise ValueError("actions must be integers")


class StepExits(Good):
    def step(self, actions):
        sys.exit(4)


class StepFour(Good):
    def step(self, actions):
        return super().step(actions)[:4]


class StepNone(Good):
    def step(self, actions):
        super().step(actions)


class RewardsList(Good):
    def step(self, actions):
        obs, rew, term, trunc, info = super().step(actions)
        return obs, list(rew.values()), term, trunc, info


class TerminationsNone(Good):
    def step(self, actions):
        obs, rew, term, trunc, info = super().step(actions)
        return obs, rew, None, trunc, info


class RewardStranger(Good):
    def step(self, actions):
        obs, rew, term, trunc, info = super().step(actions)
        return obs, {**rew, "ghost": 1.0}, term, trunc, info


class ObsStranger(Good):
    def step(self, actions):
        obs, rew, term, trunc, info = super().step(actions)
        return {**obs, "ghost": np.zeros(2)}, rew, term, trunc, info


class SpaceRaises(Good):
    def observation_space(self, agent):
        raise KeyError(agent)


class HugeObservations(Good):
    def observation_space(self, agent):
        return spaces.Box(0.0, 1.0, (1_000_000,), np.float32)


class HugeActions(Good):
    def action_space(self, agent):
        return spaces.Box(-1.0, 1.0, (100_000,), np.float32)


class DiscreteActions(Good):
    def action_space(self, agent):
        return spaces.Discrete(3)


class NoAgents(Good):
    def __init__(self) -> None:
        super().__init__()
        self.possible_agents = []


def factory_exits():
    raise SystemExit(3)


def factory_raises():
    raise ValueError("unknown scenario 'spred'")


def factory_none():
    return None


class GymResetNone:
    """A Gymnasium env whose reset returns None."""

    def __new__(cls):
        import gymnasium

        class Env(gymnasium.Env):
            observation_space = spaces.Box(0.0, 1.0, (2,), np.float64)
            action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

            def reset(self, seed=None, options=None):
                return None

            def step(self, action):
                return np.zeros(2), 0.0, False, False, {}

        return Env()


class GymNaNReward:
    def __new__(cls):
        import gymnasium

        class Env(gymnasium.Env):
            observation_space = spaces.Box(0.0, 1.0, (2,), np.float64)
            action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

            def reset(self, seed=None, options=None):
                return np.zeros(2), {}

            def step(self, action):
                return np.zeros(2), float("nan"), False, False, {}

        return Env()


CORPUS = {
    "reward NaN": (_reward(float("nan")), ["step()", "'agent_1'", "nan"]),
    "reward None": (_reward(None), ["step()", "'agent_1'", "None", "not a number"]),
    "reward str": (_reward("1.0"), ["step()", "'agent_1'", "str", "not a number"]),
    "reward inf": (_reward(float("inf")), ["step()", "'agent_1'", "inf"]),
    "reward array": (_reward(np.ones(2)), ["step()", "'agent_1'", "not a number"]),
    "reward for a stranger": (RewardStranger, ["step()", "'ghost'", "possible_agents"]),
    "rewards a list": (RewardsList, ["step()", "rewards", "list"]),
    "terminations None": (TerminationsNone, ["step()", "terminations", "None"]),
    "observation shape": (_step_obs(np.zeros(5)), ["step()", "'agent_1'", "shape (5,)"]),
    "observation NaN": (_step_obs(np.array([np.nan, 0.5])), ["step()", "'agent_1'", "NaN"]),
    "observation None": (_step_obs(None), ["step()", "'agent_1'", "None"]),
    "observation str": (_step_obs("0.5 0.5"), ["step()", "'agent_1'", "str"]),
    "observation text array": (_step_obs(np.array(["a", "b"])), ["step()", "'agent_1'", "dtype"]),
    "observation out of bounds": (_step_obs(np.array([2.0, 0.5])), ["step()", "'agent_1'", "outside"]),
    "observation for a stranger": (ObsStranger, ["step()", "'ghost'", "possible_agents"]),
    "reset observation shape": (ResetObsShape, ["reset()", "'agent_1'", "shape (3,)"]),
    "reset returns None": (ResetNone, ["reset()", "None", "(observations, infos)"]),
    "reset returns observations only": (ResetObsOnly, ["reset()", "dict", "(observations, infos)"]),
    "reset raises": (ResetRaises, ["reset()", "RuntimeError", "simulator"]),
    "step raises": (StepRaises, ["step()", "ValueError", "integers"]),
    "step exits": (StepExits, ["step()", "exit"]),
    "step returns four": (StepFour, ["step()", "4 values"]),
    "step returns None": (StepNone, ["step()", "None"]),
    "observation_space raises": (SpaceRaises, ["observation_space('agent_0')", "KeyError"]),
    "10^6 observation dimensions": (HugeObservations, ["'agent_0'", "1000000 dimensions", "256"]),
    "10^5 action dimensions": (HugeActions, ["'agent_0'", "100000 dimensions", "256"]),
    "discrete actions": (DiscreteActions, ["'agent_0'", "Discrete"]),
    "no agents": (NoAgents, ["no possible_agents"]),
    "factory exits": (factory_exits, ["factory", "exit"]),
    "factory raises": (factory_raises, ["factory", "ValueError", "spred"]),
    "factory returns None": (factory_none, ["returned None"]),
    "gymnasium reset returns None": (GymResetNone, ["reset()", "None"]),
    "gymnasium reward NaN": (GymNaNReward, ["step()", "'agent_0'", "nan"]),
}

NaNReward = _reward(float("nan"))
