"""swarmevo.distributed: every robot its own process, genomes swapped robot to robot (docs/spec.md §3).

- ``wire``: the migration wire format (docs/wire-format.md);
- ``transport``: in-process and ZeroMQ transports; ``exchange``: the protocol;
- ``world``: the robot's world interface and the arena client;
  ``world_protocol``: the server <-> robot messages; ``server``: the arena server;
- ``brain``: one robot's island, network and evaluation cycle;
- ``api``: ``arena_server()``, ``robot()``; ``launcher``: ``swarm()`` (the CLI calls these).

Names are loaded lazily, so importing this package compiles nothing.
"""

from __future__ import annotations

from swarmevo._lazy import lazy_exports

_EXPORTS = {
    "arena_server": "swarmevo.distributed.api",
    "robot": "swarmevo.distributed.api",
    "swarm": "swarmevo.distributed.launcher",
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS)
