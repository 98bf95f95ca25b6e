"""The side-by-side comparison of the grid's vision (tools.vision_grid_ab)."""

from __future__ import annotations

from pathlib import Path

import pytest

import swarmevo.arena
from tools.vision_grid_ab import compare, main

VISION_GRID = Path(swarmevo.arena.__file__).parent / "vision_grid.py"


@pytest.mark.slow  # two fresh compiles of the grid's vision
def test_same_file_agrees_and_a_changed_one_does_not(tmp_path):
    same = compare(VISION_GRID, robots=32, seeds=(0,), rounds=1, frames=2, stride=5)
    assert same["views_compared"] == 2 * 2 * 32  # 3 and 9 bins, 2 frames, 32 robots
    assert same["views_differing"] == 0 and same["max_difference"] == 0.0
    assert same["seeds"][0]["this_us"] > 0 and same["seeds"][0]["other_us"] > 0
    # a copy that halves the red seen of every object differs somewhere
    text = VISION_GRID.read_text()
    old = "out[_U(o)] += w * scratch[_U(best_c + 6)]"
    assert old in text
    changed = tmp_path / "vision_grid.py"
    changed.write_text(text.replace(old, "out[_U(o)] += 0.5 * w * scratch[_U(best_c + 6)]"))
    other = compare(changed, robots=32, seeds=(0,), rounds=1, frames=2, stride=5)
    assert other["views_differing"] > 0 and other["max_difference"] > 1e-3


def test_a_folder_without_the_sensor_or_a_small_arena_is_a_usage_error(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "no swarmevo/arena/vision_grid.py" in capsys.readouterr().err
    assert main([str(tmp_path), "--robots", "16"]) == 2
    assert "--robots must be at least 32" in capsys.readouterr().err
