"""swarmevo.experiment: experiment files, the runner and its results (docs/spec.md §5).

The functions the command line calls:

- :func:`list_experiments` -> rows (dicts: name, description, runs, ticks, arena_ticks)
- :func:`load_experiment` (name or TOML path, scale, replicates, seed) -> :class:`Experiment`
- :func:`run_experiment` (config, out_dir, workers, scheduler, quiet, checkpoint_seconds)
  -> :class:`RunSummary`
- :func:`dry_run` (config, workers) -> text (or a dict with ``as_dict=True``)

Errors: :class:`UsageError` (one-line message; :class:`ConfigError`,
:class:`MissingPreparedError`, :class:`OutputDirError` are subclasses) and
:class:`ExperimentInterrupted` (a ``KeyboardInterrupt``) after a clean Ctrl-C.
Names load lazily so that importing this package stays cheap.
"""

from __future__ import annotations

from swarmevo._extras import require
from swarmevo._lazy import lazy_exports

require("swarmevo.experiment", "experiment", "pandas", "pyarrow", "tomli_w")

_EXPORTS = {
    "Experiment": "swarmevo.experiment.config",
    "list_experiments": "swarmevo.experiment.registry",
    "load_experiment": "swarmevo.experiment.registry",
    "run_experiment": "swarmevo.experiment.runner",
    "RunSummary": "swarmevo.experiment.runner",
    "dry_run": "swarmevo.experiment.estimate",
    "UsageError": "swarmevo.errors",
    "ConfigError": "swarmevo.errors",
    "MissingPreparedError": "swarmevo.errors",
    "OutputDirError": "swarmevo.errors",
    "ExperimentInterrupted": "swarmevo.errors",
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)
