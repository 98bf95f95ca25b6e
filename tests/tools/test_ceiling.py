"""The tick without vision (tools.ceiling)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from tools.ceiling import (
    VISION_CALL,
    copy_without_vision,
    main,
    measure,
    without_vision,
)

import swarmevo.arena
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.layout import box_arrays
from swarmevo.arena.proximity import proximity_dirs
from swarmevo.arena.sensors import sensor_scratch_size, sensors

SENSORS = Path(swarmevo.arena.__file__).parent / "sensors.py"


def test_the_patch_drops_exactly_the_vision_call():
    text = SENSORS.read_text()
    assert text.count(VISION_CALL) == 1  # else the tool measures nothing: update VISION_CALL
    patched = without_vision(text)
    assert "_vision_core(px" not in patched
    assert patched.count("_proximity_core(px") == 1
    with pytest.raises(ValueError, match="not found"):
        without_vision(text.replace(VISION_CALL, ""))


@pytest.mark.slow  # compiles a copy of the sensors
def test_the_copy_sees_nothing_but_its_proximity_sensors(tmp_path):
    folder = copy_without_vision(tmp_path)
    spec = importlib.util.spec_from_file_location(
        "_ceiling_sensors", folder / "swarmevo" / "arena" / "sensors.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["_ceiling_sensors"] = module
    try:
        spec.loader.exec_module(module)
        c = ArenaConfig()
        boxes, box_col = box_arrays(c)
        wall = np.array(c.stripe_colors, dtype=np.float64)
        # a robot 4 cm from the left wall facing it, a red disc in front of it
        discs = np.array([[0.3, 1.0, 0.05], [0.07, 1.0, c.robot_radius]])
        disc_col = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        args = (0.07, 1.0, np.pi, c.robot_radius, 1, c.width, c.height, c.stripe_length, wall,
                boxes, box_col, discs, disc_col, c.vision_fov,
                proximity_dirs(c.proximity_angles), c.proximity_range)
        scratch = np.zeros(sensor_scratch_size(2, len(boxes)))
        real = np.zeros(12)
        sensors(*args, real, scratch)
        copy = np.full(12, 7.0)
        module.sensors(*args, copy, scratch.copy())
        assert (copy[:9] == 0.0).all()
        assert real[:9].any()  # the real sensor does see the wall
        assert real[10] > 0.5  # the wall is 1 cm from the front proximity sensor
        np.testing.assert_array_equal(copy[9:], real[9:])
    finally:
        sys.modules.pop("_ceiling_sensors", None)


def test_bad_counts_are_usage_errors(capsys):
    assert main(["--rounds", "0"]) == 2
    assert "at least 1" in capsys.readouterr().err


@pytest.mark.slow  # two processes compile the tick (the copy without the cache)
def test_measure_times_both_versions():
    res = measure(rounds=1, arenas=2, ticks=20, repeats=1, vmas=False)
    assert len(res["batch_robot_ticks_per_s"]) == 1
    assert len(res["batch_without_vision_robot_ticks_per_s"]) == 1
    assert res["batch_robot_ticks_per_s"][0] > 0
    assert res["batch_without_vision_robot_ticks_per_s"][0] > 0
    assert "batch_over_vmas" not in res
