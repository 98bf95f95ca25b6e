"""Was the machine quiet while a benchmark ran? (Linux; elsewhere nothing is reported.)

Speed figures are only comparable from a quiet machine: another process on
the same cores, or a hypervisor giving the cores to another guest (*steal*
time), lowers them without any change in the code. :class:`Quietness` reads
the system-wide CPU counters of ``/proc/stat`` and this process's own CPU time
before and after, and reports over that interval:

- ``machine_steal_fraction``: share of all CPU time the hypervisor gave to
  someone else;
- ``machine_others_busy_fraction``: share of all CPU time other processes
  (not this one or its children) were running.

Both should be near 0 for figures worth publishing; ``swarmevo bench`` warns
above :data:`NOISY`.
"""

from __future__ import annotations

import os
from pathlib import Path

#: above this share (of either kind) a benchmark's figures are flagged as noisy
NOISY = 0.05
_STAT = Path("/proc/stat")


def _cpu_ticks() -> tuple[int, int, int] | None:
    """(busy, steal, total) clock ticks of all CPUs since boot, or None."""
    try:
        first = _STAT.read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    if not first or first[0] != "cpu" or len(first) < 9:
        return None
    # user nice system idle iowait irq softirq steal [guest guest_nice: in user]
    user, nice, system, idle, iowait, irq, softirq, steal = (int(v) for v in first[1:9])
    busy = user + nice + system + irq + softirq
    return busy, steal, busy + idle + iowait + steal


def _own_ticks() -> float:
    t = os.times()
    return (t.user + t.system + t.children_user + t.children_system) * os.sysconf("SC_CLK_TCK")


class Quietness:
    """``with Quietness() as q: ...`` then ``q.result()``: the two fractions, or {}."""

    def __enter__(self) -> Quietness:
        self._start = _cpu_ticks()
        self._own = _own_ticks()
        self._end = None
        return self

    def __exit__(self, *exc) -> None:
        self._end = _cpu_ticks()
        self._own = _own_ticks() - self._own

    def result(self) -> dict[str, float]:
        if self._start is None or self._end is None:
            return {}
        busy, steal, total = (b - a for a, b in zip(self._start, self._end, strict=True))
        if total <= 0:
            return {}
        others = max(0.0, busy - self._own)
        return {"machine_steal_fraction": steal / total,
                "machine_others_busy_fraction": min(1.0, others / total)}


def warning(result: dict) -> str | None:
    """A one-line warning when the machine was not quiet during the benchmark."""
    steal = result.get("machine_steal_fraction", 0.0)
    others = result.get("machine_others_busy_fraction", 0.0)
    if steal <= NOISY and others <= NOISY:
        return None
    return (f"warning: the machine was not quiet ({steal:.0%} of the CPU time stolen by the "
            f"hypervisor, {others:.0%} used by other processes): these figures are low; "
            "measure again on a quiet machine before comparing them")
