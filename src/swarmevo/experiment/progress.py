"""Progress of a run: runs done, robot-ticks per second, time left.

On a terminal a rich progress bar; otherwise (a log file, CI) one plain line
every ``log_seconds``; nothing with ``quiet``. Workers report
``(batch_id, tick)``: the tick a batch has reached. The first report of a
batch (its start, or where its checkpoint left it) only sets a baseline, so a
resumed run's speed is not inflated by work done before.

The speed is measured from the first report on (start-up, compiling and
reading checkpoints are not work), and the time left is shown only once
``warmup_seconds`` of work have been measured: before that it is "?", never
a guess from the first second.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def fmt_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    if d:
        return f"{d}d{h:02d}h{m:02d}m"
    if h:
        return f"{h}h{m:02d}m"
    return f"{m}m{s:02d}s" if m else f"{s}s"


def fmt_rate(x: float) -> str:
    for unit, size in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= size:
            return f"{x / size:.2f}{unit}"
    return f"{x:.0f}"


class Progress:
    """Collects progress reports and shows them (see the module docstring)."""

    def __init__(self, label: str, total_runs: int, done_runs: int, robot_ticks_per_tick: dict,
                 total_robot_ticks: int, done_robot_ticks: int = 0, quiet: bool = False,
                 stream: TextIO | None = None, log_seconds: float = 30.0,
                 warmup_seconds: float = 10.0) -> None:
        self.label = label
        self.total_runs, self.done_runs = total_runs, done_runs
        self.scale = robot_ticks_per_tick  # batch_id -> robot-ticks per batch tick
        self.total, self.done = total_robot_ticks, done_robot_ticks
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.log_seconds = log_seconds
        self._seen: dict[str, int] = {}
        self.warmup_seconds = warmup_seconds
        self._start = time.monotonic()
        self._first: float | None = None  # the first report: where measuring starts
        self._measured = 0  # robot-ticks done in this session (for the speed)
        self._last_log = self._start
        self._bar = None
        if not quiet and self.stream.isatty():
            self._start_bar()
        elif not quiet:
            self._line(f"{label}: {total_runs - done_runs} of {total_runs} runs to do")

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self._bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(),
            TextColumn("{task.fields[runs]} runs"), TextColumn("{task.fields[speed]}"),
            TextColumn("left {task.fields[left]}"), TimeElapsedColumn(),
            console=Console(file=self.stream), transient=False)
        self._task = self._bar.add_task(self.label, total=max(1, self.total),
                                        completed=self.done, runs=self._runs(),
                                        speed="", left="?")
        self._bar.start()

    def _runs(self) -> str:
        return f"{self.done_runs}/{self.total_runs}"

    def _measuring(self) -> float:
        return 0.0 if self._first is None else time.monotonic() - self._first

    @property
    def speed(self) -> float:
        dt = self._measuring()
        return self._measured / dt if dt > 0 else 0.0

    @property
    def left(self) -> float:
        """Seconds left; ``inf`` (shown "?") until ``warmup_seconds`` were measured."""
        if self.done >= self.total:
            return 0.0
        v = self.speed
        if v <= 0 or self._measuring() < self.warmup_seconds:
            return float("inf")
        return (self.total - self.done) / v

    def report(self, batch_id: str, tick: int) -> None:
        if self._first is None:
            self._first = time.monotonic()
        prev = self._seen.get(batch_id)
        self._seen[batch_id] = tick
        if prev is None:  # a baseline: done before this session, not speed
            self.done += tick * self.scale.get(batch_id, 0)
            return
        delta = (tick - prev) * self.scale.get(batch_id, 0)
        self.done += delta
        self._measured += delta
        self._show()

    def runs_finished(self, n: int) -> None:
        self.done_runs += n
        self._show(force=True)

    def _show(self, force: bool = False) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, runs=self._runs(),
                             speed=f"{fmt_rate(self.speed)} robot-ticks/s",
                             left=fmt_duration(self.left))
            return
        now = time.monotonic()
        if force or now - self._last_log >= self.log_seconds:
            self._last_log = now
            pct = 100.0 * self.done / self.total if self.total else 100.0
            self._line(f"{self.label}: {self._runs()} runs, {pct:.1f}%, "
                       f"{fmt_rate(self.speed)} robot-ticks/s, {fmt_duration(self.left)} left")

    def _line(self, text: str) -> None:
        print(f"[swarmevo] {text}", file=self.stream, flush=True)

    def close(self, message: str | None = None) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        if message and not self.quiet:
            self._line(message)
