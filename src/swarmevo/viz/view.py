"""``swarmevo view``: a live view of an arena in the browser (docs/spec.md §4).

A small aiohttp server on loopback serves one page (plain JavaScript drawing on
a ``<canvas>``, files in ``swarmevo/viz/static``) and sends it frames over a
WebSocket (``/ws``, JSON). Three kinds of source:

- default / ``--experiment`` / ``--population``: an arena like ``swarmevo
  render`` builds (:class:`swarmevo.viz.live.SetupSource`);
- ``--replay DIR --treatment T --replicate R``: a finished run, run again from
  its start with its islands (:class:`swarmevo.viz.live.ReplaySource`; it is
  the real run, see there);
- ``--connect ADDR``: a running ``swarmevo arena-server --publish ADDR``
  (:class:`ConnectSource`): the scenes it publishes on its read-only PUB
  socket (``swarmevo.distributed.publish``). Watching never slows the server.

The first two are simulated here: play, pause and speed (multiples of real
time, 50 ticks per second, docs/spec.md units, or ``max``: as fast as this
machine runs) act on the simulation, but only from the page that started the
run: the URL the command prints carries a per-run token; every other page is a
viewer, whose pause freezes its own picture (:mod:`swarmevo.viz.guard`: Host and
Origin checks, message shapes, rate limits). A watched server runs on its own:
pause freezes each page's own picture only, and there is no speed.

Messages to the page: ``hello`` (what is shown: label, note, mode, whether this
page controls the run, chart labels), ``frame`` (tick, scene, scores, islands'
best fitness and genome size, migrations since the last frame, new chart
points, paused, speed, ticks per second lately), ``robot`` (the robot this page
selected: sensors, outputs, island, the genome it runs drawn as in the paper's
Fig. 3), ``history``, ``status`` (a message for the banner, e.g. no scenes from
the watched address). Messages from the page: ``{"cmd": "pause"|"play"}``,
``{"cmd": "speed", "value": X}`` (X one of the offered speeds or ``"max"``),
``{"cmd": "select", "robot": R}`` (R a robot or null).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import resources
from pathlib import Path
from typing import Any

from swarmevo.errors import UsageError
from swarmevo.viz.guard import (
    BadMessage,
    Bucket,
    Drops,
    allowed_hosts,
    host_allowed,
    is_loopback_host,
    is_wildcard,
    log,
    new_token,
    origin_allowed,
    parse_command,
    token_matches,
)

FPS = 60  # frames per second at most (the page redraws on requestAnimationFrame)
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0)
MAX_SPEED = SPEEDS[-1]  # a fixed multiple at most; "max" runs as fast as the machine can
MAX_CHUNK = 20_000  # ticks per frame at "max" (the encounter buffer holds any window's)
HISTORY = 5000  # chart points kept for pages that open later
MAX_MESSAGE = 4096  # bytes: a larger WebSocket frame closes that page's socket
MAX_CLIENTS = 32  # pages served at once
MESSAGE_RATE, MESSAGE_BURST = 20.0, 40.0  # a page's messages a second (a click is one)
NO_SCENE_SECONDS = 2.0  # --connect: after this long without a scene the page says so
MAX_PUBLISHED = 4 << 20  # bytes: a published scene is a few KB


def _static(name: str) -> bytes:
    return resources.files("swarmevo.viz").joinpath("static", name).read_bytes()


STATIC_TYPES = {"view.html": "text/html", "view.js": "text/javascript",
                "view.css": "text/css"}


# -- watching an arena server ---------------------------------------------------


def _num(v: Any, what: str, lo: float = -1e6, hi: float = 1e6) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or \
            not lo <= v <= hi:
        raise ValueError(f"{what} is not a number in [{lo:g}, {hi:g}]")
    return float(v)


def _color(v: Any, what: str) -> list[float]:
    if not isinstance(v, list | tuple) or len(v) != 3:
        raise ValueError(f"{what} is not an RGB triple")
    return [_num(c, what, 0.0, 1.0) for c in v]


def _items(v: Any, what: str, most: int) -> list:
    if not isinstance(v, list | tuple) or len(v) > most:
        raise ValueError(f"{what} is not a list of at most {most}")
    for item in v:
        if not isinstance(item, dict):
            raise ValueError(f"{what} holds a non-map")
    return list(v)


def clean_scene(scene: Any) -> dict[str, Any]:
    """A published scene rebuilt from its known keys (docs/design.md "Scene
    description"), every value checked; anything else raises ValueError."""
    if not isinstance(scene, dict):
        raise ValueError("the scene is not a map")
    w, h = _num(scene.get("width"), "width", 1e-3, 1e3), _num(scene.get("height"), "height",
                                                               1e-3, 1e3)
    rect = ("x0", "y0", "x1", "y1")
    out: dict[str, Any] = {"width": w, "height": h,
                           "tick": int(_num(scene.get("tick"), "tick", 0, 2.0 ** 62))}
    for key in ("walls", "boxes"):
        out[key] = [{**{k: _num(s.get(k), f"{key}.{k}") for k in rect},
                     "color": _color(s.get("color"), f"{key}.color")}
                    for s in _items(scene.get(key, []), key, 10_000)]
    stations = []
    for s in _items(scene.get("stations", []), "stations", 10_000):
        occ = s.get("occupant")
        stations.append({
            "x": _num(s.get("x"), "station x"), "y": _num(s.get("y"), "station y"),
            "radius": _num(s.get("radius"), "station radius", 0, 1e3),
            "supply": _num(s.get("supply", 0), "supply", 0, 1e9),
            "max_supply": _num(s.get("max_supply", 20), "max_supply", 0, 1e9),
            "mode": str(s.get("mode", ""))[:40], "color": _color(s.get("color"), "station color"),
            "occupant": None if occ is None else int(_num(occ, "occupant", 0, 1e6))})
    out["stations"] = stations
    robots = []
    for r in _items(scene.get("robots", []), "robots", 10_000):
        angles = r.get("proximity_angles", [])
        sensors = r.get("sensors", [])
        robots.append({
            "x": _num(r.get("x"), "robot x"), "y": _num(r.get("y"), "robot y"),
            "heading": _num(r.get("heading"), "heading"),
            "radius": _num(r.get("radius"), "robot radius", 0, 1e3),
            "color": _color(r.get("color", [0.0, 0.0, 1.0]), "robot color"),
            "fov": _num(r.get("fov", 1.2566), "fov", 0, 7),
            "proximity_angles": [_num(a, "proximity angle", -7, 7)
                                 for a in (angles if isinstance(angles, list) else [])][:64],
            "proximity_range": _num(r.get("proximity_range", 0.1), "proximity range", 0, 1e3),
            "sensors": [_num(v, "sensor", -1e6, 1e6)
                        for v in (sensors if isinstance(sensors, list) else [])][:256]})
    out["robots"] = robots
    return out


def published_frame(message: Any) -> dict[str, Any]:
    """A page frame from one decoded message of ``swarmevo.distributed.publish``."""
    if not isinstance(message, dict) or message.get("t") != "scene":
        raise ValueError("not a scene message")
    scene = clean_scene(message.get("scene"))
    n = len(scene["robots"])
    scores = message.get("scores", [])
    scores = [_num(s, "score", -1e12, 1e12) for s in (scores if isinstance(scores, list)
                                                       else [])][:n]
    pairs = []
    for p in message.get("migrations", [])[:10_000] if isinstance(message.get("migrations"),
                                                                   list) else []:
        if isinstance(p, list | tuple) and len(p) == 2:
            i, j = (int(_num(v, "robot", 0, n - 1)) for v in p)
            pairs.append([i, j])
    live = message.get("live", [])
    live = {int(_num(v, "robot", 0, max(0, n - 1))) for v in live} \
        if isinstance(live, list) else set()
    return {"t": "frame", "tick": scene["tick"], "scene": scene, "scores": scores,
            "islands": [{"best": None, "size": None, "live": r in live} for r in range(n)],
            "migrations": pairs, "perf": [],
            "dispensed": int(_num(message.get("dispensed", 0), "dispensed", 0, 2.0 ** 62)),
            "finished": False}


class ConnectSource:
    """Scenes from a running arena server's PUB socket (``--publish`` there)."""

    mode = "connect"

    def __init__(self, address: str, window_ticks: int = 2500) -> None:
        from swarmevo.distributed.security import check_address

        try:
            check_address(address, "--connect", bind=False)
        except ValueError as err:
            raise UsageError(str(err)) from None
        self.address = address
        self.window_ticks = int(window_ticks)
        self.label = f"arena server at {address}"
        self.note = ("watching a running arena server (read-only): pause freezes the picture, "
                     "the server runs on; the chart shows points dispensed per "
                     f"{self.window_ticks} ticks")
        self.end = None
        self.last: dict[str, Any] | None = None  # the last frame sent (robot details)
        self._window_tick: int | None = None
        self._window_dispensed = 0

    def chart(self, frame: dict[str, Any]) -> None:
        """Add the chart points of windows that ended before this frame's tick."""
        tick, d = frame["tick"], frame["dispensed"]
        W = self.window_ticks
        if self._window_tick is None or tick < self._window_tick:  # first, or a restart
            self._window_tick, self._window_dispensed = tick // W * W, d
            return
        if tick >= self._window_tick + W:
            self._window_tick = tick // W * W
            frame["perf"] = [[self._window_tick, d - self._window_dispensed]]
            self._window_dispensed = d

    def robot_detail(self, r: int) -> dict[str, Any] | None:
        """What the published scene says of robot ``r``: its sensors and whether a
        brain drives it (outputs, island and genome live in the remote brain)."""
        if self.last is None or not 0 <= r < len(self.last["scene"]["robots"]):
            return None
        return {"robot": r, "tick": self.last["tick"],
                "sensors": self.last["scene"]["robots"][r]["sensors"], "outputs": None,
                "island": None, "live": self.last["islands"][r]["live"],
                "genome_key": None, "genome": None}

    def close(self) -> None:
        pass


# -- the server -------------------------------------------------------------------


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket; a busy or impossible address is a UsageError."""
    if not 0 <= port <= 65535:
        raise UsageError(f"--port {port}: out of range 0..65535")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError:
        raise UsageError(f"--host {host!r}: unknown host") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(64)
    except OSError as err:
        sock.close()
        why = "is busy" if err.errno in (98, 48, 10048) else f"cannot be used ({err.strerror})"
        raise UsageError(f"{host}:{port} {why}; choose another --port (0: any free one)") \
            from None
    sock.setblocking(False)
    return sock


class _Client:
    """One open page: whether it controls the run, what it selected, its message budget."""

    def __init__(self, ws: Any, control: bool, peer: str) -> None:
        self.ws, self.control, self.peer = ws, control, peer
        self.selected: int | None = None
        self.genome_key: str | None = None  # the genome drawing it already has
        self.bucket = Bucket(MESSAGE_RATE, MESSAGE_BURST)


class ViewServer:
    """Serves the page and plays a source; see the module docstring.

    ``start()`` runs it in a background thread (tests), ``serve_forever()`` in
    this one (the command). The socket is bound in the constructor, so a busy
    port is reported before anything is simulated. :attr:`url` is the
    controlling page's address (it carries the run's token); :attr:`viewer_url`
    is a read-only viewer's.
    """

    def __init__(self, source: Any, *, host: str = "127.0.0.1", port: int = 8765,
                 speed: float = 1.0, paused: bool = False, fps: int = FPS,
                 token: str | None = None, max_clients: int = MAX_CLIENTS) -> None:
        self.source = source
        self.sock = bind_socket(host, port)
        self.host, self.port = host, self.sock.getsockname()[1]
        self.allowed = allowed_hosts(host)
        self.token = token or new_token()
        self.speed = math.inf if speed == math.inf else min(max(float(speed), SPEEDS[0]),
                                                              SPEEDS[-1])
        self.paused = bool(paused)
        self.fps = max(1, int(fps))
        self.max_clients = int(max_clients)
        self.clients: dict[Any, _Client] = {}
        self.history: list[list[float]] = []
        self.last: dict[str, Any] | None = None
        self.status: str | None = None
        self.frames_sent = 0
        self.rate: float | None = None  # ticks per wall second lately
        self._tick_seconds = 1e-4  # simulation time per tick, measured as it runs
        self.drops = Drops()
        self.refused = 0  # requests refused for their Host or Origin
        self._changed = True  # a control changed: send a frame even without new ticks
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="swarmevo-view")

    @property
    def viewer_url(self) -> str:
        host = self.host
        if is_wildcard(host):
            host = "127.0.0.1"
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.port}/"

    @property
    def url(self) -> str:
        return f"{self.viewer_url}?token={self.token}"

    @property
    def controllable(self) -> bool:
        """Whether the run itself can be paused and sped up (not a watched server)."""
        return self.source.mode != "connect"

    # -- aiohttp app --------------------------------------------------------------
    def _app(self):
        from aiohttp import web

        @web.middleware
        async def checked(request, handler):
            # DNS rebinding: a page of another name that resolves here is refused
            if not host_allowed(request.headers.get("Host"), self.allowed):
                self.refused += 1
                self.drops.drop("request with a Host that is not this server's",
                                request.remote or "")
                return web.Response(status=403, text="swarmevo view: unknown Host\n")
            if request.path == "/ws" and not origin_allowed(request.headers.get("Origin"),
                                                            self.allowed, self.port):
                self.refused += 1
                self.drops.drop("WebSocket from another origin", request.remote or "")
                return web.Response(status=403, text="swarmevo view: another origin\n")
            response = await handler(request)
            response.headers["X-Frame-Options"] = "DENY"
            response.headers["Content-Security-Policy"] = (
                "default-src 'self'; connect-src 'self'; img-src 'self' data:; "
                "frame-ancestors 'none'")
            response.headers["Referrer-Policy"] = "no-referrer"
            response.headers["Cache-Control"] = "no-store"
            return response

        async def page(request):
            return web.Response(body=_static("view.html"), content_type="text/html")

        async def static(request):
            name = request.match_info["name"]
            if name not in STATIC_TYPES:
                raise web.HTTPNotFound()
            return web.Response(body=_static(name), content_type=STATIC_TYPES[name])

        app = web.Application(middlewares=[checked], client_max_size=1 << 12)
        app.router.add_get("/", page)
        app.router.add_get("/static/{name}", static)
        app.router.add_get("/ws", self._ws)
        return app

    def _hello(self, client: _Client) -> dict[str, Any]:
        src = self.source
        control = client.control and self.controllable
        return {"t": "hello", "mode": src.mode, "label": src.label, "note": src.note,
                "end": src.end, "speeds": [*SPEEDS, "max"], "speed": _speed_out(self.speed),
                "paused": self.paused, "control": control,
                "controls": {"speed": control, "pause": control},
                "chart": {"title": "window performance" if src.mode == "replay" else
                          f"points dispensed per {getattr(src, 'window_ticks', 0):,} ticks",
                          "x": "tick (end of window)",
                          "y": "performance (points dispensed)" if src.mode == "replay"
                          else "points dispensed"}}

    async def _ws(self, request):
        from aiohttp import WSMsgType, web

        if len(self.clients) >= self.max_clients:
            self.drops.drop("page beyond the most pages served at once", request.remote or "")
            return web.Response(status=503, text="swarmevo view: too many pages open\n")
        # a generous heartbeat: a page on a busy machine answers pings late
        ws = web.WebSocketResponse(heartbeat=60, max_msg_size=MAX_MESSAGE)
        await ws.prepare(request)
        client = _Client(ws, token_matches(request.query.get("token"), self.token),
                         request.remote or "")
        self.clients[ws] = client
        try:
            await ws.send_str(json.dumps(self._hello(client)))
            if self.history:
                await ws.send_str(json.dumps({"t": "history", "perf": self.history}))
            if self.last is not None:
                await ws.send_str(json.dumps({**self.last, "migrations": [], "perf": [],
                                              "paused": self.paused,
                                              "speed": self._speed_now()}))
            if self.status:
                await ws.send_str(json.dumps({"t": "status", "message": self.status}))
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    self._command(client, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    self.drops.drop("binary message", client.peer)
                elif msg.type == WSMsgType.ERROR:
                    err = ws.exception()
                    if not isinstance(err, TimeoutError | ConnectionError):  # a peer gone quiet
                        # is no attack; a frame over MAX_MESSAGE or a protocol error is
                        self.drops.drop(f"bad frame ({type(err).__name__})", client.peer)
                    break
        except (TimeoutError, ConnectionError):
            pass
        finally:
            self.clients.pop(ws, None)
        return ws

    def _command(self, client: _Client, text: str) -> None:
        """One message of a page; anything that is not a command it may give is
        dropped (counted, logged at most every few seconds), never raised."""
        if not client.bucket.take():
            self.drops.drop("message beyond the rate limit", client.peer)
            return
        try:
            cmd = parse_command(text, SPEEDS)
        except BadMessage as err:
            self.drops.drop(f"bad message: {err}", client.peer)
            return
        name = cmd["cmd"]
        if name == "select":
            client.selected, client.genome_key = cmd["robot"], None
            self._changed = True
            return
        if not (client.control and self.controllable):
            self.drops.drop(f"{name} from a read-only page", client.peer)
            return
        if name == "pause":
            self.paused = True
        elif name == "play":
            self.paused = False
        elif name == "speed":
            self.speed = cmd["value"]
        self._changed = True

    def _speed_now(self) -> float | str | None:
        return _speed_out(self.speed) if self.controllable else None

    async def _broadcast(self, message: dict[str, Any]) -> None:
        text = json.dumps(message)
        for ws in list(self.clients):
            if ws.closed:
                self.clients.pop(ws, None)
                continue
            with contextlib.suppress(ConnectionError, RuntimeError):
                await ws.send_str(text)

    def _selected(self) -> set[int]:
        return {c.selected for c in self.clients.values() if c.selected is not None}

    def _details(self, robots: set[int]) -> dict[int, dict[str, Any] | None]:
        detail = getattr(self.source, "robot_detail", None)
        return {r: detail(r) if detail is not None else None for r in sorted(robots)}

    async def _send_details(self, details: dict[int, dict[str, Any] | None]) -> None:
        """Each page that selected a robot gets it; a genome drawing only when it changed."""
        for ws, client in list(self.clients.items()):
            r = client.selected
            if r is None or r not in details or ws.closed:
                continue
            d = details[r]
            if d is None:
                message: dict[str, Any] = {"t": "robot", "robot": r, "missing": True}
            else:
                message = {"t": "robot", **d}
                if d.get("genome_key") is not None and d["genome_key"] == client.genome_key:
                    message["genome"] = "same"
                client.genome_key = d.get("genome_key")
            with contextlib.suppress(ConnectionError, RuntimeError):
                await ws.send_str(json.dumps(message))

    async def _send_frame(self, frame: dict[str, Any],
                          details: dict[int, dict[str, Any] | None] | None = None) -> None:
        if frame.get("perf"):
            self.history = (self.history + frame["perf"])[-HISTORY:]
        self.last = frame
        self.frames_sent += 1
        await self._broadcast({**frame, "paused": self.paused, "speed": self._speed_now(),
                               "rate": self.rate})
        if details:
            await self._send_details(details)
        self.drops.flush()

    # -- playing --------------------------------------------------------------------
    async def _play(self) -> None:
        """Simulate at ``speed`` times real time (``inf``: as fast as this machine
        runs); one frame per step, at most ``fps`` a second."""
        loop = asyncio.get_running_loop()
        src = self.source
        step = 1.0 / self.fps
        self._changed = True
        owed, last = 0.0, loop.time()
        done_ticks, rate_from = 0, loop.time()
        while True:
            await asyncio.sleep(max(0.0, last + step - loop.time()))
            now = loop.time()
            dt, last = now - last, now
            if now - rate_from >= 1.0:
                self.rate = done_ticks / (now - rate_from)
                done_ticks, rate_from = 0, now
            finished = src.end is not None and src.tick >= src.end
            if self.paused or finished:
                owed = 0.0
                if self._changed and self.last is not None:  # show the new state at once
                    self._changed = False
                    details = await loop.run_in_executor(self._pool, self._details,
                                                         self._selected())
                    await self._send_frame({**self.last, "migrations": [], "perf": [],
                                            "finished": finished}, details)
                continue
            if self.speed == math.inf:  # simulate for most of a frame's time
                n = int(min(MAX_CHUNK, max(1.0, 0.8 * step / self._tick_seconds)))
            else:
                owed += self.speed * 50.0 * dt
                # never more than 4 frames behind: a slow machine shows a slower run
                owed = min(owed, max(1.0, self.speed * 50.0 * step * 4))
                n = int(owed)
                if n == 0 and not self._changed:
                    continue
                owed -= n
            self._changed = False
            frame, details = await loop.run_in_executor(self._pool, self._advance, n,
                                                        self._selected())
            done_ticks += n
            await self._send_frame(frame, details)

    def _advance(self, n: int, selected: set[int]) -> tuple[dict[str, Any], dict]:
        if n:
            t0 = time.perf_counter()
            self.source.advance(n)
            # seconds per tick (the simulation alone, not the frame), smoothed: "max"
            # sizes its steps by it, so a slow frame does not shrink them
            per_tick = (time.perf_counter() - t0) / n
            self._tick_seconds = 0.7 * self._tick_seconds + 0.3 * max(per_tick, 1e-7)
        return self.source.frame(), self._details(selected)

    async def _watch(self) -> None:
        """``--connect``: forward published scenes, at most ``fps`` a second. Pause
        is each page's own (the page stops drawing); the server runs on."""
        import msgpack
        import zmq
        import zmq.asyncio

        src = self.source
        ctx = zmq.asyncio.Context()
        sub = ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.setsockopt(zmq.MAXMSGSIZE, MAX_PUBLISHED)
        sub.setsockopt(zmq.RCVHWM, 4)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        sub.connect(src.address)
        loop = asyncio.get_running_loop()
        heard = loop.time()
        last_sent = 0.0
        pairs: list = []
        bad = 0
        try:
            while True:
                if await sub.poll(250):
                    raw = await sub.recv()
                    heard = loop.time()
                    try:
                        msg = msgpack.unpackb(raw, raw=False, strict_map_key=True,
                                              max_bin_len=0, max_ext_len=0)
                        frame = published_frame(msg)
                    except Exception as err:  # msgpack raises several types: garbage
                        bad += 1
                        await self._set_status(f"bad scene from {src.address} ({bad} so far): "
                                               f"{type(err).__name__}: {err}"[:300])
                        continue
                    if self.status and not bad:
                        await self._set_status(None)
                    bad = 0
                    src.chart(frame)
                    pairs += frame["migrations"]
                    perf = frame["perf"]
                    if perf:
                        self.history = (self.history + perf)[-HISTORY:]
                    if loop.time() - last_sent >= 1.0 / self.fps or self._changed:
                        self._changed = False
                        last_sent = loop.time()
                        frame["migrations"], pairs = pairs[-1000:], []
                        frame["perf"] = perf
                        self.last = frame
                        src.last = frame
                        self.frames_sent += 1
                        await self._broadcast({**frame, "paused": False, "speed": None})
                        selected = self._selected()
                        if selected:
                            await self._send_details(self._details(selected))
                        self.drops.flush()
                elif loop.time() - heard > NO_SCENE_SECONDS:
                    what = "no scenes" if self.last is None else "no new scenes"
                    await self._set_status(
                        f"{what} from {src.address} for {loop.time() - heard:.0f} s: is "
                        f"`swarmevo arena-server --publish {src.address}` running?")
        finally:
            sub.close(0)
            ctx.term()

    async def _set_status(self, message: str | None) -> None:
        if message == self.status:
            return
        self.status = message
        await self._broadcast({"t": "status", "message": message})

    async def _main(self) -> None:
        from aiohttp import web

        self._stop = asyncio.Event()
        runner = web.AppRunner(self._app(), access_log=None, handle_signals=False,
                               shutdown_timeout=0.5)
        await runner.setup()
        site = web.SockSite(runner, self.sock)
        await site.start()
        task = asyncio.create_task(self._watch() if self.source.mode == "connect"
                                   else self._play())
        self._ready.set()
        try:
            stopper = asyncio.create_task(self._stop.wait())
            done, _ = await asyncio.wait({task, stopper}, return_when=asyncio.FIRST_COMPLETED)
            if task in done and task.exception() is not None:
                self._error = task.exception()
        finally:
            task.cancel()
            for ws in list(self.clients):
                with contextlib.suppress(Exception):
                    await ws.close()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            await runner.cleanup()

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as err:  # reported to whoever waits on us
            self._error = err
        finally:
            self._ready.set()
            loop.close()

    def start(self) -> ViewServer:
        """Run in a background thread; returns once the page can be loaded."""
        self._thread = threading.Thread(target=self._run, name="swarmevo-view", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._error is not None:
            raise self._error
        return self

    def serve_forever(self, seconds: float | None = None) -> None:
        """Run until Ctrl-C (or ``seconds``); a failure of the source is raised."""
        self.start()
        deadline = None if seconds is None else time.monotonic() + seconds
        try:
            while self._thread.is_alive() and (deadline is None or time.monotonic() < deadline):
                self._thread.join(0.2)
        finally:
            self.close()
        if self._error is not None:
            raise self._error

    def close(self) -> None:
        if self._loop is not None and self._stop is not None and self._thread is not None \
                and self._thread.is_alive():
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._stop.set)
            self._thread.join(10)
        self._pool.shutdown(wait=True)
        with contextlib.suppress(OSError):
            self.sock.close()
        self.drops.flush(force=True)
        self.source.close()


