"""Actuator and sensor noise from each arena's own counter-based stream (docs/spec.md §4.3).

A noise value is a pure function of the arena's 64-bit key, the tick, the
robot and a slot (0 = the two wheels, 1.. = pairs of sensor inputs): the key
is mixed with the counter by SplitMix64 and two uniforms become two standard
normals by the Box-Muller transform. So there is no generator state to carry:
a snapshot holds just the key, a restored arena draws the same noise, an arena
computes the same bits alone or in a batch, and asking for the sensors twice
in one tick gives the same reading twice. The key is drawn at construction
from the arena's own SeedSequence, never from global state.
"""

from __future__ import annotations

import math

import numpy as np

from swarmevo._jit import U as _U
from swarmevo._jit import kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53
#: Counter slots per robot and tick: wheels, then sensor pairs (12 inputs -> 6).
SLOTS = 8
ACTUATOR_SLOT = 0
SENSOR_SLOT = 1


@kernel(inline="always")
def splitmix64(x):
    """One SplitMix64 output for the uint64 ``x`` (Steele, Lea & Flood 2014)."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@kernel(inline="always")
def normal_pair(key, t, robot, n_robots, slot):
    """Two independent standard normals for (arena key, tick, robot, slot)."""
    counter = np.uint64(((t * n_robots + robot) * SLOTS + slot) & 0x7FFFFFFFFFFFFFFF)
    h1 = splitmix64(key ^ splitmix64(counter))
    h2 = splitmix64(h1)
    u1 = ((h1 >> _S11) + np.uint64(1)) * _TO_UNIT  # (0, 1]: log is finite
    u2 = (h2 >> _S11) * _TO_UNIT
    rad = math.sqrt(-2.0 * math.log(u1))
    ang = 2.0 * math.pi * u2
    return rad * math.cos(ang), rad * math.sin(ang)


@kernel()
def add_sensor_noise(key, t, robot, n_robots, sd, values):
    """``values[k] += N(0, sd)``, clipped to [0, 1] (docs/spec.md §4.3)."""
    n = values.shape[0]
    for p in range((n + 1) // 2):
        z0, z1 = normal_pair(key, t, robot, n_robots, SENSOR_SLOT + p)
        k = 2 * p
        values[_U(k)] = min(max(values[_U(k)] + sd * z0, 0.0), 1.0)
        if k + 1 < n:
            values[_U(k + 1)] = min(max(values[_U(k + 1)] + sd * z1, 0.0), 1.0)


def noise_key(rng: np.random.Generator) -> np.uint64:
    """An arena's noise key, drawn from its own generator."""
    return np.uint64(rng.integers(0, 2**64, dtype=np.uint64))
