"""Kill -9 during a run and during a result write, Ctrl-C, then resume: identical results.

The runs happen in subprocesses; the tests poll for checkpoint files and then
kill, so they do not depend on timing beyond "a checkpoint exists".
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmevo.experiment import load_experiment, run_experiment

from .helpers import assert_same_results, write_tiny

pytestmark = pytest.mark.slow  # kills worker processes

SCRIPT = """
import os, signal, sys
from pathlib import Path
from swarmevo.experiment import load_experiment, run_experiment, storage

def main():
    exp_file, out, mode, workers = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    if mode == "kill-on-write":
        patch()
    run_experiment(load_experiment(exp_file), out, workers=workers, quiet=True,
                   checkpoint_seconds=0, batch_size=3)


def patch():
    import swarmevo.io.files as sio

    real = sio._replace
    def replace(src, dst):
        # die after the temporary is complete, before the rename: the worst moment
        if Path(dst).name == "windows.parquet":
            os.kill(os.getpid(), signal.SIGKILL)
        real(src, dst)
    sio._replace = replace


if __name__ == "__main__":  # worker processes are spawned and import this file
    main()
"""
TICKS = 40_000  # 16 evaluations per run: long enough to be caught between checkpoints


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kill")
    exp_file = write_tiny(folder, ticks=TICKS, window=5000)
    script = folder / "run.py"
    script.write_text(SCRIPT)
    ref = folder / "ref"
    run_experiment(load_experiment(exp_file), ref, workers=1, quiet=True)
    return folder, exp_file, script, ref


def _start(setup, out: Path, mode: str, workers: int = 1) -> subprocess.Popen:
    folder, exp_file, script, _ = setup
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, str(script), str(exp_file), str(out), mode,
                             str(workers)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, text=True)


def _wait_for(proc: subprocess.Popen, condition, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"run ended (rc {proc.returncode}) before the condition: {err[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("timed out waiting for a checkpoint")
        time.sleep(0.01)


def test_sigkill_during_run_then_resume(setup, tmp_path):
    out = tmp_path / "killed"
    proc = _start(setup, out, "run")
    # the first batch finished and the second has a checkpoint: kill in the middle
    _wait_for(proc, lambda: (out / "manifest.json").exists()
              and (out / "checkpoints" / "main-0001.npz").exists())
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    summary = run_experiment(load_experiment(setup[1]), out, workers=1, quiet=True)
    assert 0 < summary.ran_now < summary.runs  # finished runs were skipped
    assert_same_results(setup[3], out)
    assert not list((out / "checkpoints").glob("*.npz"))


def test_sigkill_during_result_write_then_resume(setup, tmp_path):
    out = tmp_path / "killed-writing"
    proc = _start(setup, out, "kill-on-write")
    proc.wait(timeout=120)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "windows.parquet").exists()  # never a half file under the real name
    assert list(out.glob(".windows.parquet.tmp-*"))  # the complete temporary, not renamed
    run_experiment(load_experiment(setup[1]), out, workers=1, quiet=True)
    assert not list(out.rglob("*.tmp-*"))
    assert_same_results(setup[3], out)


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sigkill_of_the_parent_leaves_no_worker_behind(setup, tmp_path):
    out = tmp_path / "orphans"
    proc = _start(setup, out, "run", workers=2)
    _wait_for(proc, lambda: (out / "checkpoints" / "main-0000.npz").exists())
    children = _children(proc.pid)
    assert children
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 60
    while any(_alive(c) for c in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(c) for c in children)
    run_experiment(load_experiment(setup[1]), out, workers=2, quiet=True)
    assert_same_results(setup[3], out)


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_cleanly_then_resume(setup, tmp_path, workers):
    out = tmp_path / "interrupted"
    proc = _start(setup, out, "run", workers=workers)
    # the first batch's first checkpoint: at least 15 evaluation periods are left
    _wait_for(proc, lambda: (out / "checkpoints" / "main-0000.npz").exists())
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "stopped" in err and "resume" in err
    assert list((out / "checkpoints").glob("*.npz"))
    run_experiment(load_experiment(setup[1]), out, workers=workers, quiet=True)
    assert_same_results(setup[3], out)