def _speed_out(speed: float) -> float | str:
    return "max" if speed == math.inf else speed


# -- the command ----------------------------------------------------------------------


def make_source(*, replay: str | Path | None = None, treatment: str | None = None,
                replicate: int | None = None, connect: str | None = None,
                experiment: str | None = None, population: str | Path | None = None,
                seed: int = 0, tick: int = 0, window_ticks: int = 2500, say=None) -> Any:
    """The source the options ask for (see the module docstring); bad options are
    UsageErrors."""
    from swarmevo.viz.live import ReplaySource, SetupSource

    if tick < 0:
        raise UsageError(f"--tick must be >= 0, got {tick}")
    if sum(x is not None for x in (replay, connect)) > 1:
        raise UsageError("give --replay or --connect, not both")
    if connect is not None:
        if any(x is not None for x in (treatment, replicate, experiment, population)) or tick:
            raise UsageError("--connect watches a running server: no --treatment, "
                             "--replicate, --experiment, --population or --tick")
        return ConnectSource(connect, window_ticks)
    if replay is not None:
        if experiment is not None or population is not None:
            raise UsageError("--replay takes the experiment and populations of its folder: "
                             "no --experiment or --population")
        if treatment is None or replicate is None:
            raise UsageError("--replay needs --treatment and --replicate")
        if replicate < 0:
            raise UsageError(f"--replicate must be >= 0, got {replicate}")
        src: Any = ReplaySource(replay, treatment, replicate)
    else:
        if replicate is not None:
            raise UsageError("--replicate needs --replay")
        src = SetupSource(experiment=experiment, treatment=treatment, population=population,
                          seed=seed, window_ticks=window_ticks)
    if tick:
        if src.end is not None and tick > src.end:
            src.close()
            raise UsageError(f"--tick {tick}: the run has {src.end} ticks")
        if say is not None:
            say(f"swarmevo view: running to tick {tick:,} first")
        src.advance(tick)
    return src


