"""Who may talk to whom in a distributed swarm: keys, swarm files, CURVE (docs/spec.md §3.4-§3.5, docs/wire-format.md).

Every member of a swarm (the arena server and each robot) has a CURVE key
pair (ZeroMQ's elliptic-curve authentication and encryption, RFC 26). A
*swarm file* lists the public keys of the members; it is public and the same
on every machine. A *key file* holds one member's key pair and never leaves
that member (written with mode 0600).

- the arena server accepts only robots whose key is in the swarm file;
- a robot accepts the arena server's key only, and migration messages only
  from robots in the swarm file;
- a peer's identity is the key that authenticated its connection (ZeroMQ's
  ``User-Id`` message property set by the ZAP handler below), never a field of
  a message, so a third party can neither join nor forge a sender.

Without keys everything is plain TCP: that is allowed only when asked for
explicitly (``insecure=True``, ``--insecure``) and only on loopback
(:func:`check_loopback`). The security model is described in
``docs/wire-format.md``, "Security".
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import socket
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zmq

from swarmevo.errors import SwarmError

__all__ = [
    "KEY_FORMAT",
    "SWARM_FORMAT",
    "ZAP_DOMAIN",
    "KeyPair",
    "Security",
    "SwarmFile",
    "check_address",
    "check_loopback",
    "is_loopback",
    "make_keys",
    "resolve_security",
]

KEY_FORMAT = "swarmevo-key"
SWARM_FORMAT = "swarmevo-swarm"
ZAP_DOMAIN = "swarmevo"
_Z85 = re.compile(r"^[0-9A-Za-z.\-:+=^!/*?&<>()\[\]{}@%$#]{40}$")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def _check_z85(value: Any, what: str) -> str:
    if not isinstance(value, str) or not _Z85.match(value):
        raise SwarmError(f"{what} is not a CURVE key (40 Z85 characters)")
    return value


@dataclass(frozen=True)
class KeyPair:
    """One member's CURVE key pair, Z85 text (40 characters each)."""

    name: str
    public: str
    secret: str = field(repr=False)

    @classmethod
    def generate(cls, name: str) -> KeyPair:
        if not _NAME.match(name):
            raise SwarmError(f"member name {name!r}: use 1-64 letters, digits, '_', '.', '-'")
        public, secret = zmq.curve_keypair()
        return cls(name, public.decode("ascii"), secret.decode("ascii"))

    def save(self, path: str | Path) -> Path:
        """Write the key file, readable by its owner only (0600)."""
        path = Path(path)
        data = json.dumps({"format": KEY_FORMAT, "v": 1, "name": self.name,
                           "public": self.public, "secret": self.secret}, indent=1)
        path.unlink(missing_ok=True)  # a file that exists would keep its wider mode
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(data + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> KeyPair:
        d = _read_json(path, KEY_FORMAT, "key file")
        name = d.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            raise SwarmError(f"{path}: key file has no valid name")
        public = _check_z85(d.get("public"), f"{path}: public key")
        secret = _check_z85(d.get("secret"), f"{path}: secret key")
        if zmq.curve_public(secret.encode("ascii")).decode("ascii") != public:
            raise SwarmError(f"{path}: the public key does not belong to the secret key")
        return cls(name, public, secret)


@dataclass(frozen=True)
class SwarmFile:
    """The public keys of a swarm: its arena server and its robots (name -> key)."""

    server: str
    robots: dict[str, str]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps({"format": SWARM_FORMAT, "v": 1, "server": self.server,
                                    "robots": dict(self.robots)}, indent=1) + "\n",
                        encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path) -> SwarmFile:
        d = _read_json(path, SWARM_FORMAT, "swarm file")
        server = _check_z85(d.get("server"), f"{path}: server key")
        robots = d.get("robots")
        if not isinstance(robots, dict) or not robots:
            raise SwarmError(f"{path}: swarm file lists no robots")
        for name, key in robots.items():
            if not _NAME.match(str(name)):
                raise SwarmError(f"{path}: robot name {name!r} is not valid")
            _check_z85(key, f"{path}: key of robot {name}")
        if len(set(robots.values())) != len(robots) or server in robots.values():
            raise SwarmError(f"{path}: a key is listed twice")
        return cls(server, dict(robots))


def _read_json(path: str | Path, fmt: str, what: str) -> dict:
    p = Path(path)
    if not p.is_file():
        raise SwarmError(f"{what} {p} does not exist")
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SwarmError(f"{p}: not a readable {what}: {e}") from None
    if not isinstance(d, dict) or d.get("format") != fmt or d.get("v") != 1:
        raise SwarmError(f"{p}: not a {what} (format {fmt!r}, version 1)")
    return d


def make_keys(out: str | Path, robots: int | list[str], *, force: bool = False) -> dict[str, Any]:
    """Key pairs for a server and robots plus their swarm file, in folder ``out``.

    ``robots``: a count (names ``robot-0`` ...) or a list of names. Writes
    ``server.key``, ``NAME.key`` for each robot and ``swarm.json``; refuses to
    overwrite existing key files unless ``force``. Returns the paths.
    """
    names = [f"robot-{k}" for k in range(robots)] if isinstance(robots, int) else list(robots)
    if not names:
        raise SwarmError("a swarm needs at least one robot")
    if len(set(names)) != len(names) or "server" in names:
        raise SwarmError("robot names must be unique and not 'server'")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"server": out / "server.key", **{n: out / f"{n}.key" for n in names}}
    existing = [str(p) for p in [*paths.values(), out / "swarm.json"] if p.exists()]
    if existing and not force:
        raise SwarmError(f"{existing[0]} exists; pass force (--force) to replace the keys")
    pairs = {n: KeyPair.generate(n) for n in paths}
    for n, p in paths.items():
        pairs[n].save(p)
    swarm_file = SwarmFile(pairs["server"].public, {n: pairs[n].public for n in names})
    swarm_path = swarm_file.save(out / "swarm.json")
    return {"swarm": str(swarm_path), "keys": {n: str(p) for n, p in paths.items()}}


