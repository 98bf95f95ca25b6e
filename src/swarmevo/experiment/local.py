"""Running batches on this machine: in this process, or in worker processes.

Workers are started with ``spawn`` (forking a process that already runs
Numba's thread pool is unsafe) and ignore SIGINT: Ctrl-C reaches the parent,
which sets a shared stop event; every worker then checkpoints at the end of its
current evaluation period and returns. A worker whose parent died (``kill -9``)
notices between periods and stops the same way, so no orphan keeps writing.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from swarmevo.experiment.storage import ResultsDir
from swarmevo.experiment.worker import BatchRunner

DoneFn = Callable[[dict, bool], None]  # (job, finished?)
ProgressFn = Callable[[str, int], None]


def run_job(job: dict, should_stop: Callable[[], bool], progress: ProgressFn | None) -> bool:
    """Run (or resume) one batch job; True when its runs are finished and written."""
    prepared = job.get("prepared_root")
    runner = BatchRunner(job["exp"], job["batch"], ResultsDir(Path(job["root"])),
                         Path(prepared) if prepared else None)
    return runner.run(should_stop, progress, job["checkpoint_seconds"])


class StopFlag:
    """Ctrl-C handling of the coordinating process: the first Ctrl-C asks for a
    clean stop, the second one aborts at once (the default behaviour)."""

    def __init__(self, quiet: bool = False) -> None:
        self.event = threading.Event()
        self.quiet = quiet
        self._old = None

    def __enter__(self) -> StopFlag:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.event.is_set():
            raise KeyboardInterrupt
        self.event.set()
        if not self.quiet:
            print("\n[swarmevo] stopping after the current evaluation period (Ctrl-C again "
                  "to abort at once)", flush=True)

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)

    def is_set(self) -> bool:
        return self.event.is_set()


def execute_in_process(jobs: list[dict], stop: StopFlag, on_done: DoneFn,
                       progress: ProgressFn | None) -> None:
    for job in jobs:
        if stop.is_set():
            return
        on_done(job, run_job(job, stop.is_set, progress))


# -- worker processes ----------------------------------------------------------------

_STOP = None
_QUEUE = None
_PARENT = None


_BUSY = threading.Event()


def _init_worker(stop_event, progress_queue, threads: int, parent: int) -> None:
    global _STOP, _QUEUE, _PARENT
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _STOP, _QUEUE, _PARENT = stop_event, progress_queue, parent
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    threading.Thread(target=_watch_parent, daemon=True).start()


def _parent_gone() -> bool:
    return os.getppid() != _PARENT


def _watch_parent() -> None:
    # An idle worker whose parent was killed would wait for work forever; a busy
    # one stops at its next period boundary (checkpoint first) and exits then.
    while True:
        time.sleep(1.0)
        if _parent_gone() and not _BUSY.is_set():
            os._exit(0)


def _worker_should_stop() -> bool:
    return _STOP.is_set() or _parent_gone()


def _worker_progress(batch_id: str, tick: int) -> None:
    try:
        _QUEUE.put_nowait((batch_id, tick))
    except Exception:  # a full or closed queue only costs a progress update
        pass


def _pool_job(job: dict) -> tuple[str, bool]:
    _BUSY.set()
    try:
        return job["batch"].batch_id, run_job(job, _worker_should_stop, _worker_progress)
    finally:
        _BUSY.clear()
        if _parent_gone():
            os._exit(0)  # nobody is left to take the result


SPAWN_GUARD_HINT = ("worker processes are started with spawn, which imports the main script "
                    "again in each of them: put the code that starts the run under "
                    "`if __name__ == \"__main__\":` (or pass workers=1)")


def _has_main_guard(source: str) -> bool:
    import ast

    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return True  # cannot tell: let spawn say so
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Compare):
            names = [node.test.left, *node.test.comparators]
            if any(isinstance(n, ast.Name) and n.id == "__name__" for n in names) and \
                    any(isinstance(n, ast.Constant) and n.value == "__main__" for n in names):
                return True
    return False


def check_spawn_guard() -> None:
    """A clear error where spawned workers would fail (docs/design.md "Workers").

    In a worker being started (the main script imported again as
    ``__mp_main__``) starting a run means the script has no guard; in the
    parent, a main script whose top level has no ``if __name__ == "__main__":``
    would start the run again in every worker. A notebook or ``python -c``
    has no main file and needs no guard.
    """
    import sys

    from swarmevo.errors import UsageError

    main = sys.modules.get("__main__")
    if mp.parent_process() is not None and getattr(main, "__name__", "") == "__mp_main__":
        raise UsageError(f"a worker process started a run: {SPAWN_GUARD_HINT}")
    path = getattr(main, "__file__", None)
    if not path or not str(path).endswith(".py") or getattr(main, "__spec__", None) is not None:
        return  # no script (notebook, -c) or a module run with -m (its own guard)
    try:
        source = Path(path).read_text("utf-8")
    except (OSError, UnicodeDecodeError):
        return
    if not _has_main_guard(source):
        raise UsageError(f"{Path(path).name} has no `if __name__ == \"__main__\":`; "
                         f"{SPAWN_GUARD_HINT}")


def execute_pool(jobs: list[dict], workers: int, stop: StopFlag, on_done: DoneFn,
                 progress: ProgressFn | None, idle: Callable[[], None] | None = None) -> None:
    """Run the jobs on ``workers`` spawned processes, sharing the cores between them
    (:func:`check_spawn_guard` first); ``idle`` is called between waits."""
    check_spawn_guard()
    ctx = mp.get_context("spawn")
    stop_event, q = ctx.Event(), ctx.Queue()
    n = max(1, min(workers, len(jobs)))
    threads = max(1, (os.cpu_count() or 1) // n)
    by_id = {job["batch"].batch_id: job for job in jobs}
    pool = ProcessPoolExecutor(n, mp_context=ctx, initializer=_init_worker,
                               initargs=(stop_event, q, threads, os.getpid()))
    try:
        _supervise(pool, jobs, by_id, stop, stop_event, q, on_done, progress, idle)
    except KeyboardInterrupt:
        # The second Ctrl-C: abort now. Killed workers lose only the work since
        # their last checkpoint, exactly like kill -9.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _supervise(pool, jobs, by_id, stop, stop_event, q, on_done, progress, idle=None) -> None:
    """Submit the jobs, pass progress on, hand results over, relay a stop request."""
    error: BaseException | None = None
    pending = {pool.submit(_pool_job, job) for job in jobs}
    while pending:
        if stop.is_set() and not stop_event.is_set():
            stop_event.set()
        done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
        _drain(q, progress)
        for fut in done:
            if fut.cancelled():
                continue
            try:
                batch_id, finished = fut.result()
            except Exception as err:  # stop the others cleanly, then re-raise
                error = error or err
                stop_event.set()
                continue
            on_done(by_id[batch_id], finished)
        if stop_event.is_set():
            for fut in pending:
                fut.cancel()  # not yet started: nothing to checkpoint
        if idle is not None:
            idle()
    _drain(q, progress)
    if error is not None:
        raise error


def _drain(q, progress: ProgressFn | None) -> None:
    while True:
        try:
            batch_id, tick = q.get_nowait()
        except (queue.Empty, OSError, EOFError, ValueError):
            return
        if progress is not None:
            progress(batch_id, tick)
