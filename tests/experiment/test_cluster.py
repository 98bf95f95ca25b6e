"""The Dask path on a LocalCluster: identical results, and a lost worker's batch
retried from its last checkpoint."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from swarmevo.experiment import load_experiment, run_experiment

from .helpers import assert_same_results, write_tiny

pytestmark = pytest.mark.slow  # a Dask LocalCluster

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as c:
        yield c


def test_dask_gives_the_local_results(cluster, tmp_path):
    exp = load_experiment(write_tiny(tmp_path))
    run_experiment(exp, tmp_path / "local", workers=1, quiet=True)
    run_experiment(exp, tmp_path / "dask", scheduler=cluster.scheduler_address, quiet=True,
                   batch_size=2)
    assert_same_results(tmp_path / "local", tmp_path / "dask")


def test_lost_worker_batch_resumes_from_checkpoint(cluster, tmp_path):
    exp = load_experiment(write_tiny(tmp_path, ticks=40_000, window=5000))
    run_experiment(exp, tmp_path / "local", workers=1, quiet=True)
    out = tmp_path / "dask"
    errors: list[BaseException] = []

    def run() -> None:
        try:
            run_experiment(exp, out, scheduler=cluster, quiet=True, batch_size=3,
                           checkpoint_seconds=0)
        except BaseException as err:  # re-raised in the test thread
            errors.append(err)

    thread = threading.Thread(target=run)
    thread.start()
    ckpt = out / "checkpoints" / "main-0000.npz"
    deadline = time.monotonic() + 120
    while not ckpt.exists() and thread.is_alive() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert ckpt.exists(), errors
    with distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
    for pid in pids.values():  # lose every worker: the batches must come back
        os.kill(pid, signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive() and not errors, errors
    assert_same_results(tmp_path / "local", out)
