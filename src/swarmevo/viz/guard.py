"""Who may use ``swarmevo view``, and what its WebSocket accepts (docs/design.md "Live view").

The view server runs on loopback, but any web page the user opens can make the
browser talk to it: a page of another origin can open ``/ws`` (WebSockets are
not bound by the same-origin policy), and a page whose name resolves to
127.0.0.1 (DNS rebinding) reaches every URL. So:

- every request must name an allowed host in its ``Host`` header: the loopback
  names when the server listens on loopback, else the ``--host`` it was given
  (for a wildcard bind, this machine's names and addresses);
- a WebSocket from a browser must come from the page's own origin (``Origin``:
  ``http://ALLOWED-HOST:PORT``); a client that sends no Origin is not a browser
  page, so no other site can drive it;
- only a page opened with the run's token in its URL (:func:`new_token`,
  printed by the command) controls the run (pause, play, speed); every other
  page is a viewer whose pause freezes its own picture only;
- messages are small JSON maps of a fixed shape (:func:`parse_command`);
  anything else, and floods beyond :class:`Bucket`, are dropped and counted in
  a rate-limited log line (:class:`Drops`), never raised.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import math
import secrets
import socket
import time
from collections.abc import Iterable
from typing import Any
from urllib.parse import urlsplit

log = logging.getLogger("swarmevo.viz.view")

LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain", "ip6-localhost",
                            "ip6-loopback", "127.0.0.1", "::1"})
WILDCARDS = frozenset({"", "0.0.0.0", "::", "*"})
MAX_COMMAND = 256  # characters: the largest command the page sends is about 40
COMMANDS = ("pause", "play", "speed", "select")
CONTROL = frozenset({"pause", "play", "speed"})  # only a page with the token
MAX_ROBOT = 1 << 20


class BadMessage(ValueError):
    """A WebSocket message that is not a command of the page (its reason, short)."""


def new_token() -> str:
    """A per-run secret for the controlling page's URL (128 random bits)."""
    return secrets.token_urlsafe(16)


def token_matches(given: str | None, token: str) -> bool:
    return isinstance(given, str) and secrets.compare_digest(given.encode("utf-8", "replace"),
                                                             token.encode("ascii"))


def _normal(name: str) -> str:
    return name.strip().strip("[]").rstrip(".").lower()


def is_loopback_host(host: str) -> bool:
    """``localhost``-like names and addresses in 127.0.0.0/8 or ::1."""
    name = _normal(host)
    if name in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def is_wildcard(host: str) -> bool:
    return _normal(host) in WILDCARDS


def allowed_hosts(host: str) -> frozenset[str]:
    """Host names the page may be reached by when the server listens on ``host``."""
    name = _normal(host)
    if is_loopback_host(name):
        return LOOPBACK_NAMES | {name}
    if name in WILDCARDS:  # every interface: this machine's names and addresses
        names = set(LOOPBACK_NAMES)
        for n in {socket.gethostname(), socket.getfqdn()}:
            names.add(_normal(n))
            try:
                names.update(_normal(a[4][0]) for a in socket.getaddrinfo(n, None))
            except OSError:
                pass
        return frozenset(x for x in names if x)
    return frozenset({name})


def split_host(value: str) -> tuple[str, int | None] | None:
    """``name``, ``name:port``, ``[v6]`` or ``[v6]:port`` -> (name, port); None if malformed."""
    if not isinstance(value, str) or not value or len(value) > 300:
        return None
    v = value.strip()
    if v.startswith("["):
        end = v.find("]")
        if end < 0:
            return None
        name, rest = v[1:end], v[end + 1:]
        if rest and not rest.startswith(":"):
            return None
        port_text = rest[1:] if rest else None
    elif v.count(":") == 1:
        name, port_text = v.split(":")
    elif ":" in v:  # a bare IPv6 address without brackets is not a Host header
        return None
    else:
        name, port_text = v, None
    if port_text is None:
        return _normal(name), None
    if not port_text.isdigit() or len(port_text) > 5 or int(port_text) > 65535:
        return None
    return _normal(name), int(port_text)


def host_allowed(header: str | None, allowed: Iterable[str]) -> bool:
    """Whether a ``Host`` header names one of ``allowed`` (any port: a proxy may remap it)."""
    parts = split_host(header) if header is not None else None
    return parts is not None and parts[0] in frozenset(allowed)


