"""``swarm()``: an arena server and N robot processes on this machine, stopped cleanly.

Every process is a child of this one (``python -m swarmevo.distributed``); on
any way out (the run ends, an error, Ctrl-C, a timeout) each child still alive
gets SIGTERM, then SIGKILL after ``grace`` seconds, so none is left behind.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from swarmevo.distributed.api import robot_seed

__all__ = ["Swarm", "free_port", "swarm"]

log = logging.getLogger(__name__)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free now (the OS picks it)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class Swarm:
    """The processes of one swarm; a context manager that always cleans up."""

    def __init__(self, out: str | Path, bind: str | None = None) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.bind = bind or f"tcp://127.0.0.1:{free_port()}"
        self.server: subprocess.Popen | None = None
        self.robots: dict[int, subprocess.Popen] = {}
        self._env = dict(os.environ, PYTHONUNBUFFERED="1")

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
        self.server = self._spawn("server", {"bind": self.bind, **kwargs}, "server")
        return self.server

    def start_robot(self, k: int, script: str | None = None, **kwargs: Any) -> subprocess.Popen:
        """Robot ``k``; ``script`` replaces ``-m swarmevo.distributed`` (fault injection in tests)."""
        kwargs.setdefault("checkpoint", str(self.out / f"robot-{k}.checkpoint.json"))
        kwargs.setdefault("log_path", str(self.out / f"robot-{k}.evaluations.jsonl"))
        kwargs.setdefault("slot", k)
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


def swarm(*, robots: int = 4, seed: int = 0, ticks: int | None = None,
          out: str | Path = "runs/swarm", bind: str | None = None, realtime: bool = False,
          rate: float = 50.0, arena: dict[str, Any] | None = None, timeout: float | None = None,
          **robot_kwargs: Any) -> dict[str, Any]:
    """Start a server and ``robots`` robot processes, wait for the server to end
    (after ``ticks`` ticks, or Ctrl-C, or ``timeout`` seconds), stop everything.

    Robot ``k`` gets seed ``robot_seed(seed, k)`` and writes
    ``OUT/robot-k.{log,json,checkpoint.json,evaluations.jsonl}``; the server
    writes ``OUT/server.log`` and ``OUT/server-summary.json``. Other keyword
    arguments go to every :func:`~swarmevo.distributed.api.robot`.
    Returns the server summary plus each process's exit code.
    """
    with Swarm(out, bind) as s:
        s.start_server(seed=seed, ticks=ticks, realtime=realtime, rate=rate, robots=robots,
                       arena=arena)
        for k in range(robots):
            s.start_robot(k, seed=robot_seed(seed, k), **robot_kwargs)
        try:
            s.wait_server(timeout)
        except KeyboardInterrupt:
            log.info("interrupted: stopping the swarm")
        # The server's "stop" ends the robots; give them a moment to save.
        for p in s.robots.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                pass
        codes = s.stop()
    summary_file = Path(out) / "server-summary.json"
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    return {**summary, "exit_codes": codes, "out": str(out)}
