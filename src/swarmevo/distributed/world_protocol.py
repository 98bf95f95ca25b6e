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
"""

from __future__ import annotations

import math
from typing import Any

import msgpack

__all__ = ["MAX_MESSAGE", "ProtocolError", "decode", "encode"]

VERSION = 2
MAX_MESSAGE = 4096  # world messages are tiny; more is garbage or a flood
_MAX_ENCOUNTERS = 16
_MAX_ADDRESS = 256
_KEY_LEN = 40  # Z85 CURVE public key
_ROBOT_TYPES = frozenset({"hello", "act", "bye"})
_SERVER_TYPES = frozenset({"welcome", "full", "obs", "stop"})


class ProtocolError(ValueError):
    """A world message that is malformed, oversized or of another version."""


def encode(t: str, **fields: Any) -> bytes:
    return msgpack.packb({"t": t, "v": VERSION, **fields}, use_bin_type=True,
                         use_single_float=False)


def _num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _floats(v: Any, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(
        isinstance(x, float) and math.isfinite(x) for x in v)


def decode(data: Any, sender: str) -> dict[str, Any]:
    """Validated message; ``sender`` is ``"robot"`` (what a server accepts) or
    ``"server"`` (what a robot accepts)."""
    if not isinstance(data, bytes) or len(data) > MAX_MESSAGE:
        raise ProtocolError("message is not bytes or is oversized")
    try:
        m = msgpack.unpackb(data, raw=False, strict_map_key=True, max_bin_len=0,
                            max_ext_len=0, max_str_len=_MAX_ADDRESS, max_array_len=_MAX_ENCOUNTERS,
                            max_map_len=8)
    except Exception as e:  # msgpack raises several types; all mean "garbage"
        raise ProtocolError(f"not msgpack: {type(e).__name__}") from None
    if not isinstance(m, dict) or m.get("v") != VERSION or not _int(m.get("v")):
        raise ProtocolError(f"not a version {VERSION} world message")
    t = m.get("t")
    allowed = _ROBOT_TYPES if sender == "robot" else _SERVER_TYPES
    if t not in allowed:
        raise ProtocolError(f"unexpected message type {t!r}")
    keys = set(m) - {"t", "v"}
    ok = {
        "hello": keys == {"migrate", "slot"} and isinstance(m.get("migrate"), str)
        and 0 < len(m.get("migrate", "")) <= _MAX_ADDRESS and _int(m.get("slot")),
        "act": keys == {"tick", "motors"} and _int(m.get("tick")) and _floats(m.get("motors"), 2),
        "bye": not keys,
        "welcome": keys == {"robot", "tick", "session", "max_rate"} and _int(m.get("robot"))
        and _int(m.get("tick")) and isinstance(m.get("session"), str)
        and 0 < len(m["session"]) <= 64 and _num(m.get("max_rate")) and m["max_rate"] >= 0,
        "full": not keys,
        "stop": not keys,
        "obs": keys == {"tick", "sensors", "points", "encounters"} and _int(m.get("tick"))
        and _floats(m.get("sensors"), 12) and _num(m.get("points"))
        and isinstance(m.get("encounters"), list)
        and all(isinstance(e, list) and len(e) == 4 and _int(e[0]) and isinstance(e[1], str)
                and isinstance(e[2], bool) and isinstance(e[3], str)
                and len(e[3]) in (0, _KEY_LEN) for e in m["encounters"]),
    }[t]
    if not ok:
        raise ProtocolError(f"malformed {t} message")
    if t == "act":
        m["motors"] = [min(1.0, max(-1.0, x)) for x in m["motors"]]  # docs/spec.md §4: commands in [-1, 1]
    return m
