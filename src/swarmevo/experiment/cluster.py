"""The same batches on a Dask distributed cluster.

Needs the ``cluster`` extra (``dask[distributed]``) and an output folder that
every worker can reach at the same path (a shared file system): workers write
checkpoints and per-run parts there, this process writes the manifest and the
combined files. A batch whose worker is lost is rescheduled by Dask and, since
a batch always starts from its checkpoint when there is one, continues from
its last checkpoint. Results are identical to a local run because every stream
is keyed by the run (see :mod:`swarmevo.experiment.plan`).

Ctrl-C sets a named Dask ``Event``; workers poll it between evaluation periods
(at most every few seconds), checkpoint and return. Progress is counted in
whole batches (workers send nothing while a batch runs).
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable

from swarmevo.errors import UsageError

POLL_SECONDS = 2.0


def _client(scheduler):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - the extra is installed in our environments
        raise UsageError("--scheduler needs Dask: pip install 'swarmevo[cluster]'") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    if hasattr(scheduler, "scheduler_address"):  # a LocalCluster or another cluster object
        return Client(scheduler), True
    try:
        return Client(str(scheduler), timeout="20s"), True
    except (OSError, TimeoutError) as err:
        raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from None


def _dask_job(job: dict, stop_name: str) -> tuple[str, bool]:
    """Runs on a worker: one batch, stopping when the named event is set."""
    from distributed import Event
    from swarmevo.experiment.local import run_job

    event = Event(stop_name)
    last = [0.0, False]
    try:  # the compiled kernel uses as many threads as this Dask worker has, no more
        import numba

        from distributed import get_worker

        numba.set_num_threads(max(1, min(get_worker().state.nthreads,
                                         numba.config.NUMBA_NUM_THREADS)))
    except (ImportError, ValueError, AttributeError):
        pass

    def should_stop() -> bool:
        now = time.monotonic()
        if now - last[0] >= POLL_SECONDS:
            last[0], last[1] = now, bool(event.is_set())
        return last[1]

    return job["batch"].batch_id, run_job(job, should_stop, None)


def cluster_threads(scheduler) -> int:
    """Worker threads of the cluster (to size the batches), at least 1."""
    client, own = _client(scheduler)
    try:
        return max(1, sum(client.nthreads().values()))
    finally:
        if own:
            client.close()


def execute_dask(jobs: list[dict], scheduler, stop, on_done: Callable[[dict, bool], None],
                 progress: Callable[[str, int], None] | None = None,
                 retries: int = 3, idle: Callable[[], None] | None = None) -> None:
    """Submit every job, hand each result to ``on_done`` as it arrives (``idle``
    is called while none does)."""
    from distributed import Event, as_completed

    client, own = _client(scheduler)
    stop_name = f"swarmevo-stop-{uuid.uuid4().hex}"
    event = Event(stop_name, client=client)
    by_id = {job["batch"].batch_id: job for job in jobs}
    try:
        futures = [client.submit(_dask_job, job, stop_name, pure=False, retries=retries,
                                 key=f"swarmevo-{job['batch'].batch_id}-{uuid.uuid4().hex[:8]}")
                   for job in jobs]
        pending = as_completed(futures)
        error = None
        signalled = False
        while not pending.is_empty():
            if stop.is_set() and not signalled:
                event.set()
                signalled = True
            batch = pending.next_batch(block=False)
            if not batch:
                if idle is not None:
                    idle()
                time.sleep(0.25)
                continue
            for fut in batch:
                try:
                    batch_id, finished = fut.result()
                except Exception as err:
                    error = error or err
                    event.set()
                    signalled = True
                    continue
                if finished and progress is not None:  # Dask reports whole batches only
                    progress(batch_id, 0)
                    progress(batch_id, by_id[batch_id]["exp"].ticks)
                on_done(by_id[batch_id], finished)
        if error is not None:
            raise error
    finally:
        if own:
            client.close()
