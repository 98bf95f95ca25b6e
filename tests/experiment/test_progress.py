"""Progress display: plain lines off a terminal, a rich bar on one, nothing when quiet."""

from __future__ import annotations

import io

from swarmevo.experiment.progress import Progress, fmt_duration, fmt_rate


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_count_runs_speed_and_time_left():
    out = io.StringIO()
    p = Progress("demo", total_runs=4, done_runs=1, robot_ticks_per_tick={"b0": 8},
                 total_robot_ticks=4 * 1000 * 4, done_robot_ticks=1000 * 4, stream=out,
                 log_seconds=0.0)
    p.report("b0", 500)  # a resumed batch: its first report is a baseline, not speed
    assert p.speed == 0.0 and p.done == 4000 + 500 * 8
    p.report("b0", 1000)
    p.runs_finished(2)
    p.close("done")
    text = out.getvalue()
    assert "3 of 4 runs to do" in text and "3/4 runs" in text and "robot-ticks/s" in text
    assert "left" in text and text.strip().endswith("done")


def test_rich_bar_on_a_terminal_and_quiet():
    tty = _Tty()
    p = Progress("demo", 2, 0, {"b0": 4}, 8000, stream=tty)
    assert p._bar is not None
    p.report("b0", 0)
    p.report("b0", 1000)
    p.runs_finished(1)
    p.close()
    assert "demo" in tty.getvalue()
    quiet = io.StringIO()
    q = Progress("demo", 2, 0, {"b0": 4}, 8000, stream=quiet, quiet=True)
    q.report("b0", 0)
    q.report("b0", 1000)
    q.close("done")
    assert quiet.getvalue() == ""


def test_formats():
    assert fmt_duration(59) == "59s" and fmt_duration(3600 * 5 + 120) == "5h02m"
    assert fmt_duration(float("inf")) == "?" and fmt_rate(1_250_000) == "1.25M"


def test_the_time_left_is_not_guessed_from_start_up(monkeypatch):
    """Compiling before the first report is not work; no ETA before the warm-up."""
    import swarmevo.experiment.progress as progress

    clock = [100.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock[0])
    out = io.StringIO()
    p = Progress("demo", 1, 0, {"b0": 1}, 100_000, stream=out, log_seconds=0.0,
                 warmup_seconds=10.0)
    clock[0] += 60.0  # a minute of compiling before the first report
    p.report("b0", 0)
    clock[0] += 1.0
    p.report("b0", 100)  # 100 robot-ticks in 1 s: the speed is 100/s, not 100/61 s
    assert p.speed == 100.0 and fmt_duration(p.left) == "?"
    assert "? left" in out.getvalue().splitlines()[-1]
    clock[0] += 9.0
    p.report("b0", 1000)  # 10 s measured: 1000 robot-ticks at 100/s, 99,000 left
    assert p.left == 990.0
    assert "16m30s left" in out.getvalue().splitlines()[-1]
