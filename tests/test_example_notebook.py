"""examples/notebook.py runs from start to end (executed, not just present) and writes
only where it is told."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "notebook.py"


def test_the_notebook_script_runs_an_island_and_a_small_arena_experiment(tmp_path):
    env = {**os.environ, "SWARMEVO_NOTEBOOK_OUT": str(tmp_path / "nb"),
           "SWARMEVO_NOTEBOOK_EVALUATIONS": "60"}
    result = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True,
                            timeout=1200, env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "toy task: best initial" in result.stdout
    assert "4/4 runs finished" in result.stdout
    report = tmp_path / "nb" / "small" / "report"
    assert (report / "report.md").is_file() and (report / "performance.png").is_file()
    logs = tmp_path / "nb" / "logs"
    assert (logs / "windows.csv").is_file() and (logs / "runs.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nb"]  # nothing elsewhere
