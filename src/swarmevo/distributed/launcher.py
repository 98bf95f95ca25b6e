"""``swarm()``: an arena server and N robot processes on this machine, supervised, stopped cleanly.

Every process is a child of this one (``python -m swarmevo.distributed``); on
any way out (the run ends, an error, Ctrl-C, SIGTERM, a timeout, every robot
dead) each child still alive gets SIGTERM, then SIGKILL after ``grace``
seconds, so none is left behind. Inputs are checked before anything starts;
the swarm's key pairs are made in ``OUT/keys`` (kept, so a rerun resumes with
the same keys) and every process speaks CURVE (docs/wire-format.md,
"Security") unless ``insecure``.
"""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from swarmevo.distributed.api import (
    arena_config,
    read_start,
    robot_seed,
    robot_settings,
    treatment_settings,
)
from swarmevo.distributed.brain import load_checkpoint
from swarmevo.distributed.logs import PROGRESS_SECONDS, Progress
from swarmevo.distributed.security import (
    KeyPair,
    SwarmFile,
    check_address,
    check_loopback,
    make_keys,
)
from swarmevo.errors import SwarmError

__all__ = ["Swarm", "SwarmFailed", "free_port", "swarm", "swarm_keys"]


class SwarmFailed(RuntimeError):
    """A child process of the swarm failed (the summary says which)."""

log = logging.getLogger(__name__)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free now (the OS picks it)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class Swarm:
    """The processes of one swarm; a context manager that always cleans up."""

    def __init__(self, out: str | Path, bind: str | None = None, *,
                 secure: bool = False) -> None:
        """``secure``: give every process its key from ``OUT/keys`` (made by
        :func:`swarm_keys`); otherwise they run ``insecure`` on loopback."""
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.bind = bind or f"tcp://127.0.0.1:{free_port()}"
        self.secure = secure
        self.server: subprocess.Popen | None = None
        self.robots: dict[int, subprocess.Popen] = {}
        self._env = dict(os.environ, PYTHONUNBUFFERED="1")

    def _security(self, name: str) -> dict[str, Any]:
        if not self.secure:
            return {"insecure": True}
        keys = self.out / "keys"
        return {"key": str(keys / f"{name}.key"), "swarm": str(keys / "swarm.json")}

    def _spawn(self, role: str, kwargs: dict, name: str, script: str | None = None
               ) -> subprocess.Popen:
        log_file = (self.out / f"{name}.log").open("ab")
        entry = ["-m", "swarmevo.distributed"] if script is None else [script]
        cmd = [sys.executable, *entry, role, json.dumps(kwargs), str(self.out / f"{name}.json")]
        try:
            return subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=self._env)
        finally:
            log_file.close()  # the child holds its own descriptor

    def start_server(self, **kwargs: Any) -> subprocess.Popen:
        kwargs.setdefault("summary", str(self.out / "server-summary.json"))
        kwargs = {**self._security("server"), **kwargs}
        self.server = self._spawn("server", {"bind": self.bind, **kwargs}, "server")
        return self.server

    def start_robot(self, k: int, script: str | None = None, **kwargs: Any) -> subprocess.Popen:
        """Robot ``k``; ``script`` replaces ``-m swarmevo.distributed`` (fault injection in tests)."""
        kwargs.setdefault("checkpoint", str(self.out / f"robot-{k}.checkpoint.json"))
        kwargs.setdefault("log_path", str(self.out / f"robot-{k}.evaluations.jsonl"))
        kwargs.setdefault("slot", k)
        kwargs = {**self._security(f"robot-{k}"), **kwargs}
        self.robots[k] = self._spawn("robot", {"connect": self.bind, **kwargs}, f"robot-{k}",
                                     script)
        return self.robots[k]

    def kill_robot(self, k: int) -> None:
        p = self.robots[k]
        p.kill()
        p.wait(10)

    def wait_server(self, timeout: float | None) -> int | None:
        try:
            return self.server.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def codes(self) -> dict[str, int | None]:
        """Exit codes so far (None: still running)."""
        procs = {f"robot-{k}": p for k, p in self.robots.items()}
        if self.server is not None:
            procs["server"] = self.server
        return {name: p.poll() for name, p in procs.items()}

    def stop(self, grace: float = 5.0) -> dict[str, int | None]:
        procs = {f"robot-{k}": p for k, p in self.robots.items()}
        if self.server is not None:
            procs["server"] = self.server
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + grace
        for p in procs.values():
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        return {name: p.returncode for name, p in procs.items()}

    def __enter__(self) -> Swarm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def swarm_keys(out: str | Path, robots: int) -> Path:
    """Keys of a local swarm in ``OUT/keys``: kept if they fit ``robots``, else made."""
    keys = Path(out) / "keys"
    names = [f"robot-{k}" for k in range(robots)]
    try:
        members = SwarmFile.load(keys / "swarm.json")
        for n in ["server", *names]:
            KeyPair.load(keys / f"{n}.key")
        if all(n in members.robots for n in names):
            return keys
    except (OSError, ValueError):
        pass
    make_keys(keys, names, force=True)
    return keys


