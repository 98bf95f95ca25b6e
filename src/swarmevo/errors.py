"""The one error type for input at fault (docs/spec.md §4.9).

Every error a user can cause (a bad experiment file, an impossible arena, an
unusable output folder, a malformed genome file) is a :class:`UsageError`
subclass with a one-line message; the command line prints it and exits with
code 2. Anything else is a bug in swarmevo and shows as one.
"""

from __future__ import annotations


class UsageError(ValueError):
    """Something the user asked for cannot be done; the message says what and why."""
