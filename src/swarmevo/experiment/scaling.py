"""``--scale F``: the same experiment, shorter (docs/spec.md §5.4).

Run lengths, schedule times, the window size and the analysis endpoints shrink
by F; the evaluation period (docs/spec.md §3: 2500 ticks) and the station and blink
timings (docs/spec.md §4) stay as they are, so a scaled run is the same task with fewer
evaluations. Times are mapped through the window grid (factor
``window' / window``) so that a run of whole windows stays a run of whole
windows and endpoints keep falling on window ends.
"""

from __future__ import annotations

from swarmevo.arena.schedule import Entry, Relocate
from swarmevo.errors import ConfigError
from swarmevo.experiment.config import Change, Cycle, Experiment


def scale_experiment(exp: Experiment, factor: float) -> Experiment:
    """``exp`` with its times multiplied by ``factor`` (its preparation too)."""
    from swarmevo.experiment.config import MAX_SCALE

    if not 0.0 < factor <= MAX_SCALE:
        raise ConfigError(f"--scale must be a positive number of at most {MAX_SCALE:g}, "
                          f"got {factor}")
    if factor == 1.0:
        return exp
    window = max(1, round(exp.window_ticks * factor))
    f = window / exp.window_ticks  # the factor actually applied, on the window grid

    def t(x: int) -> int:
        return int(round(x * f))

    if exp.ticks % exp.window_ticks == 0:
        ticks = (exp.ticks // exp.window_ticks) * window
    else:
        ticks = max(1, t(exp.ticks))
    treatments = tuple(
        tr.model_copy(update={"schedule": tuple(_scale_entry(e, t) for e in tr.schedule)})
        for tr in exp.treatments
    )
    endpoints = tuple(
        e.model_copy(update={"tick": min(ticks, max(window, t(e.tick)))})
        for e in exp.analysis.endpoints
    )
    prep = exp.preparation
    return exp.model_copy(update={
        "ticks": ticks,
        "window_ticks": window,
        "scale": exp.scale * factor,
        "treatments": treatments,
        "analysis": exp.analysis.model_copy(update={"endpoints": endpoints}),
        "preparation": scale_experiment(prep, factor) if prep is not None else None,
    })


def _scale_entry(entry: Entry, t) -> Entry:
    if isinstance(entry, Change | Relocate):
        return entry.model_copy(update={"tick": t(entry.tick)})
    if isinstance(entry, Cycle):
        # validated again: a scaled period below 1 tick would not be a schedule
        return Cycle(start=t(entry.start), end=t(entry.end), period=max(1, t(entry.period)),
                     modes=entry.modes)
    return entry.model_copy(update={"start": t(entry.start), "end": t(entry.end)})
