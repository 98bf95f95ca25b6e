"""The side-by-side vision comparison (tools.vision_ab)."""

from __future__ import annotations

from pathlib import Path

import pytest
from tools.vision_ab import compare, main

import swarmevo.arena

VISION = Path(swarmevo.arena.__file__).parent / "vision.py"


@pytest.mark.slow  # two fresh compiles of the vision sensor
def test_same_file_gives_the_same_bits_and_a_changed_one_does_not(tmp_path):
    same = compare(VISION, rounds=1, frames=5, random_frames=20)
    assert same["calls_compared"] == 2 * (5 * 8 * 4 + 20 * 4)
    assert same["calls_differing"] == 0
    assert same["other_vision_us"] > 0 and same["this_vision_us"] > 0
    # a copy that drops intervals narrower than 1e-3 (in tan space) differs somewhere
    text = VISION.read_text()
    assert "_MIN_DT = 1e-12" in text
    changed = tmp_path / "vision.py"
    changed.write_text(text.replace("_MIN_DT = 1e-12", "_MIN_DT = 1e-3"))
    other = compare(changed, rounds=1, frames=5, random_frames=20)
    assert other["calls_differing"] > 0


def test_a_folder_without_the_sensor_is_a_usage_error(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "no swarmevo/arena/vision.py" in capsys.readouterr().err
