"""``swarmevo`` (the script) and ``python -m swarmevo``: the command line.

The command line needs the ``cli`` extra (typer, rich); without it, or
without the extra a command needs, one line says which to install.
"""

from __future__ import annotations

import sys


def main() -> None:
    """Entry point of the ``swarmevo`` script."""
    from swarmevo._extras import missing_extra_line

    try:
        from swarmevo.cli import main as cli_main
    except ModuleNotFoundError as exc:
        line = missing_extra_line(exc, "the swarmevo command")
        if line is None:
            raise
        print(f"swarmevo: error: {line}", file=sys.stderr)
        raise SystemExit(2) from None
    cli_main()


if __name__ == "__main__":
    main()
