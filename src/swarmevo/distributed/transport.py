"""Transports for migration messages between robots (docs/spec.md §3, "Migration").

A transport moves opaque byte messages (the wire format of ``wire.py``) from
one robot to another, one way, addressed by a string. The exchange protocol
(``exchange.py``) is built on these two calls only, so a real robot can bring
its own radio or infrared link by implementing :class:`Transport`:

- ``send(peer, data) -> bool``: hand ``data`` to ``peer``; False when it cannot
  be delivered now (unknown peer, full queue, no connection within the send
  timeout). Never raises for a missing peer: peers vanish, that is normal.
- ``recv(timeout) -> bytes | None``: the next message addressed to us, waiting
  at most ``timeout`` seconds (0: do not wait).
- ``recv_from(timeout) -> (bytes, origin) | None``: the same with the sender's
  *authenticated* identity, or origin None when the transport cannot vouch for
  it. The exchange trusts this origin, never the message's own ``from`` field.
  ``send(peer, data, key)`` may be given the peer's identity (its public key)
  so the transport can check it is talking to the right robot.

Two implementations: :class:`InProcessTransport` (islands in one process, as
in the simulator; single-threaded or threaded) and :class:`ZmqTransport`
(ZeroMQ PUSH/PULL over TCP, between processes or machines, CURVE-authenticated
and encrypted unless explicitly insecure; docs/wire-format.md, "Security").
"""

from __future__ import annotations

import logging
import queue
import threading
from abc import ABC, abstractmethod

import zmq

from swarmevo.distributed.logs import LogLimiter
from swarmevo.distributed.security import Security, check_address
from swarmevo.errors import SwarmError

__all__ = ["InProcessHub", "InProcessTransport", "Transport", "ZmqTransport"]

log = logging.getLogger(__name__)


class Transport(ABC):
    """One robot's end of the migration channel (see module docstring)."""

    address: str

    @abstractmethod
    def send(self, peer: str, data: bytes, key: str | None = None) -> bool: ...

    @abstractmethod
    def recv(self, timeout: float) -> bytes | None: ...

    def recv_from(self, timeout: float) -> tuple[bytes, str | None] | None:
        """``recv`` plus the authenticated sender (None: this transport cannot tell)."""
        data = self.recv(timeout)
        return None if data is None else (data, None)

    def forget(self, peer: str) -> None:  # noqa: B027 - optional hook, default: nothing
        """Drop whatever is queued for ``peer`` (called after a failed exchange)."""

    def close(self) -> None:  # noqa: B027 - optional hook, default: nothing
        """Release resources; the transport is unusable afterwards."""

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- in-process ---------------------------------------------------------------


class InProcessHub:
    """Address book for in-process transports: ``inproc-mig://<name>`` -> inbox."""

    def __init__(self, max_queue: int = 64) -> None:
        self.max_queue = max_queue
        self._inboxes: dict[str, queue.Queue[tuple[str, bytes]]] = {}
        self._lock = threading.Lock()

    def register(self, name: str) -> tuple[str, queue.Queue[tuple[str, bytes]]]:
        address = f"inproc-mig://{name}"
        with self._lock:
            if address in self._inboxes:
                raise ValueError(f"address {address} is taken")
            inbox: queue.Queue[tuple[str, bytes]] = queue.Queue(self.max_queue)
            self._inboxes[address] = inbox
        return address, inbox

    def unregister(self, address: str) -> None:
        with self._lock:
            self._inboxes.pop(address, None)

    def inbox(self, address: str) -> queue.Queue[tuple[str, bytes]] | None:
        with self._lock:
            return self._inboxes.get(address)


class InProcessTransport(Transport):
    """Messages go straight into the peer's inbox queue; nothing is copied
    except the bytes object itself (immutable, so sharing it is safe). The
    origin of a message is the sending transport's address, which the hub
    knows, so in-process senders cannot be forged."""

    def __init__(self, hub: InProcessHub, name: str) -> None:
        self.hub = hub
        self.address, self._inbox = hub.register(name)

    def send(self, peer: str, data: bytes, key: str | None = None) -> bool:
        inbox = self.hub.inbox(peer)
        if inbox is None:
            return False
        try:
            inbox.put_nowait((self.address, bytes(data)))
        except queue.Full:  # a flooded or stuck peer: drop, as a radio would
            return False
        return True

    def recv_from(self, timeout: float) -> tuple[bytes, str | None] | None:
        try:
            if timeout <= 0:
                origin, data = self._inbox.get_nowait()
            else:
                origin, data = self._inbox.get(timeout=timeout)
        except queue.Empty:
            return None
        return data, origin

    def recv(self, timeout: float) -> bytes | None:
        got = self.recv_from(timeout)
        return None if got is None else got[0]

    def close(self) -> None:
        self.hub.unregister(self.address)


# -- ZeroMQ -------------------------------------------------------------------