def parse_speed(value: Any) -> float:
    """``--speed``: a multiple of real time in [0.25, 1024], or ``max``."""
    if isinstance(value, str) and value.strip().lower() == "max":
        return math.inf
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not SPEEDS[0] <= v <= MAX_SPEED:
        raise UsageError(f"--speed must be in [{SPEEDS[0]:g}, {MAX_SPEED:g}] or max, "
                         f"got {str(value)[:40]}")
    return v


def _log_to(say_err) -> logging.Handler | None:
    """The command's log lines (dropped messages) on stderr, once."""
    if log.handlers or say_err is None:
        return None

    class _Say(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            with contextlib.suppress(Exception):
                say_err(f"swarmevo view: {record.getMessage()}")

    handler = _Say(logging.INFO)
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    return handler


def view(*, host: str = "127.0.0.1", port: int = 8765, speed: Any = 1.0,
         paused: bool = False, seconds: float | None = None, say=print, say_err=None,
         **options: Any) -> None:
    """``swarmevo view``: serve the live view until Ctrl-C (see the module docstring)."""
    speed = parse_speed(speed)
    probe = bind_socket(host, port)  # a busy port is reported before anything is built
    probe.close()
    try:
        source = make_source(say=say, **options)
    except KeyboardInterrupt:
        say("swarmevo view: stopped")
        return
    try:
        server = ViewServer(source, host=host, port=port, speed=speed, paused=paused)
    except BaseException:
        source.close()
        raise
    handler = _log_to(say_err)
    if not is_loopback_host(host):
        reach = "every interface of this machine" if is_wildcard(host) else host
        say(f"swarmevo view: warning: serving on {reach}, beyond loopback: anyone who can "
            "reach it can watch this run (in the clear); only the URL below, with its "
            "token, can pause it or change its speed")
    say(f"swarmevo view: {source.label} at {server.url} (Ctrl-C stops; without the token "
        "a page only watches)")
    try:
        server.serve_forever(seconds)
    except KeyboardInterrupt:  # the way to stop it: not an error
        say("swarmevo view: stopped")
    finally:
        if handler is not None:
            log.removeHandler(handler)
            log.propagate = True
