"""Rate-limited warnings, and progress lines for long-running processes.

A flood of bad messages must not become a flood of log lines:

:class:`LogLimiter` lets at most ``burst`` lines of each kind (each message
template) through per ``period`` seconds; what it holds back is counted and
reported in the next line of that kind that goes through ("... and N more
like it"). The counters of rejected messages are kept elsewhere and stay
exact. :class:`Progress` says when the next periodic progress line of a
server, robot or swarm is due (every ``every`` seconds), so a run that is not
watched on a terminal still shows in its log that it is alive and how far it is.
"""

from __future__ import annotations

import logging
import time

__all__ = ["PROGRESS_SECONDS", "LogLimiter", "Progress"]

PROGRESS_SECONDS = 10.0


class LogLimiter:
    def __init__(self, logger: logging.Logger, *, burst: int = 10, period: float = 10.0,
                 clock=time.monotonic) -> None:
        self.logger, self.burst, self.period, self.clock = logger, burst, period, clock
        self._kinds: dict[str, list] = {}  # template -> [window start, sent, suppressed]

    @property
    def suppressed(self) -> int:
        """Lines held back since the last line of their kind went through."""
        return sum(k[2] for k in self._kinds.values())

    def warning(self, msg: str, *args: object) -> bool:
        """Log ``msg % args`` unless over the limit for ``msg``; True if it was logged."""
        now = self.clock()
        kind = self._kinds.get(msg)
        if kind is None:
            if len(self._kinds) >= 256:  # templates are constants; never grow without bound
                self._kinds.clear()
            kind = self._kinds[msg] = [-float("inf"), 0, 0]
        if now - kind[0] >= self.period:
            kind[0], kind[1] = now, 0
        if kind[1] >= self.burst:
            kind[2] += 1
            return False
        kind[1] += 1
        if kind[2]:
            msg = f"{msg} (and {kind[2]} more like it not logged)"
            kind[2] = 0
        self.logger.warning(msg, *args)
        return True


class Progress:
    """``due()`` is True once every ``every`` seconds (the first time after ``every``)."""

    def __init__(self, every: float = PROGRESS_SECONDS, clock=time.monotonic) -> None:
        self.every, self.clock = every, clock
        self._next = clock() + every

    def due(self) -> bool:
        now = self.clock()
        if now < self._next:
            return False
        self._next = now + self.every
        return True
