"""PettingZoo env (docs/spec.md §4)."""

from __future__ import annotations

import json
import random

import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

from swarmevo.envs import parallel_env


def test_parallel_api():
    parallel_api_test(parallel_env(seed=3, max_ticks=200), num_cycles=300)


def test_pettingzoo_seed_test():
    parallel_seed_test(lambda: parallel_env(max_ticks=150), num_cycles=200)


def _rollout(seed: int, n: int = 300):
    env = parallel_env(seed=seed, max_ticks=n)
    obs, _ = env.reset()
    actions_rng = np.random.default_rng(11)
    trace = [np.stack([obs[a] for a in env.possible_agents])]
    rewards = 0.0
    while env.agents:
        act = {a: actions_rng.uniform(-1, 1, 2) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(act)
        rewards += sum(rew.values())
        if obs:
            trace.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.stack(trace), rewards, env.scene()


def test_seeded_runs_identical_despite_global_random():
    a, ra, sa = _rollout(5)
    random.seed(123)
    np.random.seed(99)  # noqa: NPY002 -- disturbing global state is the point
    random.random()
    np.random.random(10)  # noqa: NPY002
    b, rb, sb = _rollout(5)
    assert np.array_equal(a, b) and ra == rb and sa == sb
    c, _, _ = _rollout(6)
    assert not np.array_equal(a, c)


def test_spaces_rewards_and_scene():
    env = parallel_env(seed=1, max_ticks=5, n_robots=3)
    obs, infos = env.reset()
    assert env.agents == ["robot_0", "robot_1", "robot_2"]
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert env.action_space(a).shape == (2,)
    scene = env.scene()
    json.dumps(scene)
    assert len(scene["robots"]) == 3 and scene["tick"] == 0
    for _ in range(5):
        _, rew, _, trunc, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert all(trunc.values()) and env.agents == []
    assert all(r == 0.0 for r in rew.values())  # standing still far from a station
