"""Clips: frame counts, counters, and visible blinking (docs/spec.md §4)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

from swarmevo.errors import AnimationError
from swarmevo.viz.clips import animate, expected_frames, mp4_available
from swarmevo.viz.scene import scene_pixel
from tests.viz.fakes import FakeBatch
from tests.viz.scenes import make_scene


def frames(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(im)]


@pytest.mark.parametrize(("ticks", "stride"), [(12, 1), (20, 5), (23, 5)])
def test_one_frame_per_stride(tmp_path, ticks, stride):
    out = tmp_path / "clip.gif"
    n = animate(FakeBatch(), ticks, out, stride=stride)
    assert n == expected_frames(ticks, stride) == len(frames(out))


def test_blinking_station_changes_colour_between_frames_5_ticks_apart(tmp_path):
    out = tmp_path / "blink.gif"
    batch = FakeBatch(phases=(0, 3))
    animate(batch, 40, out, stride=5)
    imgs = frames(out)
    r, c = scene_pixel(make_scene(), 1.0, 1.0)  # station 0: red blinking, phase 0
    seen = [tuple(img[r, c]) for img in imgs]
    for a, b in zip(seen[:-1], seen[1:], strict=True):
        assert a != b
    lit = [s for s in seen if s != (0, 0, 0)]
    assert lit and all(np.abs(np.subtract(s, (255, 0, 0))).max() <= 12 for s in lit)
    assert seen.count((0, 0, 0)) == len(seen) // 2


def test_real_arena_blinking_reaches_the_clip(tmp_path):
    """The colours come from the compiled arena, not from a fake: a red blinking
    station at a known place, phase 0, is black in the frames of ticks 0, 10, 20
    and red in those of ticks 5, 15, 25 (docs/spec.md §4.5)."""
    from swarmevo.arena.batch import ArenaBatch
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.arena.schedule import Change

    cfg = ArenaConfig(boxes=(), n_stations=1, n_robots=1, actuator_noise=0.0)
    d = ArenaBatch(cfg, [0], [Change(tick=0, mode="red_blinking")]).state_dict()
    d["state"]["stations"][0] = [[1.0, 1.0]]
    d["state"]["phase"][0] = [0]
    d["state"]["pose"][0] = [[0.3, 1.7, 0.0]]
    batch = ArenaBatch.from_state_dict(d)
    out = tmp_path / "real.gif"
    animate(batch, 30, out, stride=5)
    scene = batch.scene(0)
    r, c = scene_pixel(scene, 1.0, 1.0)
    seen = [tuple(img[r, c]) for img in frames(out)]
    assert len(seen) == 6
    assert [s == (0, 0, 0) for s in seen] == [True, False] * 3
    assert all(np.abs(np.subtract(s, (255, 0, 0))).max() <= 12 for s in seen[1::2])


def test_stride_1_clip_shows_both_phases_of_blue_blinking(tmp_path):
    out = tmp_path / "blue.gif"
    animate(FakeBatch(phases=(0, 3)), 10, out, stride=1)
    r, c = scene_pixel(make_scene(), 1.5, 0.3)  # station 1: blue blinking, phase 3
    seen = [tuple(img[r, c]) for img in frames(out)]
    # black while (t + 3) % 10 < 5, i.e. ticks 0, 1 and 7..9; blue at ticks 2..6
    assert [s == (0, 0, 0) for s in seen] == [(t + 3) % 10 < 5 for t in range(10)]


def test_counters_change_between_frames(tmp_path):
    out = tmp_path / "count.gif"
    animate(FakeBatch(), 3, out)
    a, b = frames(out)[:2]
    top = slice(0, 25)  # the counter row in the top margin
    assert np.any(a[top] != b[top])


def test_aliasing_stride_is_refused(tmp_path):
    with pytest.raises(AnimationError, match="blinking"):
        animate(FakeBatch(), 30, tmp_path / "x.gif", stride=10)


def test_iterable_of_scenes(tmp_path):
    scenes = [make_scene(tick=t) for t in range(6)]
    assert animate(scenes, 6, tmp_path / "s.gif", stride=2) == 3


def test_unknown_format_and_missing_ffmpeg(tmp_path):
    with pytest.raises(AnimationError, match="gif"):
        animate(FakeBatch(), 2, tmp_path / "x.avi")
    if not mp4_available():
        with pytest.raises(AnimationError, match="ffmpeg"):
            animate(FakeBatch(), 2, tmp_path / "x.mp4")


@pytest.mark.skipif(not mp4_available(), reason="no ffmpeg (install the video extra)")
def test_mp4_clip_has_the_frames(tmp_path):
    out = tmp_path / "x.mp4"
    assert animate(FakeBatch(), 6, out, stride=2) == 3
    data = out.read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"  # an MP4 container
