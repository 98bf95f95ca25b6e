"""Process entry point used by ``swarm()`` (and handy without the CLI).

``python -m swarmevo.distributed server|robot '{"keyword": value, ...}' [RESULT.json]``
calls :func:`~swarmevo.distributed.api.arena_server` or
:func:`~swarmevo.distributed.api.robot` with those keyword arguments and writes
the returned summary to RESULT.json if given. Exit codes: 0 done, 1 the world
went away for good (or a bug: its traceback), 2 a usage error (one line on
stderr), 143 SIGTERM.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3) or argv[0] not in ("server", "robot"):
        print(__doc__, file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format=f"%(asctime)s {argv[0]} %(name)s %(levelname)s %(message)s")
    # SIGTERM/SIGINT set a flag that the loops poll, so the process ends
    # through its normal exit path (sockets closed, the server tells its robots
    # to stop, robots write their checkpoint) and never in the middle of
    # something (a Numba compilation, a file write).
    stopping = threading.Event()

    def on_signal(*_: object) -> None:
        stopping.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    from swarmevo.distributed import api
    from swarmevo.distributed.world import WorldGone
    from swarmevo.errors import UsageError

    kwargs = json.loads(argv[1])
    fn = api.arena_server if argv[0] == "server" else api.robot
    try:
        result = fn(stop_when=stopping.is_set, **kwargs)
    except WorldGone as e:
        logging.getLogger("swarmevo.distributed").error("%s", e)
        return 143 if stopping.is_set() else 1
    except (UsageError, OSError) as e:  # the input is at fault; anything else is a bug
        if os.environ.get("SWARMEVO_DEBUG"):
            raise
        line = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"swarmevo: error: {line}", file=sys.stderr)
        return 2
    if len(argv) == 3:
        Path(argv[2]).write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 143 if stopping.is_set() else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
