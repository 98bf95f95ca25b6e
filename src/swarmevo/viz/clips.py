"""Clips of the arena running (docs/spec.md §4), written as GIF (Pillow) or MP4 (ffmpeg).

Each frame is a full :func:`swarmevo.viz.scene.draw_scene` snapshot with the
tick and score counters and every robot's trail. Frames are taken every
``stride`` ticks, so a clip of ``ticks`` ticks has ``ceil(ticks / stride)``
frames; frame k shows the state at tick ``t0 + k * stride`` (before that tick
runs, i.e. what the sensors see at that tick: docs/design.md "Tick order").

Blinking (docs/spec.md §4: 5 ticks black, 5 ticks lit, period 10) is only visible
when the stride does not alias it: a stride that is a multiple of 10 shows
every blinking station in the same phase in every frame, so :func:`animate`
refuses it (``AnimationError``) unless ``allow_aliasing=True``. Stride 1 or 5
shows it best (stride 5 alternates lit and black from frame to frame).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import animation

from swarmevo.errors import AnimationError
from swarmevo.viz.scene import MARGIN, PX_PER_M, draw_scene, new_scene_figure

BLINK_PERIOD = 10  # ticks (docs/spec.md §4: 5 black + 5 lit)


def scene_frames(batch: Any, ticks: int, *, stride: int = 1, arena: int = 0
                 ) -> Iterable[dict]:
    """Run ``batch`` and yield one scene per frame (see module docstring).

    ``batch`` is an ``ArenaBatch`` (docs/design.md "Arena") or anything with
    ``scene(a)``, ``run(n)`` and, optionally, ``scores`` and ``dispensed``;
    the yielded scenes carry ``scores`` (points this robot gained since the
    batch's last ``reset_scores``) and ``dispensed`` (points given out by all
    stations of arena ``arena`` since tick 0) for the counters.
    """
    if ticks < 1 or stride < 1:
        raise AnimationError(f"ticks and stride must be >= 1, got ticks={ticks}, stride={stride}")
    done = 0
    while done < ticks:
        scene = dict(batch.scene(arena))
        scores = getattr(batch, "scores", None)
        if scores is not None:
            scene["scores"] = [float(s) for s in np.asarray(scores)[arena]]
        dispensed = getattr(batch, "dispensed", None)
        if dispensed is not None:
            scene["dispensed"] = float(np.asarray(dispensed)[arena])
        yield scene
        n = min(stride, ticks - done)
        batch.run(n)
        done += n


def _writer(out: Path, fps: float) -> animation.AbstractMovieWriter:
    suffix = out.suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if not mp4_available():
            raise AnimationError("MP4 needs the ffmpeg program, which was not found "
                                 "(pip install 'swarmevo[video]' brings one); "
                                 "write a .gif instead")
        return animation.FFMpegWriter(fps=fps, codec="libx264",
                                      extra_args=["-pix_fmt", "yuv420p"])
    raise AnimationError(f"unknown clip format {out.suffix!r}: use .gif or .mp4")


def mp4_available() -> bool:
    """Whether MP4 clips can be written here.

    An ffmpeg on the PATH (or in matplotlib's ``animation.ffmpeg_path``) is
    used first; otherwise the binary that the ``imageio-ffmpeg`` package
    ships (the ``video`` extra) is handed to matplotlib.
    """
    if animation.writers.is_available("ffmpeg"):
        return True
    try:
        import imageio_ffmpeg
    except ImportError:
        return False
    try:
        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the package is there but its binary is not
        return False
    import matplotlib

    matplotlib.rcParams["animation.ffmpeg_path"] = exe
    return bool(animation.writers.is_available("ffmpeg"))


def write_clip(
    scenes: Iterable[Mapping[str, Any]],
    out: str | Path,
    *,
    fps: float = 10.0,
    trail: int | None = 100,
    px_per_m: float = PX_PER_M,
    margin: float = MARGIN,
    **draw_kwargs: Any,
) -> int:
    """Write one frame per scene to ``out`` (.gif or .mp4); returns the frame count.

    ``trail`` is how many past frames of each robot's path are drawn (None:
    the whole path). Frames are drawn into one figure that is cleared between
    frames, so memory stays flat for long clips.
    """
    out = Path(out)
    scenes = iter(scenes)
    first = next(scenes, None)
    if first is None:
        raise AnimationError("no frames to write")
    writer = _writer(out, fps)
    fig = new_scene_figure(float(first["width"]), float(first["height"]), px_per_m=px_per_m,
                           margin=margin)
    ax = fig.axes[0]
    paths: list[list[tuple[float, float]]] = []
    n = 0
    out.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(out), dpi=fig.dpi):
        for scene in _chain(first, scenes):
            robots = scene.get("robots", ())
            while len(paths) < len(robots):
                paths.append([])
            for path, rb in zip(paths, robots, strict=False):
                path.append((float(rb["x"]), float(rb["y"])))
                if trail is not None and len(path) > trail + 1:
                    del path[0]
            ax.clear()
            draw_scene(scene, ax, px_per_m=px_per_m, margin=margin,
                       trails=[np.asarray(p) for p in paths], **draw_kwargs)
            writer.grab_frame()
            n += 1
    return n


def _chain(first: Any, rest: Iterable[Any]) -> Iterable[Any]:
    yield first
    yield from rest


def animate(
    source: Any,
    ticks: int,
    out: str | Path,
    *,
    stride: int = 1,
    arena: int = 0,
    fps: float | None = None,
    trail: int | None = 100,
    allow_aliasing: bool = False,
    blink_period: int = BLINK_PERIOD,
    **draw_kwargs: Any,
) -> int:
    """Run ``source`` for ``ticks`` ticks and write a clip; returns the frame count.

    ``source`` is an ``ArenaBatch`` (or the same duck type, see
    :func:`scene_frames`) or an iterable of scene dicts (then ``ticks`` caps
    the number of scenes used and ``stride`` picks every stride-th scene).
    ``fps`` defaults to real time (50 ticks per second, docs/spec.md units) capped at
    25 frames per second, which keeps blinking at stride 1 readable.
    """
    if stride < 1 or ticks < 1:
        raise AnimationError(f"ticks and stride must be >= 1, got ticks={ticks}, stride={stride}")
    if stride % blink_period == 0 and not allow_aliasing:
        raise AnimationError(f"stride {stride} is a multiple of the blinking period "
                             f"({blink_period} ticks): blinking would not be visible; "
                             "use a stride such as 1 or 5")
    if fps is None:
        fps = min(25.0, 50.0 / stride)
    if hasattr(source, "scene") and hasattr(source, "run"):
        frames = scene_frames(source, ticks, stride=stride, arena=arena)
    else:
        frames = (s for k, s in enumerate(source) if k < ticks and k % stride == 0)
    return write_clip(frames, out, fps=fps, trail=trail, **draw_kwargs)


def expected_frames(ticks: int, stride: int = 1) -> int:
    """Frames in a clip of ``ticks`` ticks taken every ``stride`` ticks."""
    return math.ceil(ticks / stride)