# -- addresses -------------------------------------------------------------------

_TCP = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[^:/\[\]]+):(\*|\d{1,5})$")


def _host(address: str) -> str | None:
    m = _TCP.match(address)
    return None if m is None else m.group(1).strip("[]")


def check_address(address: str, what: str, *, bind: bool) -> str:
    """``tcp://HOST:PORT`` or ``ipc://PATH``; raises a one-line ValueError otherwise.

    For connecting, the host must resolve now (a typo would otherwise look like
    a server that never answers).
    """
    if not isinstance(address, str):
        raise SwarmError(f"{what}: address must be a string")
    if address.startswith("ipc://") and len(address) > 6:
        return address
    m = _TCP.match(address)
    if m is None:
        raise SwarmError(f"{what} {address!r}: expected tcp://HOST:PORT or ipc://PATH")
    host, port = m.group(1).strip("[]"), m.group(2)
    if port == "*" and not bind:
        raise SwarmError(f"{what} {address!r}: a port number is needed to connect")
    if port != "*" and not (0 if bind else 1) <= int(port) <= 65535:
        raise SwarmError(f"{what} {address!r}: port out of range")
    if not bind or host != "*":
        try:
            socket.getaddrinfo(host, None)
        except OSError:
            raise SwarmError(f"{what} {address!r}: unknown host {host!r}") from None
    return address


def is_loopback(address: str) -> bool:
    """True for ``ipc://``/``inproc://`` and TCP to 127.0.0.0/8, ::1 or localhost."""
    if address.startswith(("ipc://", "inproc://")):
        return True
    host = _host(address)
    if host is None:
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_loopback(address: str, what: str) -> None:
    if not is_loopback(address):
        raise SwarmError(f"--insecure is only allowed on loopback; {what} is {address} "
                         "(make keys with `swarmevo keys` instead)")


# -- CURVE on sockets ------------------------------------------------------------


class _Allowed:
    """ZAP credentials provider: a fixed set of public keys."""

    def __init__(self, keys: frozenset[str]) -> None:
        self.keys = keys

    def callback(self, domain: str, key: bytes) -> bool:
        return domain == ZAP_DOMAIN and key.decode("ascii", "replace") in self.keys


_auth_lock = threading.Lock()


@dataclass(frozen=True)
class Security:
    """What one process needs for CURVE: its key pair, the server's public key
    and the robot keys it accepts. ``key is None`` means plain TCP (insecure)."""

    key: KeyPair | None = None
    server_key: str | None = None
    robots: frozenset[str] = frozenset()

    @property
    def insecure(self) -> bool:
        return self.key is None

    @property
    def public(self) -> str:
        return "" if self.key is None else self.key.public

    def serve(self, sock: zmq.Socket, context: zmq.Context) -> Any:
        """Make ``sock`` (not yet bound) a CURVE server that admits our robots only.

        Starts a ZAP handler on ``context`` (one per context) and returns it;
        the caller stops it (``.stop()``) when done. None when insecure.
        """
        if self.key is None:
            return None
        from zmq.auth.thread import ThreadAuthenticator

        sock.curve_secretkey = self.key.secret.encode("ascii")
        sock.curve_publickey = self.key.public.encode("ascii")
        sock.curve_server = True
        sock.zap_domain = ZAP_DOMAIN.encode("ascii")
        with _auth_lock:
            auth = ThreadAuthenticator(context)
            auth.start()
            auth.configure_curve_callback(ZAP_DOMAIN, _Allowed(self.robots))
        return auth

    def client(self, sock: zmq.Socket, server_key: str) -> None:
        """Make ``sock`` (not yet connected) a CURVE client of ``server_key``."""
        if self.key is None:
            return
        sock.curve_secretkey = self.key.secret.encode("ascii")
        sock.curve_publickey = self.key.public.encode("ascii")
        sock.curve_serverkey = server_key.encode("ascii")


def resolve_security(*, key: str | Path | None, swarm: str | Path | None, insecure: bool,
                     role: str, addresses: dict[str, str]) -> Security:
    """The :class:`Security` of a server (``role="server"``) or robot from the
    user's options; every mistake is a one-line ValueError.

    ``addresses``: what this process binds or connects to (option name ->
    address), all of which must be loopback when ``insecure``.
    """
    if insecure:
        if key is not None or swarm is not None:
            raise SwarmError("--insecure cannot be combined with --key/--swarm")
        for what, address in addresses.items():
            if address is not None:
                check_loopback(address, what)
        return Security()
    if key is None or swarm is None:
        raise SwarmError("no keys: pass --key and --swarm (make them with `swarmevo keys`), "
                         "or --insecure on loopback")
    pair, members = KeyPair.load(key), SwarmFile.load(swarm)
    robots = frozenset(members.robots.values())
    if role == "server":
        if pair.public != members.server:
            raise SwarmError(f"{key} is not the server key listed in {swarm}")
    elif pair.public not in robots:
        raise SwarmError(f"{key} ({pair.name}) is not a robot of {swarm}")
    elif members.robots.get(pair.name) != pair.public:
        # the name a key file gives itself is what its logs and the server's say;
        # it must be the name the swarm file lists that key under
        listed = next(n for n, k in members.robots.items() if k == pair.public)
        raise SwarmError(f"{key} calls itself {pair.name!r}, but {swarm} lists its key as "
                         f"{listed!r}")
    return Security(pair, members.server, robots)
