"""Logger hooks: what a run tells the outside while it goes (docs/design.md "Loggers").

A logger is any object with some of these four methods; each receives one
plain dict (JSON-able values only):

- ``evaluation_finished(record)``: one robot's evaluation, a row of the
  ``evaluations`` table (its columns: ``treatment``, ``replicate``, ``robot``,
  ``tick``, ``score``, ...);
- ``window_finished(record)``: a window of the runner (a row of the
  ``windows`` table: ``treatment``, ``replicate``, ``window``, ``tick_first``,
  ``tick_last``, ``performance``); for ``evolve`` an evaluation period of all
  robots (``treatment``, ``replicate``, ``window``, ``tick_first``,
  ``tick_last``, ``performance``: the mean score of its robots);
- ``migration(record)``: one migration (``treatment``, ``replicate``, ``tick``,
  ``origin``, ``destination``);
- ``run_finished(summary)``: one run (``treatment``, ``replicate``) is finished.

Methods a logger lacks are skipped; :class:`Logger` is a base class whose
methods do nothing. ``evolve`` calls the hooks as things happen;
``run_experiment`` runs its batches in worker processes, so it calls them in
the coordinating process when a batch has finished and its files are written,
from those files, in plan order. A logger that raises stops the run (its error
is the user's: one line).

Built in: :class:`StdoutLogger` (a line per window and per finished run) and
:class:`CSVLogger` (one CSV file per hook, appended, header once). TensorBoard
or MLflow take a few lines on top of :class:`Logger` (README, "Loggers").
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Protocol, TextIO, runtime_checkable

from swarmevo.errors import UsageError

__all__ = ["HOOKS", "CSVLogger", "Hooks", "Logger", "LoggerProtocol", "StdoutLogger"]

HOOKS = ("evaluation_finished", "window_finished", "migration", "run_finished")


@runtime_checkable
class LoggerProtocol(Protocol):
    """The shape of a logger (every method optional in practice, see the module docstring)."""

    def evaluation_finished(self, record: dict) -> None: ...
    def window_finished(self, record: dict) -> None: ...
    def migration(self, record: dict) -> None: ...
    def run_finished(self, summary: dict) -> None: ...


class Logger:
    """A logger that does nothing: subclass it and override what you need."""

    def evaluation_finished(self, record: dict) -> None:
        pass

    def window_finished(self, record: dict) -> None:
        pass

    def migration(self, record: dict) -> None:
        pass

    def run_finished(self, summary: dict) -> None:
        pass


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist") and getattr(value, "ndim", 0) > 0:
        return value.tolist()
    if hasattr(value, "item") and not isinstance(value, (list, dict, str)):
        try:
            return value.item()
        except (ValueError, AttributeError):
            return value
    return value


class Hooks:
    """The loggers of one run, called hook by hook (a missing method is skipped)."""

    def __init__(self, loggers: Iterable[Any] | None) -> None:
        self.loggers = list(loggers or ())
        for lg in self.loggers:
            if not any(callable(getattr(lg, h, None)) for h in HOOKS):
                raise UsageError(f"{type(lg).__name__} is not a logger: it has none of "
                                 f"{', '.join(HOOKS)}")
        self._by_hook = {h: [getattr(lg, h) for lg in self.loggers
                             if callable(getattr(lg, h, None))] for h in HOOKS}

    def __bool__(self) -> bool:
        return bool(self.loggers)

    def wants(self, hook: str) -> bool:
        return bool(self._by_hook[hook])

    def call(self, hook: str, record: dict) -> None:
        fns = self._by_hook[hook]
        if fns:
            rec = {k: _plain(v) for k, v in record.items()}
            for fn in fns:
                fn(dict(rec))


class StdoutLogger(Logger):
    """A line per window (every ``every``-th) and per finished run, on ``stream``."""

    def __init__(self, every: int = 1, stream: TextIO | None = None) -> None:
        self.every = max(1, int(every))
        self.stream = stream

    def _print(self, text: str) -> None:
        print(text, file=self.stream or sys.stdout, flush=True)

    def window_finished(self, record: dict) -> None:
        if record["window"] % self.every == 0:
            self._print(f"{record['treatment']} #{record['replicate']} window "
                        f"{record['window']} (ticks {record['tick_first']}-"
                        f"{record['tick_last']}): performance {record['performance']:.4g}")

    def run_finished(self, summary: dict) -> None:
        rest = ", ".join(f"{k} {v}" for k, v in summary.items()
                         if k not in ("treatment", "replicate"))
        self._print(f"{summary['treatment']} #{summary['replicate']} finished: {rest}")


class CSVLogger(Logger):
    """``folder/<hook>.csv`` per hook (``evaluations.csv``, ``windows.csv``,
    ``migrations.csv``, ``runs.csv``), appended, with a header when a file is new."""

    FILES = {"evaluation_finished": "evaluations.csv", "window_finished": "windows.csv",
             "migration": "migrations.csv", "run_finished": "runs.csv"}

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._writers: dict[str, tuple[Any, Any, list[str]]] = {}

    def _write(self, hook: str, record: dict) -> None:
        if hook not in self._writers:
            path = self.folder / self.FILES[hook]
            new = not path.exists() or path.stat().st_size == 0
            fh = open(path, "a", newline="", encoding="utf-8")  # noqa: SIM115 - kept open
            writer = csv.DictWriter(fh, fieldnames=list(record), extrasaction="ignore")
            if new:
                writer.writeheader()
            self._writers[hook] = (fh, writer, list(record))
        fh, writer, _ = self._writers[hook]
        writer.writerow(record)
        fh.flush()

    def evaluation_finished(self, record: dict) -> None:
        self._write("evaluation_finished", record)

    def window_finished(self, record: dict) -> None:
        self._write("window_finished", record)

    def migration(self, record: dict) -> None:
        self._write("migration", record)

    def run_finished(self, summary: dict) -> None:
        self._write("run_finished", summary)

    def close(self) -> None:
        for fh, _, _ in self._writers.values():
            fh.close()
        self._writers.clear()
