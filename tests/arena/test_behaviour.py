"""Behaviour: steering toward red pays with red shining stations."""

from __future__ import annotations

import numpy as np
import pytest

from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.schedule import Change

pytestmark = pytest.mark.slow  # long behaviour runs

SEEDS = [1, 2, 3, 4]
TICKS = 10_000


def _seek_red(obs: np.ndarray, t: int) -> np.ndarray:
    """Turn toward the side that sees most red; wander and avoid obstacles otherwise."""
    red = obs[..., [0, 3, 6]]
    prox = obs[..., 9:12]
    act = np.empty(obs.shape[:-1] + (2,))
    act[...] = (1.0, 1.0)
    sees = red.max(axis=-1) > 0.02
    side = red.argmax(axis=-1)
    act[sees & (side == 0)] = (0.2, 1.0)   # red on the left: turn left
    act[sees & (side == 2)] = (1.0, 0.2)   # red on the right: turn right
    blocked = ~sees & (prox.max(axis=-1) > 0.5)
    turn = np.where((prox[..., 0] > prox[..., 2])[..., None], (1.0, -1.0), (-1.0, 1.0))
    act[blocked] = turn[blocked]
    return act


def _points(controller) -> int:
    b = ArenaBatch(ArenaConfig(), SEEDS, [Change(tick=0, mode="red_shining")])
    rng = np.random.default_rng(0)
    rand = rng.uniform(-1, 1, (TICKS // 50 + 1, len(SEEDS), 4, 2))
    for t in range(TICKS):
        if controller == "seek":
            act = _seek_red(b.observations(), t)
        elif controller == "random":
            act = rand[t // 50]
        else:
            act = np.zeros((len(SEEDS), 4, 2))
        b.step_actions(act)
    assert b.scores.sum() == b.dispensed.sum()
    return int(b.dispensed.sum())


def test_red_seeker_beats_random_and_still():
    seek, rand, still = _points("seek"), _points("random"), _points("still")
    assert seek > 3 * max(rand, still, 10), (seek, rand, still)
