"""A robot killed between its evaluation row and its checkpoint (distributed/brain.py).

At a boundary the robot appends the finished evaluation's row to
``evaluations.jsonl`` and then writes its checkpoint. A kill in between left a
row the resumed island does not know; the resumed robot redid that evaluation,
so the rows ran one ahead of its evaluation counter (seen once in CI, in
tests/distributed/test_faults.py). ``drop_orphan_rows`` makes the file agree
with the checkpoint before the robot goes on.
"""

from __future__ import annotations

import json

from swarmevo.distributed.brain import drop_orphan_rows


def _write(path, ticks, tail=""):
    path.write_text("".join(json.dumps({"robot": 3, "tick": t, "score": 1.0}) + "\n"
                            for t in ticks) + tail)


def _ticks(path):
    return [json.loads(line)["tick"] for line in path.read_text().splitlines()]


def test_rows_the_checkpoint_does_not_know_are_dropped(tmp_path):
    log = tmp_path / "robot-3.evaluations.jsonl"
    # killed after the row of the evaluation that started at 5000, before the
    # checkpoint of tick 7500 was written: the checkpoint on disk is of tick 5000
    _write(log, [0, 2500, 5000])
    assert drop_orphan_rows(log, 5000) == 1
    assert _ticks(log) == [0, 2500]
    assert not (tmp_path / "robot-3.evaluations.jsonl.tmp").exists()


def test_a_consistent_file_is_left_alone(tmp_path):
    log = tmp_path / "r.jsonl"
    _write(log, [0, 2500, 5000])
    before = log.read_bytes()
    assert drop_orphan_rows(log, 7500) == 0
    assert log.read_bytes() == before


def test_a_line_cut_off_by_the_kill_is_dropped(tmp_path):
    log = tmp_path / "r.jsonl"
    _write(log, [0, 2500], tail='{"robot": 3, "tick": 50')
    assert drop_orphan_rows(log, 7500) == 1
    assert _ticks(log) == [0, 2500]


def test_no_file_no_change(tmp_path):
    assert drop_orphan_rows(tmp_path / "absent.jsonl", 2500) == 0
    assert not (tmp_path / "absent.jsonl").exists()