class ZmqTransport(Transport):
    """PULL socket bound at ``bind`` for incoming messages, one PUSH socket per peer.

    ``security`` (:class:`~swarmevo.distributed.security.Security`): with a key
    pair, the PULL socket is a CURVE server that admits only the swarm's robot
    keys (a ZAP handler on this transport's context), every PUSH socket is a
    CURVE client that checks the peer's public key, and ``recv_from`` returns
    the sender's authenticated public key. Without one (the default: tests and
    ``--insecure`` on loopback) origins are unknown (None).

    ``bind`` defaults to loopback with a free port; binding elsewhere is an
    explicit choice of the caller. ``max_bytes`` is enforced by ZeroMQ itself
    (``MAXMSGSIZE``): a peer that sends more is disconnected before the bytes
    reach Python. Sends wait at most ``send_timeout`` for a connection; queues
    are short and dropped (``LINGER 0``) so a dead peer cannot pile up memory.
    """

    def __init__(
        self,
        bind: str = "tcp://127.0.0.1:0",
        *,
        advertise: str | None = None,
        max_bytes: int = 256 * 1024,
        send_timeout: float = 0.5,
        security: Security | None = None,
        context: zmq.Context | None = None,
    ) -> None:
        check_address(bind, "migration address", bind=True)
        self.security = Security() if security is None else security
        self._own_context = context is None
        self.context = zmq.Context() if context is None else context
        self.max_bytes = max_bytes
        self.send_timeout = send_timeout
        self._warn = LogLimiter(log)
        self._push: dict[tuple[str, str | None], zmq.Socket] = {}
        self._pull = self.context.socket(zmq.PULL)
        self._pull.setsockopt(zmq.LINGER, 0)
        self._pull.setsockopt(zmq.MAXMSGSIZE, max_bytes + 1024)
        self._pull.setsockopt(zmq.RCVHWM, 256)
        self._auth = self.security.serve(self._pull, self.context)
        try:
            self._pull.bind(bind)
        except zmq.ZMQError as e:
            self._close_sockets()
            raise SwarmError(f"cannot listen on {bind}: {e.strerror}") from None
        bound = self._pull.getsockopt_string(zmq.LAST_ENDPOINT)
        # A wildcard bind is reachable under another name; the caller says which.
        self.address = advertise if advertise is not None else bound
        self._poller = zmq.Poller()
        self._poller.register(self._pull, zmq.POLLIN)

    def _socket(self, peer: str, key: str | None) -> zmq.Socket:
        sock = self._push.get((peer, key))
        if sock is None:
            sock = self.context.socket(zmq.PUSH)
            sock.setsockopt(zmq.LINGER, 0)
            sock.setsockopt(zmq.SNDHWM, 16)
            sock.setsockopt(zmq.SNDTIMEO, max(1, int(self.send_timeout * 1000)))
            # Without IMMEDIATE a message to a peer that is not (yet) there
            # would wait in a queue and reach a later process at that address.
            sock.setsockopt(zmq.IMMEDIATE, 1)
            if key is not None:
                self.security.client(sock, key)
            sock.connect(peer)
            self._push[(peer, key)] = sock
        return sock

    def send(self, peer: str, data: bytes, key: str | None = None) -> bool:
        if not peer.startswith(("tcp://", "ipc://", "inproc://")):
            return False
        if not self.security.insecure and not key:
            return False  # we would not know who we are talking to
        key = key if not self.security.insecure else None
        try:
            self._socket(peer, key).send(data, copy=len(data) < 65536)
        except zmq.Again:
            return False
        except zmq.ZMQError as e:  # bad address: the peer is unreachable, not our failure
            self._warn.warning("cannot send to %s: %s", peer, e)
            self.forget(peer)
            return False
        return True

    def recv_from(self, timeout: float) -> tuple[bytes, str | None] | None:
        events = dict(self._poller.poll(max(0, int(timeout * 1000))))
        if self._pull not in events:
            return None
        frames = self._pull.recv_multipart(copy=False)
        origin = None
        if not self.security.insecure:
            origin = str(frames[-1].get("User-Id"))  # set by our ZAP handler
        if len(frames) != 1:
            self._warn.warning("dropped a migration message of %d frames", len(frames))
            return b"", origin  # garbage: the decoder rejects it and the caller logs that
        return frames[0].bytes, origin

    def recv(self, timeout: float) -> bytes | None:
        got = self.recv_from(timeout)
        return None if got is None else got[0]

    def forget(self, peer: str) -> None:
        for k in [k for k in self._push if k[0] == peer]:
            self._push.pop(k).close(linger=0)

    def _close_sockets(self) -> None:
        for k in list(self._push):
            self._push.pop(k).close(linger=0)
        self._pull.close(linger=0)
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        if self._own_context:
            self.context.term()

    def close(self) -> None:
        self._close_sockets()
