"""Who may use ``swarmevo view`` and what its WebSocket takes (swarmevo.viz.guard).

Against a real ``ViewServer`` on loopback (a stand-in source, so nothing is
compiled), driven by aiohttp's client with the headers a hostile page or a DNS
rebinding would send: Host and Origin checks, the per-run token, read-only
watchers, a bounded corpus of hostile messages, floods, and a hypothesis fuzz
of messages. Every wait is bounded.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math

import aiohttp
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmevo.viz import guard
from swarmevo.viz.guard import BadMessage, Bucket, Drops, parse_command
from swarmevo.viz.view import SPEEDS, ConnectSource, ViewServer
from tests.viz.fakes import FakeSource


@pytest.fixture
def server():
    s = ViewServer(FakeSource(), host="127.0.0.1", port=0, paused=False).start()
    yield s
    s.close()


def run(coro, timeout: float = 30.0):
    return asyncio.run(asyncio.wait_for(coro, timeout))


async def _get(url: str, headers: dict | None = None) -> int:
    async with aiohttp.ClientSession() as session, session.get(url, headers=headers) as r:
        await r.read()
        return r.status


async def _ws_status(url: str, headers: dict) -> int:
    async with aiohttp.ClientSession() as session:
        try:
            async with session.ws_connect(url, headers=headers):
                return 101
        except aiohttp.WSServerHandshakeError as err:
            return err.status


async def _hello(url: str, headers: dict | None = None) -> dict:
    async with aiohttp.ClientSession() as session, session.ws_connect(url, headers=headers) as ws:
        return json.loads((await ws.receive(timeout=10)).data)


def ws_url(server, token: str | None = None) -> str:
    base = f"http://127.0.0.1:{server.port}/ws"
    return base if token is None else f"{base}?token={token}"


async def _send(url: str, messages, then_close: bool = True):
    """Open a page socket, send ``messages`` (str: text, bytes: binary), read until
    quiet; returns the hello and whether the server closed the socket."""
    async with aiohttp.ClientSession() as session, session.ws_connect(url) as ws:
        hello = json.loads((await ws.receive(timeout=10)).data)
        for m in messages:
            if ws.closed:
                break
            if isinstance(m, bytes):
                await ws.send_bytes(m)
            else:
                await ws.send_str(m)
        closed = False
        end = asyncio.get_running_loop().time() + 0.5
        while asyncio.get_running_loop().time() < end:
            try:
                msg = await ws.receive(timeout=0.1)
            except TimeoutError:
                continue
            if msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                            aiohttp.WSMsgType.CLOSING, aiohttp.WSMsgType.ERROR):
                closed = True
                break
        return hello, closed


# -- Host and Origin ------------------------------------------------------------------------


def test_host_header_must_name_this_server(server):
    port = server.port
    base = f"http://127.0.0.1:{port}"
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", "localhost", f"[::1]:{port}",
                 f"LOCALHOST.:{port}"):
        assert run(_get(base + "/", {"Host": host})) == 200, host
        assert run(_get(base + "/static/view.js", {"Host": host})) == 200, host
    for host in ("evil.example", f"evil.example:{port}", f"127.0.0.1.evil.example:{port}",
                 f"localhost.evil.example:{port}", "127.0.0.1:99999", "[::1", "a:b:c",
                 "", "x" * 400):
        for path in ("/", "/static/view.js", "/ws"):
            assert run(_get(base + path, {"Host": host})) == 403, (host, path)
    assert server.refused > 0


def test_websocket_origin_must_be_the_page(server):
    port = server.port
    url = ws_url(server)
    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}",
                   f"http://[::1]:{port}"):
        assert run(_ws_status(url, {"Origin": origin})) == 101, origin
    for origin in ("http://evil.example", f"http://evil.example:{port}", "null",
                   f"http://127.0.0.1:{port + 1}", "http://127.0.0.1", f"file://127.0.0.1:{port}",
                   f"http://127.0.0.1:{port}/x", f"http://user@evil.example:{port}",
                   "http://[::1", "o" * 400):
        assert run(_ws_status(url, {"Origin": origin})) == 403, origin
    # a client with no Origin is not a browser page: it may watch
    assert run(_ws_status(url, {})) == 101


def test_a_cross_origin_page_reads_no_frames_and_pauses_nothing(server):
    async def attack():
        async with aiohttp.ClientSession() as session:
            with pytest.raises(aiohttp.WSServerHandshakeError):
                async with session.ws_connect(ws_url(server, server.token),
                                              headers={"Origin": "http://evil.example"}):
                    pass
    run(attack())
    assert server.paused is False


def test_allowed_hosts():
    assert "localhost" in guard.allowed_hosts("127.0.0.1")
    assert guard.allowed_hosts("::1") >= {"::1", "localhost"}
    assert guard.allowed_hosts("192.0.2.7") == frozenset({"192.0.2.7"})
    assert guard.allowed_hosts("viewer.example") == frozenset({"viewer.example"})
    wild = guard.allowed_hosts("0.0.0.0")
    assert "localhost" in wild and guard._normal(__import__("socket").gethostname()) in wild
    assert guard.split_host("[::1]:80") == ("::1", 80)
    assert guard.split_host("h:65536") is None and guard.split_host("h:-1") is None


# -- the token: who controls the run ----------------------------------------------------------


def test_only_the_page_with_the_token_controls_the_run(server):
    assert f"?token={server.token}" in server.url and "token" not in server.viewer_url
    viewer = run(_hello(ws_url(server)))
    assert viewer["control"] is False and viewer["controls"] == {"speed": False, "pause": False}
    wrong = run(_hello(ws_url(server, "x" + server.token[1:])))
    assert wrong["control"] is False
    before = server.drops.total
    run(_send(ws_url(server), ['{"cmd": "pause"}', '{"cmd": "speed", "value": 8}']))
    assert server.paused is False and server.speed == 1.0
    assert server.drops.total == before + 2
    owner = run(_hello(ws_url(server, server.token)))
    assert owner["control"] is True
    run(_send(ws_url(server, server.token), ['{"cmd": "pause"}', '{"cmd": "speed", "value": 8}']))
    assert server.paused is True and server.speed == 8.0
    run(_send(ws_url(server, server.token), ['{"cmd": "speed", "value": "max"}']))
    assert server.speed == math.inf
    run(_send(ws_url(server, server.token), ['{"cmd": "play"}']))
    assert server.paused is False


def test_a_viewer_may_select_robots_and_gets_their_details(server):
    async def select():
        async with aiohttp.ClientSession() as session, \
                session.ws_connect(ws_url(server)) as ws:
            await ws.send_str('{"cmd": "select", "robot": 1}')
            end = asyncio.get_running_loop().time() + 10
            while asyncio.get_running_loop().time() < end:
                m = json.loads((await ws.receive(timeout=10)).data)
                if m["t"] == "robot":
                    return m
        return None

    detail = run(select())
    assert detail is not None and detail["robot"] == 1 and detail["outputs"] == [0.5, -0.5]


def test_watching_a_server_nobody_can_pause_it():
    from tests.viz.test_view import free_port

    s = ViewServer(ConnectSource(f"tcp://127.0.0.1:{free_port()}"), port=0).start()
    try:
        hello = run(_hello(ws_url(s, s.token)))
        assert hello["control"] is False and hello["controls"]["pause"] is False
        run(_send(ws_url(s, s.token), ['{"cmd": "pause"}']))
        assert s.paused is False
    finally:
        s.close()


def test_binding_beyond_loopback_warns(monkeypatch):
    import swarmevo.viz.view as v

    monkeypatch.setattr(v, "make_source", lambda **kw: FakeSource())
    lines: list[str] = []
    v.view(host="0.0.0.0", port=0, seconds=0.2, say=lines.append)
    assert any("warning: serving on every interface" in line for line in lines), lines
    assert any("?token=" in line for line in lines)
    lines.clear()
    v.view(host="127.0.0.1", port=0, seconds=0.2, say=lines.append)
    assert not any("warning" in line for line in lines), lines


# -- hostile messages ---------------------------------------------------------------------------

HOSTILE = [
    '{"cmd": "speed", "value": ' + "9" * 400 + "}",  # a 400-digit speed
    '{"cmd": "speed", "value": -' + "9" * 40 + "}",
    "[" * 200 + "]" * 200,  # deep nesting, short enough to parse
    '{"a":' * 60 + "1" + "}" * 60,
    '{"cmd": "speed", "value": 1e400}', '{"cmd": "speed", "value": NaN}',
    '{"cmd": "speed", "value": Infinity}', '{"cmd": "speed", "value": -Infinity}',
    '{"cmd": "speed", "value": "fast"}', '{"cmd": "speed", "value": true}',
    '{"cmd": "speed", "value": 3}', '{"cmd": "speed", "value": 0.0}', '{"cmd": "speed"}',
    '{"cmd": "speed", "value": [1]}', '{"cmd": "pause", "x": 1}', '{"cmd": ["pause"]}',
    '{"cmd": {}}', '{"cmd": null}', '{"cmd": "exec"}', '"pause"', "null", "[]", "1", "",
    "{", '{"cmd": "select", "robot": -1}', '{"cmd": "select", "robot": 1e9}',
    '{"cmd": "select", "robot": 99999999}', '{"cmd": "select", "robot": "0"}',
    '{"cmd": "select"}', "x" * 300, b"\x00\x01binary", b"",
]


def _no_tracebacks(caplog):
    bad = [r for r in caplog.records if r.exc_info or r.levelno >= logging.ERROR]
    assert not bad, [(r.name, r.getMessage()) for r in bad]


def test_hostile_messages_are_dropped_not_raised(server, caplog):
    caplog.set_level(logging.DEBUG)
    hello, closed = run(_send(ws_url(server, server.token), HOSTILE))
    assert hello["t"] == "hello" and not closed
    assert server.speed == 1.0 and server.paused is False and server._error is None
    assert server.drops.total == len(HOSTILE)
    lines = [r for r in caplog.records if r.name == "swarmevo.viz.view"]
    assert 1 <= len(lines) <= 2, [r.getMessage() for r in lines]  # rate-limited
    assert "dropped:" in lines[0].getMessage()
    _no_tracebacks(caplog)
    assert run(_hello(ws_url(server)))["t"] == "hello"  # still serving


def test_huge_frames_close_that_socket_only(server, caplog):
    caplog.set_level(logging.DEBUG)
    for big in ("[" * 100_000, '{"cmd": "pause", "pad": "' + "x" * 70_000 + '"}'):
        _, closed = run(_send(ws_url(server, server.token), [big]))
        assert closed
    assert server.paused is False and server._error is None
    _no_tracebacks(caplog)
    assert run(_hello(ws_url(server)))["t"] == "hello"


def test_a_flood_is_rate_limited(server, caplog):
    caplog.set_level(logging.DEBUG)
    flood = ['{"cmd": "select", "robot": 0}'] * 3000
    hello, _ = run(_send(ws_url(server), flood))
    assert hello["t"] == "hello"
    # a burst of 40 gets through, then 20 a second however long the sending takes
    assert server.drops.total >= 2500
    lines = [r for r in caplog.records if r.name == "swarmevo.viz.view"]
    assert 1 <= len(lines) <= 2
    _no_tracebacks(caplog)


def test_too_many_pages_are_refused(server):
    server.max_clients = 2

    async def many():
        async with aiohttp.ClientSession() as session:
            a = await session.ws_connect(ws_url(server))
            b = await session.ws_connect(ws_url(server))
            await a.receive(timeout=10)
            await b.receive(timeout=10)
            try:
                with pytest.raises(aiohttp.WSServerHandshakeError) as err:
                    await session.ws_connect(ws_url(server))
                return err.value.status
            finally:
                await a.close()
                await b.close()

    assert run(many()) == 503


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                max_size=4),
    max_leaves=20)
commands = st.fixed_dictionaries({"cmd": st.sampled_from(["pause", "play", "speed", "select",
                                                          "x"])},
                                 optional={"value": json_values, "robot": json_values})


@settings(max_examples=400, deadline=None)
@given(st.one_of(st.text(max_size=300), json_values.map(json.dumps), commands.map(json.dumps)))
def test_parse_command_takes_only_commands(text):
    try:
        cmd = parse_command(text, SPEEDS)
    except BadMessage:
        return
    assert cmd["cmd"] in guard.COMMANDS
    if cmd["cmd"] == "speed":
        assert cmd["value"] == math.inf or cmd["value"] in SPEEDS
    if cmd["cmd"] == "select":
        assert cmd["robot"] is None or (isinstance(cmd["robot"], int) and cmd["robot"] >= 0)


@pytest.fixture(scope="module")
def fuzzed():
    s = ViewServer(FakeSource(), host="127.0.0.1", port=0).start()
    yield s
    s.close()


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.one_of(st.text(max_size=300), json_values.map(json.dumps),
                          commands.map(json.dumps), st.binary(max_size=64)), max_size=20))
def test_fuzzed_messages_never_break_the_server(fuzzed, messages):
    hello, _ = run(_send(ws_url(fuzzed, fuzzed.token), messages))
    assert hello["t"] == "hello"
    assert fuzzed._error is None and fuzzed._thread.is_alive()
    assert fuzzed.speed == math.inf or fuzzed.speed in SPEEDS


# -- the pieces -----------------------------------------------------------------------------------


def test_bucket_and_drops_with_a_fake_clock():
    now = [0.0]
    clock = lambda: now[0]  # noqa: E731
    b = Bucket(rate=10, burst=5, clock=clock)
    assert sum(b.take() for _ in range(20)) == 5
    now[0] += 1.0
    assert sum(b.take() for _ in range(20)) == 5  # refilled to the burst, not beyond
    lines = []

    class L:
        def warning(self, fmt, *args):
            lines.append(fmt % args)

    d = Drops(every=5, clock=clock, logger=L())
    for _ in range(1000):
        d.drop("bad message: x", "1.2.3.4")
    assert len(lines) == 1 and d.total == 1000
    now[0] += 5.0
    d.drop("binary message")
    assert len(lines) == 2 and "999 x bad message: x (from 1.2.3.4)" in lines[1]


def test_parse_command_cases():
    assert parse_command('{"cmd": "speed", "value": 2}', SPEEDS) == {"cmd": "speed",
                                                                       "value": 2.0}
    assert parse_command('{"cmd":"speed","value":"max"}', SPEEDS)["value"] == math.inf
    assert parse_command('{"cmd": "select", "robot": null}', SPEEDS) == {"cmd": "select",
                                                                          "robot": None}
    for bad in HOSTILE:
        if isinstance(bad, str):
            with pytest.raises(BadMessage):
                parse_command(bad, SPEEDS)


# -- publishing beyond loopback without keys -----------------------------------------------------


def test_insecure_publish_beyond_loopback_is_refused():
    from swarmevo.distributed import arena_server, swarm

    with pytest.raises(ValueError, match="--insecure is only allowed on loopback; --publish"):
        arena_server(bind="tcp://127.0.0.1:0", insecure=True, publish="tcp://0.0.0.0:5599")
    with pytest.raises(ValueError, match="--insecure is only allowed on loopback; --publish"):
        swarm(robots=1, insecure=True, publish="tcp://0.0.0.0:5599", out="/nonexistent/x")
    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        swarm(robots=1, insecure=True, publish="nonsense", out="/nonexistent/x")


def test_cli_refuses_insecure_publish_beyond_loopback(tmp_path):
    from typer.testing import CliRunner

    from swarmevo.cli import app

    for args in (["arena-server", "--insecure", "--publish", "tcp://0.0.0.0:5599"],
                 ["swarm", "--insecure", "--robots", "1", "--out", str(tmp_path / "s"),
                  "--publish", "tcp://0.0.0.0:5599"]):
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert len(lines) == 1 and "--publish" in lines[0] and "loopback" in lines[0], lines
    assert not (tmp_path / "s").exists()  # refused before anything started


@pytest.mark.slow
def test_the_one_command_swarm_can_be_watched(tmp_path):
    """``swarm(publish=ADDR)``: its server publishes scenes a watcher receives."""
    import threading

    import msgpack
    import zmq

    from swarmevo.distributed import swarm
    from swarmevo.viz.view import published_frame
    from tests.viz.test_view import free_port

    address = f"tcp://127.0.0.1:{free_port()}"
    result: dict = {}
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(address)
    thread = threading.Thread(target=lambda: result.update(swarm(
        robots=1, ticks=5000, insecure=True, publish=address, out=tmp_path / "s",
        timeout=240)), daemon=True)
    thread.start()
    try:
        assert sub.poll(240_000), "no scene from the swarm's server"
        frame = published_frame(msgpack.unpackb(sub.recv(), raw=False))
        assert len(frame["scene"]["robots"]) == 1 and frame["tick"] >= 0
    finally:
        sub.close(0)
        ctx.term()
    thread.join(300)
    assert result and not result["failed"], result
