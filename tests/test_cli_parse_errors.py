"""A command line the parser refuses is one line and exit 2 (docs/spec.md §4.9)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize(("args", "words"), [
    (["run", "quick", "--seed", "1e23"], "Invalid value for '--seed'"),
    (["run", "quick", "--bogus"], "No such option: --bogus"),
    (["report"], "Missing argument"),
    (["nosuchcommand"], "No such command"),
])
def test_a_refused_command_line_is_one_line_and_exit_2(args, words):
    out = subprocess.run([sys.executable, "-m", "swarmevo", *args], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarmevo: error: ") and words in lines[0], \
        out.stderr


def test_help_is_still_help():
    out = subprocess.run([sys.executable, "-m", "swarmevo", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and "Usage" in out.stdout
