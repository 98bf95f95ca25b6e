"""Process entry point used by ``swarm()`` (and handy without the CLI).

``python -m swarmevo.distributed server|robot '{"keyword": value, ...}' [RESULT.json]``
calls :func:`~swarmevo.distributed.api.arena_server` or
:func:`~swarmevo.distributed.api.robot` with those keyword arguments and writes
the returned summary to RESULT.json if given.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3) or argv[0] not in ("server", "robot"):
        print(__doc__, file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format=f"%(asctime)s {argv[0]} %(name)s %(levelname)s %(message)s")
    # SIGTERM ends the process through the normal exit path (sockets closed,
    # the server sends "stop" to its robots).
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    from swarmevo.distributed import api

    kwargs = json.loads(argv[1])
    fn = api.arena_server if argv[0] == "server" else api.robot
    result = fn(**kwargs)
    if len(argv) == 3:
        Path(argv[2]).write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