def origin_allowed(origin: str | None, allowed: Iterable[str], port: int) -> bool:
    """Whether a WebSocket's ``Origin`` is the page's own (``http://HOST:PORT``).

    No Origin at all: not a browser page (browsers always send one), allowed.
    """
    if origin is None:
        return True
    if len(origin) > 300:
        return False
    try:
        u = urlsplit(origin)
        o_port = u.port
    except ValueError:
        return False
    if u.scheme not in ("http", "https") or u.hostname is None or u.path not in ("", "/"):
        return False
    o_port = o_port if o_port is not None else (443 if u.scheme == "https" else 80)
    return _normal(u.hostname) in frozenset(allowed) and o_port == port


def _reject_constant(name: str) -> Any:
    raise BadMessage(f"{name} is not a number")


def parse_command(text: Any, speeds: tuple[float, ...]) -> dict[str, Any]:
    """The one command a page message holds, or :class:`BadMessage`.

    Shapes: ``{"cmd": "pause"}``, ``{"cmd": "play"}``, ``{"cmd": "speed", "value":
    X}`` with X one of ``speeds`` or ``"max"`` (as fast as this machine runs),
    ``{"cmd": "select", "robot": R}`` with R a robot number or null.
    """
    if not isinstance(text, str):
        raise BadMessage("not a text message")
    if len(text) > MAX_COMMAND:
        raise BadMessage(f"{len(text)} characters (at most {MAX_COMMAND})")
    try:
        # integers of any length would parse; none of ours has more than 7 digits
        cmd = json.loads(text, parse_constant=_reject_constant,
                         parse_int=lambda s: int(s) if len(s.lstrip("-")) <= 7 else
                         _reject_constant("a long integer"))
    except BadMessage:
        raise
    except (ValueError, RecursionError, OverflowError) as err:
        raise BadMessage(f"not JSON ({type(err).__name__})") from None
    if not isinstance(cmd, dict):
        raise BadMessage("not a JSON object")
    name = cmd.get("cmd")
    if name not in COMMANDS:
        raise BadMessage("unknown cmd")
    extra = set(cmd) - {"cmd", "value" if name == "speed" else "robot"}
    if extra or (name == "speed" and "value" not in cmd) or (name == "select" and
                                                             "robot" not in cmd):
        raise BadMessage(f"wrong keys for {name}")
    if name == "speed":
        v = cmd["value"]
        if v == "max":
            return {"cmd": "speed", "value": math.inf}
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or not any(abs(v - s) <= 1e-9 * s for s in speeds):
            raise BadMessage("speed is not one of the offered speeds")
        return {"cmd": "speed", "value": float(v)}
    if name == "select":
        r = cmd["robot"]
        if r is not None and (isinstance(r, bool) or not isinstance(r, int)
                              or not 0 <= r < MAX_ROBOT):
            raise BadMessage("robot is not a robot number")
        return {"cmd": "select", "robot": r}
    return {"cmd": name}


class Bucket:
    """A token bucket: ``rate`` messages a second, bursts of ``burst``."""

    def __init__(self, rate: float = 30.0, burst: float = 60.0, clock=time.monotonic) -> None:
        self.rate, self.burst, self.clock = float(rate), float(burst), clock
        self.tokens, self.at = float(burst), clock()

    def take(self) -> bool:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.at) * self.rate)
        self.at = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class Drops:
    """Counts what was refused; logs at most one line per ``every`` seconds
    (the first at once, then a summary of what came since)."""

    def __init__(self, every: float = 5.0, clock=time.monotonic, logger=log) -> None:
        self.every, self.clock, self.log = every, clock, logger
        self.total = 0
        self.lines = 0
        self._pending: dict[str, int] = {}
        self._next = -math.inf

    def drop(self, reason: str, peer: str = "") -> None:
        self.total += 1
        key = f"{reason} (from {peer})" if peer else reason
        self._pending[key] = self._pending.get(key, 0) + 1
        self.flush()

    def flush(self, force: bool = False) -> None:
        now = self.clock()
        if not self._pending or (now < self._next and not force):
            return
        self._next = now + self.every
        parts = sorted(self._pending.items(), key=lambda kv: -kv[1])
        shown = "; ".join(f"{n} x {k}" for k, n in parts[:4])
        more = f"; and {len(parts) - 4} other kinds" if len(parts) > 4 else ""
        self._pending = {}
        self.lines += 1
        self.log.warning("dropped: %s%s", shown[:400], more)
