"""Every error type for input at fault (docs/spec.md §4.9).

Every error a user can cause (a bad experiment file, an impossible arena or
schedule, an unusable output folder, a malformed genome file, an animation
that cannot be made) is a :class:`UsageError` subclass with a one-line
message; the command line prints it and exits with code 2. Anything else is a
bug in swarmevo and shows as one. Ctrl-C during a run raises
:class:`ExperimentInterrupted` after the checkpoints are written.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["AnimationError", "ChangedFileError", "CheckpointError", "ConfigError",
           "DamagedFileError", "ExperimentInterrupted", "GenomeFormatError",
           "MissingExtraError", "MissingPreparedError", "OutputDirError", "ScheduleError",
           "SwarmError", "UsageError"]



class UsageError(ValueError):
    """Something the user asked for cannot be done; the message says what and why."""


class GenomeFormatError(UsageError):
    """A genome, population or robot-state document is malformed, truncated or of a wrong
    version; the message names the file, the place in it and the problem."""


class ConfigError(UsageError):
    """An experiment file (or name) is invalid; the message names the file and the key."""


class MissingPreparedError(ConfigError):
    """A treatment starts from prepared populations that have not been made yet."""


class OutputDirError(UsageError):
    """The output folder holds results of a different experiment (or is not usable)."""


class CheckpointError(UsageError):
    """A checkpoint file is not one this version can use, or holds a state the run
    could not have reached (a crafted value); the message says which."""


class DamagedFileError(UsageError):
    """A bookkeeping file of a results folder is damaged; ``path`` names it."""

    def __init__(self, path: Path, err: BaseException | str) -> None:
        self.path = Path(path)
        reason = err if isinstance(err, str) else (
            f"{type(err).__name__}: {str(err).splitlines()[0] if str(err).strip() else ''}")
        super().__init__(f"{path} is damaged ({reason.rstrip(': ')})")


class ChangedFileError(UsageError):
    """A file of a results folder is not the one its manifest (or compaction
    record) lists: edited, swapped or added since it was written."""

    def __init__(self, path: Path, how: str) -> None:
        self.path = Path(path)
        super().__init__(f"{path} {how}: it was changed after swarmevo wrote it (edited, "
                         "swapped or copied in); restore it, or delete it and run "
                         "`swarmevo run` on the folder to redo it")


class ScheduleError(UsageError):
    """A schedule entry that does not fit the arena (e.g. a station index out of range)."""


class SwarmError(UsageError):
    """A swarm that cannot run as asked: an address, a key or swarm file, a
    robot checkpoint of another algorithm or settings, a population a robot
    cannot start from (docs/wire-format.md, "Security"; docs/spec.md §3.8)."""


class AnimationError(UsageError):
    """An animation that cannot be made as asked (bad stride, missing codec)."""


class MissingExtraError(UsageError, ImportError):
    """A part of swarmevo is used whose optional dependencies are not installed; the
    message names the extra that installs them. Also an ``ImportError``, since it is
    raised where that part is imported."""


class ExperimentInterrupted(KeyboardInterrupt):  # noqa: N818 - reads better at the call site
    """The run was stopped (Ctrl-C); checkpoints are on disk and a rerun resumes.

    A ``KeyboardInterrupt`` so that callers treating Ctrl-C (the CLI: exit 130)
    need nothing new.
    """
