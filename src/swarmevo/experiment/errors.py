"""Error types of the experiment layer.

Every error a user can cause (a bad experiment file, a missing prepared
population, an output folder that holds another experiment) is a
:class:`UsageError` with a one-line message; the command line prints the
message and exits with code 2. Ctrl-C during a run raises :class:`ExperimentInterrupted` after
the checkpoints are written.
"""

from __future__ import annotations

from swarmevo.errors import UsageError

__all__ = ["ConfigError", "ExperimentInterrupted", "MissingPreparedError", "OutputDirError",
           "UsageError"]


class ConfigError(UsageError):
    """An experiment file (or name) is invalid; the message names the file and the key."""


class MissingPreparedError(ConfigError):
    """A treatment starts from prepared populations that have not been made yet."""


class OutputDirError(UsageError):
    """The output folder holds results of a different experiment (or is not usable)."""


class ExperimentInterrupted(KeyboardInterrupt):  # noqa: N818 - reads better at the call site
    """The run was stopped (Ctrl-C); checkpoints are on disk and a rerun resumes.

    A ``KeyboardInterrupt`` so that callers treating Ctrl-C (the CLI: exit 130)
    need nothing new.
    """