def _robot_options(robot_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The robots' keyword arguments with their ``[ea]`` settings resolved
    once (``ea`` and the loose keys of the same names) into one ``ea`` table,
    so every robot process gets the same validated settings."""
    from swarmevo.algorithms.settings import EASettings

    rest = {k: v for k, v in robot_kwargs.items() if k not in EASettings.model_fields}
    keys = {k: v for k, v in robot_kwargs.items() if k in EASettings.model_fields}
    settings = robot_settings(rest.pop("ea", None), **keys)
    return {**rest, "ea": settings.model_dump(mode="json")}


def _check_inputs(robots: int, options: dict[str, Any], out: Path,
                  arena: dict[str, Any] | None) -> None:
    """What would make the server or every robot die at once, found before anything starts."""
    if robots < 1:
        raise SwarmError("--robots must be at least 1")
    arena_config(arena, robots)
    settings = robot_settings(options["ea"])
    algorithm = options.get("algorithm", "paper")
    fingerprint = treatment_settings(settings, algorithm, options.get("network", "H"),
                                     options.get("structural", True),
                                     options.get("recombination", True))
    population = options.get("population")
    if population is not None and not Path(population).is_file():
        raise SwarmError(f"population file {population} does not exist")
    read_start(population, algorithm, settings)
    for k in range(robots):  # a checkpoint to resume from must fit these settings
        ckpt = Path(options.get("checkpoint") or out / f"robot-{k}.checkpoint.json")
        if ckpt.exists():
            load_checkpoint(ckpt, algorithm, fingerprint)


def _progress_line(out: Path, robots: int) -> str:
    """``swarm: tick T; evaluations 3, 3, 2, 3`` from the files the processes write
    (the server log's last progress line, the robots' ``evaluations.jsonl``)."""
    tick = "not started"
    try:
        with (out / "server.log").open("rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 8192))
            ticks = re.findall(rb"INFO tick (\d+) \(", f.read())
        if ticks:
            tick = f"tick {int(ticks[-1])}"
    except OSError:
        pass
    counts = []
    for k in range(robots):
        try:
            with (out / f"robot-{k}.evaluations.jsonl").open("rb") as f:
                counts.append(str(sum(1 for _ in f)))
        except OSError:
            counts.append("0")
    return f"swarm: {tick}; evaluations {', '.join(counts)}"


class _Signalled(Exception):
    pass


def swarm(*, robots: int = 4, seed: int = 0, ticks: int | None = None,
          out: str | Path = "runs/swarm", bind: str | None = None, realtime: bool = False,
          rate: float = 50.0, arena: dict[str, Any] | None = None, timeout: float | None = None,
          insecure: bool = False, poll: float = 0.2, publish: str | None = None,
          progress=None, progress_seconds: float = PROGRESS_SECONDS,
          **robot_kwargs: Any) -> dict[str, Any]:
    """Start a server and ``robots`` robot processes, supervise them until the
    server ends (after ``ticks`` ticks, Ctrl-C, SIGTERM or ``timeout``
    seconds) or every robot has died, then stop everything.

    Robot ``k`` gets seed ``robot_seed(seed, k)`` and writes
    ``OUT/robot-k.{log,json,checkpoint.json,evaluations.jsonl}``; the server
    writes ``OUT/server.log`` and ``OUT/server-summary.json``. Other keyword
    arguments go to every :func:`~swarmevo.distributed.api.robot` (``ea`` and
    the ``[ea]`` keys are resolved here, once, and checked with the arena,
    the population file and any checkpoints to resume before anything starts). ``publish``:
    the server also publishes its scenes there for ``swarmevo view --connect``.
    Returns the server summary, each process's exit code and ``failed``: the
    processes that ended with an error (empty when all went well).
    ``progress``: called with a line (the world's tick, each robot's
    evaluations so far) every ``progress_seconds`` (default: the log).
    """
    out = Path(out)
    if bind is not None:
        check_address(bind, "--bind", bind=True)
        if insecure:
            check_loopback(bind, "--bind")
    if publish is not None:
        check_address(publish, "--publish", bind=True)
        if insecure:
            check_loopback(publish, "--publish")
    options = _robot_options(robot_kwargs)
    _check_inputs(robots, options, out, arena)
    if not insecure:
        swarm_keys(out, robots)
    (out / "server-summary.json").unlink(missing_ok=True)  # a previous run's
    stopped_by: list[str] = []
    previous: dict[int, Any] = {}

    def on_signal(signum: int, _frame: Any) -> None:
        raise _Signalled(signal.Signals(signum).name)

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGINT):
            previous[sig] = signal.signal(sig, on_signal)
    try:
        with Swarm(out, bind, secure=not insecure) as s:
            s.start_server(seed=seed, ticks=ticks, realtime=realtime, rate=rate, robots=robots,
                           arena=arena, **({} if publish is None else {"publish": publish}))
            for k in range(robots):
                s.start_robot(k, seed=robot_seed(seed, k), **options)
            try:
                deadline = None if timeout is None else time.monotonic() + timeout
                every = Progress(progress_seconds)
                while s.server.poll() is None:
                    if every.due():
                        (progress or log.info)(_progress_line(out, robots))
                    codes = s.codes()
                    dead = [n for n, c in codes.items() if n != "server" and c is not None]
                    if len(dead) == robots:
                        log.error("every robot has exited (%s): stopping the swarm",
                                  ", ".join(f"{n}: {codes[n]}" for n in dead))
                        stopped_by.append("robots")
                        break
                    if deadline is not None and time.monotonic() > deadline:
                        stopped_by.append("timeout")
                        break
                    time.sleep(poll)
                if not stopped_by and s.server.returncode == 0:
                    # The server's "stop" ends the robots; give them a moment to save.
                    until = time.monotonic() + 10
                    for p in s.robots.values():
                        try:
                            p.wait(max(0.1, until - time.monotonic()))
                        except subprocess.TimeoutExpired:
                            pass
            except (KeyboardInterrupt, _Signalled) as e:
                log.info("interrupted (%s): stopping the swarm", e or "SIGINT")
                stopped_by.append(str(e) or "SIGINT")
            ended = {n: c for n, c in s.codes().items() if c is not None}  # on their own
            codes = s.stop()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    summary_file = out / "server-summary.json"
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    # a failure: a process that ended by itself with an error; the ones we
    # stopped (SIGTERM, SIGKILL after the grace period) did not fail, nor did
    # those that a Ctrl-C of the terminal reached first (they end with 143)
    signalled = any(w in ("SIGTERM", "SIGINT") for w in stopped_by)
    failed = sorted(n for n, c in ended.items() if c != 0 and not (signalled and c == 143))
    return {**summary, "exit_codes": codes, "failed": failed, "stopped_by": stopped_by,
            "out": str(out)}
