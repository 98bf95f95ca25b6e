"""Messages between the arena server and a remote robot (docs/spec.md §4 sensors/motors, docs/spec.md §3 encounters).

Every message is one msgpack map with ``"t"`` (type) and ``"v": 2``.
Transport: ZeroMQ, the server binds a ROUTER socket (CURVE server unless
insecure), each robot connects a DEALER with a random routing id of its own.

robot -> server

- ``{"t": "hello", "v": 2, "migrate": ADDRESS, "slot": S}``: join, or, when
  joined, a heartbeat (robots send one after each second in which they sent
  nothing, also while busy); ADDRESS
  is where peers reach this robot's migration transport
  (``docs/wire-format.md``); S is the robot index wanted (-1: any; taken: the
  lowest free one).
- ``{"t": "act", "v": 2, "tick": T, "motors": [left, right]}``: motor commands
  in [-1, 1] for tick T (floats).
- ``{"t": "bye", "v": 2}``: leave; the slot is freed at once.

server -> robot

- ``{"t": "welcome", "v": 2, "robot": I, "tick": T, "session": S,
  "max_rate": R}``: joined (or still joined) as robot I; S names this run of
  the server (a new S means the server restarted); R is the most performance
  points a robot can gain per tick (docs/spec.md §4 stations), for the EA's limits.
- ``{"t": "full", "v": 2}``: no free robot slot, or not now: try again later.
- ``{"t": "obs", "v": 2, "tick": T, "sensors": [12 floats], "points": P,
  "encounters": [[XID, PEER_ADDRESS, INITIATOR, PEER_KEY], ...]}``: the
  sensors of tick T (docs/spec.md §4 input order), points gained during tick T-1, and
  encounters detected in tick T-1 (INITIATOR true for the lower robot index;
  XID unpredictable; PEER_KEY the peer's authenticated public key, "" when
  insecure).
- ``{"t": "stop", "v": 2}``: the world has ended.

Anything else, or a field of the wrong type, is rejected (:class:`ProtocolError`).
The shapes are the models ``Hello`` to ``Stop`` of :mod:`swarmevo.io.schema`.
"""

from __future__ import annotations

from typing import Any

import msgpack
from pydantic import TypeAdapter, ValidationError

from swarmevo.io.schema import (
    MAX_ADDRESS,
    MAX_ENCOUNTERS,
    WORLD_VERSION,
    RobotMessage,
    ServerMessage,
    first_error,
)

__all__ = ["MAX_MESSAGE", "ProtocolError", "decode", "encode"]

VERSION = WORLD_VERSION
MAX_MESSAGE = 4096  # world messages are tiny; more is garbage or a flood
# what each side accepts: the models of swarmevo.io.schema (Hello ... Stop)
_ACCEPTS = {"robot": TypeAdapter(RobotMessage), "server": TypeAdapter(ServerMessage)}


class ProtocolError(ValueError):
    """A world message that is malformed, oversized or of another version."""


def encode(t: str, **fields: Any) -> bytes:
    return msgpack.packb({"t": t, "v": VERSION, **fields}, use_bin_type=True,
                         use_single_float=False)


def decode(data: Any, sender: str) -> dict[str, Any]:
    """Validated message; ``sender`` is ``"robot"`` (what a server accepts) or
    ``"server"`` (what a robot accepts)."""
    if not isinstance(data, bytes) or len(data) > MAX_MESSAGE:
        raise ProtocolError("message is not bytes or is oversized")
    try:
        m = msgpack.unpackb(data, raw=False, strict_map_key=True, max_bin_len=0,
                            max_ext_len=0, max_str_len=MAX_ADDRESS, max_array_len=MAX_ENCOUNTERS,
                            max_map_len=8)
    except Exception as e:  # msgpack raises several types; all mean "garbage"
        raise ProtocolError(f"not msgpack: {type(e).__name__}") from None
    # the version first: a message of another version may have other types
    if not isinstance(m, dict) or m.get("v") != VERSION or isinstance(m.get("v"), bool):
        raise ProtocolError(f"not a version {VERSION} world message")
    try:
        _ACCEPTS["robot" if sender == "robot" else "server"].validate_python(m)
    except ValidationError as err:
        if first_error(err)["type"] in ("union_tag_invalid", "union_tag_not_found"):
            raise ProtocolError(f"unexpected message type {m.get('t')!r}") from None
        raise ProtocolError(f"malformed {m.get('t')} message") from None
    if m["t"] == "act":
        m["motors"] = [min(1.0, max(-1.0, x)) for x in m["motors"]]  # docs/spec.md §4: commands in [-1, 1]
    return m
