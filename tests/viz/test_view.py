"""``swarmevo view``: the live view in a real headless browser (docs/spec.md §4, §3).

The browser tests need Debian's ``chromium`` and ``chromium-driver`` (``.ci/run``
installs them) and the ``selenium`` package (the ``test`` extra); without them
they are skipped with the reason. Every server here listens on loopback, on a
port of its own choosing, and every wait is bounded.
"""

from __future__ import annotations

import json
import math
import shutil
import socket
import time
from pathlib import Path

import pytest

from swarmevo.viz.view import ConnectSource, ViewServer, make_source
from tests.experiment.helpers import write_tiny

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             "/usr/bin/chromium") if p and Path(p).is_file()), None)
DRIVER = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver",
                           "/usr/lib/chromium/chromedriver") if p and Path(p).is_file()), None)
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1200,800")


def _missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    if CHROMIUM is None or DRIVER is None:
        return "no chromium/chromedriver found (apt-get install chromium chromium-driver)"
    return None


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    why = _missing()
    if why:
        pytest.skip(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    driver = webdriver.Chrome(options=opts, service=Service(executable_path=DRIVER))
    driver.set_page_load_timeout(30)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


def wait_for(fn, timeout: float = 20.0, what: str = "condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = fn()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def settle(driver, quiet: float = 0.5, timeout: float = 20.0) -> None:
    """Wait until no frame has arrived for ``quiet`` seconds: after a pause, frames
    already on their way still land (more so on a loaded machine)."""
    end = time.monotonic() + timeout
    last = js(driver, "swarmView.frames")
    since = time.monotonic()
    while time.monotonic() < end:
        time.sleep(0.05)
        now = js(driver, "swarmView.frames")
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet:
            return
    raise AssertionError(f"frames kept arriving for {timeout} s after the pause")


def js(driver, expr: str):
    return driver.execute_script(f"return {expr};")


@pytest.fixture
def served():
    servers = []

    def start(source, **kw):
        server = ViewServer(source, host="127.0.0.1", port=0, **kw).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.close()


def open_page(driver, server):
    driver.get(server.url)
    # generous: a cold Numba cache compiles the arena kernel first (about 30 s)
    wait_for(lambda: js(driver, "window.swarmView && swarmView.frame !== null"), timeout=120,
             what="the first frame")


# -- in the browser -----------------------------------------------------------------


def _near(a, b, tol=3):
    return all(abs(int(x) - int(y)) <= tol for x, y in zip(a, b, strict=True))


@pytest.mark.slow
def test_canvas_shows_the_scene_colours(browser, served):
    server = served(make_source(seed=3, tick=120))
    open_page(browser, server)
    browser.find_element("id", "play").click()  # pause
    wait_for(lambda: js(browser, "swarmView.frame.paused === true"), what="paused")
    settle(browser)
    scene = js(browser, "(swarmView.redraw(), swarmView.frame.scene)")
    robots, stations = scene["robots"], scene["stations"]
    assert len(robots) == 4 and stations

    def pixel(x, y):
        return js(browser, f"swarmView.pixel({x}, {y})")

    def clear_of_robots(x, y, d):
        return all(math.hypot(x - r["x"], y - r["y"]) > r["radius"] + d for r in robots)

    u = max(1.0, 200.0 / js(browser, "swarmView.scale()"))  # metres of 200 px/m text

    def under_a_label(x, y):
        # the text drawn last (view.js): a station's supply at its upper right (11 px,
        # left-aligned, above the anchor) and a robot's number at its lower left
        # (right-aligned, below): at 200 px/m about 0.12 x 0.06 m. A robot charging at a
        # station can sit under it; where the robots are when the pause lands varies.
        for st in stations:
            ax, ay = st["x"] + st["radius"] * 1.45 * 0.8, st["y"] + st["radius"] * 1.45 * 0.8
            if ax - 0.01 * u < x < ax + 0.12 * u and ay - 0.01 * u < y < ay + 0.07 * u:
                return True
        for o in robots:
            ax, ay = o["x"] - o["radius"] * 1.2, o["y"] - o["radius"] * 1.2
            if ax - 0.07 * u < x < ax + 0.01 * u and ay - 0.07 * u < y < ay + 0.01 * u:
                return True
        return False

    checked = 0
    for r in robots:  # the centre keeps the robot's colour (heading tick starts at 40 %)
        if not under_a_label(r["x"], r["y"]):
            assert _near(pixel(r["x"], r["y"]), [round(255 * c) for c in r["color"]]), r
            checked += 1
    assert checked
    checked = 0
    for s in stations:  # in their current colour (docs/spec.md §4 appearance: red, blue or black)
        if clear_of_robots(s["x"], s["y"], s["radius"]) and not under_a_label(s["x"], s["y"]):
            assert _near(pixel(s["x"], s["y"]), [round(255 * c) for c in s["color"]]), s
            checked += 1
    assert checked
    for b in scene["boxes"]:
        cx, cy = (b["x0"] + b["x1"]) / 2, (b["y0"] + b["y1"]) / 2
        assert _near(pixel(cx, cy), [round(255 * c) for c in b["color"]]), b
    # a wall stripe just outside the floor, and bare floor far from everything
    w = scene["walls"][0]
    mx, my = (w["x0"] + w["x1"]) / 2, (w["y0"] + w["y1"]) / 2
    out = (mx, my - 0.02) if my == 0 else (mx, my + 0.02) if my == scene["height"] else \
        (mx - 0.02, my) if mx == 0 else (mx + 0.02, my)
    assert _near(pixel(*out), [round(255 * c) for c in w["color"]]), w
    for k in range(400):
        x, y = 0.05 + (k % 20) * 0.095, 0.05 + (k // 20) * 0.095
        if clear_of_robots(x, y, 0.4) and all(
                math.hypot(x - s["x"], y - s["y"]) > 2 * s["radius"] + 0.05 for s in stations) \
                and not any(b["x0"] - 0.02 < x < b["x1"] + 0.02 and b["y0"] - 0.02 < y
                            < b["y1"] + 0.02 for b in scene["boxes"]):
            assert _near(pixel(x, y), (237, 237, 230)), (x, y)
            break
    else:
        pytest.fail("no bare floor found")


@pytest.mark.slow
def test_ticks_pause_and_speed(browser, served):
    server = served(make_source(seed=1), speed=1.0)
    open_page(browser, server)

    def rate(seconds=1.0):
        t0, k0 = time.monotonic(), js(browser, "swarmView.tick")
        time.sleep(seconds)
        return (js(browser, "swarmView.tick") - k0) / (time.monotonic() - t0)

    real = rate()
    assert 25 < real < 80, real  # real time is 50 ticks per second (SPEC units)
    browser.find_element("id", "play").click()
    wait_for(lambda: js(browser, "swarmView.frame.paused === true"), what="paused")
    held = js(browser, "swarmView.tick")
    time.sleep(0.6)
    assert js(browser, "swarmView.tick") == held
    assert browser.find_element("id", "play").text == "play"
    browser.find_element("id", "play").click()
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element("id", "speed")).select_by_value("8")
    wait_for(lambda: js(browser, "swarmView.speed") == 8, what="speed 8")
    fast = rate()
    assert fast > 4 * real, (real, fast)
    assert "tick" in browser.find_element("id", "tick").text


@pytest.mark.slow
def test_frame_rate_with_four_robots(browser, served):
    """At least 30 frames a second reach the page and are drawn (4 robots), over
    5 s (a second 5 s when the first was slowed by a busy machine)."""
    server = served(make_source(seed=2), speed=2.0)
    open_page(browser, server)
    assert len(js(browser, "swarmView.frame.scene.robots")) == 4
    for _ in range(2):
        m0, d0 = js(browser, "swarmView.frames"), js(browser, "swarmView.draws")
        t0 = time.monotonic()
        time.sleep(5.0)
        m1, d1 = js(browser, "swarmView.frames"), js(browser, "swarmView.draws")
        seconds = time.monotonic() - t0
        received, drawn = (m1 - m0) / seconds, (d1 - d0) / seconds
        print(f"\nframes received {received:.1f}/s, drawn {drawn:.1f}/s over {seconds:.1f} s")
        if received >= 30 and drawn >= 30:
            break
    assert received >= 30 and drawn >= 30, (received, drawn)


@pytest.mark.slow
def test_replay_page(browser, served, tiny_run):
    server = served(make_source(replay=tiny_run, treatment="H-Rec-Struct", replicate=0,
                                tick=2400), speed=16.0)
    open_page(browser, server)
    assert "H-Rec-Struct" in browser.find_element("id", "label").text
    assert "run again from its seed" in browser.find_element("id", "note").text
    wait_for(lambda: js(browser, "swarmView.tick") > 2600, what="the replay to go on")
    islands = js(browser, "swarmView.frame.islands")
    assert len(islands) == 4 and all(i["size"] > 0 for i in islands)
    wait_for(lambda: js(browser, "swarmView.perf.length") >= 3, what="chart points")
    rows = browser.find_elements("css selector", "#robots tbody tr")
    assert len(rows) == 4


@pytest.mark.slow
def test_connect_without_server_says_so_in_the_page(browser, served):
    server = served(ConnectSource(f"tcp://127.0.0.1:{free_port()}"))
    browser.get(server.url)
    text = wait_for(lambda: browser.find_element("id", "message").text, timeout=10,
                    what="the banner")
    assert "no scenes from tcp://127.0.0.1:" in text and "--publish" in text


@pytest.mark.slow
def test_lost_view_server_says_so_in_the_page(browser, served):
    server = served(make_source(seed=0))
    open_page(browser, server)
    server.close()
    text = wait_for(lambda: browser.find_element("id", "message").text, timeout=10,
                    what="the banner")
    assert "lost the connection" in text


# -- replay is the run ------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from swarmevo.experiment.registry import load_experiment
    from swarmevo.experiment.runner import run_experiment

    root = tmp_path_factory.mktemp("tiny")
    exp = load_experiment(str(write_tiny(root, ticks=7500, window=1000)), replicates=1)
    run_experiment(exp, root / "run", workers=1, quiet=True)
    return root / "run"


def test_replay_is_the_run(tiny_run):
    """Replayed from its seed with its islands, the run gives the saved evaluation
    scores, window performances and final populations."""
    import pandas as pd

    src = make_source(replay=tiny_run, treatment="H-Rec-Struct", replicate=0)
    try:
        while src.tick < src.end:
            src.advance(777)  # chunks that cut across evaluations and windows
            frame = src.frame()
            json.dumps(frame)  # plain JSON for the page
        ev = pd.read_parquet(tiny_run / "evaluations.parquet")
        ev = ev[(ev.treatment == "H-Rec-Struct") & (ev.replicate == 0)]
        saved = [[int(t), g.sort_values("robot").score.tolist()] for t, g in ev.groupby("tick")]
        assert src.evaluation_scores() == saved
        win = pd.read_parquet(tiny_run / "windows.parquet")
        win = win[(win.treatment == "H-Rec-Struct") & (win.replicate == 0)]
        assert src.runner.rows[0].windows["performance"] == win.performance.tolist()
        assert src.matches_saved() is True
        assert frame["finished"]
    finally:
        src.close()


# -- command line -----------------------------------------------------------------------


def _cli(args):
    from typer.testing import CliRunner

    from swarmevo.cli import app

    return CliRunner().invoke(app, ["view", *args])


def test_bad_input_is_one_line_and_exit_2(tmp_path, tiny_run):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    try:
        cases = [
            (["--replay", str(tmp_path / "nope"), "--treatment", "P", "--replicate", "0"],
             "no such folder"),
            (["--replay", str(tmp_path), "--treatment", "P", "--replicate", "0"],
             "no experiment.toml"),
            (["--replay", str(tiny_run), "--treatment", "Q", "--replicate", "0"],
             "no such treatment; it has: H-Rec-Struct, P"),
            (["--replay", str(tiny_run), "--treatment", "P", "--replicate", "5"],
             "replicates 0..0"),
            (["--replay", str(tiny_run), "--treatment", "P"], "needs --treatment and --replicate"),
            (["--replay", str(tiny_run), "--treatment", "P", "--replicate", "0", "--tick",
              "99999"], "the run has 7500 ticks"),
            (["--port", str(port)], "is busy"),
            (["--port", "0", "--connect", "not-an-address"], "expected tcp://HOST:PORT"),
            (["--port", "0", "--connect", "tcp://no-such-host.invalid:5"], "unknown host"),
            (["--port", "0", "--connect", "tcp://127.0.0.1:5", "--replicate", "1"],
             "--connect watches a running server"),
            (["--port", "0", "--speed", "5000"], "--speed must be in"),
            (["--port", "0", "--speed", "fast"], "--speed must be in"),
            (["--port", "0", "--speed", "9" * 400], "--speed must be in"),
        ]
        for args, words in cases:
            result = _cli(args)
            assert result.exit_code == 2, (args, result.output)
            lines = [line for line in result.output.splitlines() if line.strip()]
            assert len(lines) == 1 and words in lines[0], (args, result.output)
    finally:
        busy.close()


def test_view_serves_page_and_static_files():
    """Without a browser: the page, its script and the WebSocket hello."""
    import asyncio

    import aiohttp

    server = ViewServer(make_source(seed=0), port=0, paused=True).start()
    try:
        async def fetch():
            async with aiohttp.ClientSession() as session:
                async with session.get(server.url) as r:
                    page = await r.text()
                async with session.get(server.viewer_url + "static/view.js") as r:
                    script = await r.text()
                async with session.get(server.viewer_url + "static/../cli.py") as r:
                    missing = r.status
                async with session.ws_connect(server.viewer_url + "ws") as ws:
                    hello = json.loads((await ws.receive(timeout=10)).data)
            return page, script, missing, hello

        page, script, missing, hello = asyncio.run(asyncio.wait_for(fetch(), 20))
        assert "<canvas id=\"arena\"" in page and "swarmView" in script
        assert missing == 404
        assert hello["t"] == "hello" and hello["mode"] == "setup" and hello["paused"]
    finally:
        server.close()


# -- watching an arena server -----------------------------------------------------------


class _ServerWithRobot:
    """An insecure loopback arena server publishing scenes, driven by one scripted
    robot (constant motors) in lockstep, both in background threads."""

    def __init__(self, publish: str) -> None:
        import threading

        import zmq

        from swarmevo.distributed import world_protocol as wp
        from swarmevo.distributed.security import Security
        from swarmevo.distributed.server import ArenaServer

        self.server = ArenaServer(seed=0, bind="tcp://127.0.0.1:0", wait_for=1,
                                  security=Security(), publish=publish)
        self.done = threading.Event()
        self.ticks = 0

        def robot():
            ctx = zmq.Context()
            sock = ctx.socket(zmq.DEALER)
            sock.setsockopt(zmq.LINGER, 0)
            sock.connect(self.server.address)
            hello = wp.encode("hello", migrate="tcp://127.0.0.1:9", slot=-1)
            joined = False
            try:
                while not self.done.is_set():
                    if not sock.poll(200):
                        if not joined:  # as real robots do: ask again until welcomed
                            sock.send(hello)
                        continue
                    m = wp.decode(sock.recv(), "server")
                    joined = joined or m["t"] in ("welcome", "obs")
                    if m["t"] == "obs":
                        sock.send(wp.encode("act", tick=m["tick"], motors=[0.6, 0.4]))
                        self.ticks = m["tick"]
                        time.sleep(0.002)  # about 400 ticks per second
                    elif m["t"] == "stop":
                        break
            finally:
                sock.close(0)
                ctx.term()

        self.threads = [threading.Thread(target=self.server.serve, daemon=True),
                        threading.Thread(target=robot, daemon=True)]
        for t in self.threads:
            t.start()

    def close(self) -> None:
        self.server.stop()
        self.done.set()
        for t in self.threads:
            t.join(10)


@pytest.mark.slow
def test_connect_watches_a_running_server(browser, served):
    address = f"tcp://127.0.0.1:{free_port()}"
    world = _ServerWithRobot(address)
    try:
        server = served(make_source(connect=address))
        try:
            open_page(browser, server)
        except AssertionError as err:
            raise AssertionError(f"{err}; robot ticks {world.ticks}, world {world.server.stats}, "
                                 f"published {world.server.publisher.sent}, view sent "
                                 f"{server.frames_sent}, view status {server.status!r}, "
                                 f"page {js(browser, '[swarmView.messages, swarmView.status]')}"
                                 ) from None
        first = js(browser, "swarmView.tick")
        wait_for(lambda: js(browser, "swarmView.tick") > first + 50, what="published ticks")
        assert "arena server at" in browser.find_element("id", "label").text
        frame = js(browser, "swarmView.frame")
        assert len(frame["scene"]["robots"]) == 4
        assert [i["live"] for i in frame["islands"]] == [True, False, False, False]
        assert js(browser, "document.getElementById('speed').disabled")
        browser.find_element("id", "play").click()  # pause: the picture freezes
        time.sleep(0.3)
        held = js(browser, "swarmView.tick")
        time.sleep(0.5)
        assert js(browser, "swarmView.tick") == held and world.ticks > held
        assert not browser.find_element("id", "message").text
    finally:
        world.close()
    assert world.server.publisher is not None and world.server.publisher.sent > 0


def test_publish_address_errors_are_one_line():
    from swarmevo.distributed.security import Security
    from swarmevo.distributed.server import ArenaServer

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        with pytest.raises(ValueError, match="cannot publish on"):
            ArenaServer(bind="tcp://127.0.0.1:0", security=Security(),
                        publish=f"tcp://127.0.0.1:{busy.getsockname()[1]}")
    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        ArenaServer(bind="tcp://127.0.0.1:0", security=Security(), publish="nonsense")


def test_publishing_never_changes_the_simulation():
    """The publisher reads the scene between ticks (``ArenaBatch.scene``, which
    senses); an arena stepped so gives exactly the states of one that is not."""
    import numpy as np
    import zmq

    from swarmevo.arena.batch import ArenaBatch
    from swarmevo.arena.config import ArenaConfig
    from swarmevo.distributed.publish import ScenePublisher

    config = ArenaConfig(sensor_noise=0.05, actuator_noise=0.1)
    watched, plain = (ArenaBatch(config, [11], [[]]) for _ in range(2))
    rng = np.random.default_rng(0)
    ctx = zmq.Context()
    pub = ScenePublisher(f"tcp://127.0.0.1:{free_port()}", ctx, rate=1000.0)
    try:
        for _ in range(300):
            actions = rng.uniform(-1, 1, (1, config.n_robots, 2))
            obs_w, obs_p = watched.observations(), plain.observations()
            assert np.array_equal(obs_w, obs_p)
            enc = watched.step_actions(actions)
            plain.step_actions(actions)
            pub.step(watched, watched.scores[0], zip(enc.robot_a.tolist(), enc.robot_b.tolist(),
                                                     strict=True), [0, 1])
        a, b = watched.state_dict(), plain.state_dict()
        assert a["tick"] == b["tick"] == 300
        for key, value in b["state"].items():
            assert np.array_equal(a["state"][key], value), key
        assert pub.sent > 0
    finally:
        pub.close()
        ctx.term()


# -- the view as an instrument ----------------------------------------------------------

HUNDRED = """
name = "hundred"
description = "100 robots at the paper's density (4 robots in 2 x 2 m)"
seed = 1
replicates = 1
ticks = 10000
window_ticks = 250

[arena]
n_robots = 100
width = 10.0
height = 10.0

[ea]

[[treatments]]
name = "H"
network = "H"
population = "random"
schedule = [{ kind = "change", tick = 0, mode = "red_blinking" }]
"""


def click_scene(driver, x, y):
    """A real pointer click on the canvas at scene point (x, y)."""
    from selenium.webdriver.common.action_chains import ActionChains

    c, r = js(driver, f"swarmView.toPixel({x}, {y})")
    arena = driver.find_element("id", "arena")
    size = js(driver, "[arena.getBoundingClientRect().width, arena.width]")
    f = size[0] / size[1]  # CSS pixels per canvas pixel
    ActionChains(driver).move_to_element_with_offset(
        arena, int(c * f - size[0] / 2), int(r * f - arena.size["height"] / 2)).click().perform()


def no_overflow(driver):
    """The page fits the window: nothing scrolls but the lists meant to."""
    return js(driver, "[document.documentElement.scrollWidth <= innerWidth, "
                      "document.documentElement.scrollHeight <= innerHeight, "
                      "document.getElementById('arena').getBoundingClientRect().right <= innerWidth, "
                      "document.getElementById('chart').getBoundingClientRect().right <= innerWidth]")


@pytest.mark.slow
def test_instrument_with_four_robots(browser, served, tiny_run):
    """Legend, labelled chart with its history, robot selection (sensors, outputs, island,
    genome, live), zoom and pan, and the speed up to max, on a replayed run."""
    server = served(make_source(replay=tiny_run, treatment="H-Rec-Struct", replicate=0,
                                tick=3100), speed=1.0)
    open_page(browser, server)
    legend = browser.find_element("id", "legend").text
    for words in ("robot", "view cone", "proximity ray", "station", "supply", "migration",
                  "wall", "box", "selected"):
        assert words in legend, words
    # the chart: labelled, with the windows closed before the page opened (history)
    assert js(browser, "swarmView.hello.chart") == {
        "title": "window performance", "x": "tick (end of window)",
        "y": "performance (points dispensed)"}
    assert js(browser, "swarmView.perf.length") >= 3  # windows ended at 1000, 2000, 3000
    assert "windows; last" in browser.find_element("id", "chart-note").text
    assert all(no_overflow(browser))

    browser.find_element("id", "play").click()  # pause: robots stay where the click goes
    wait_for(lambda: js(browser, "swarmView.frame.paused === true"), what="paused")
    settle(browser)
    js(browser, "(swarmView.redraw(), 0)")
    r = js(browser, "swarmView.frame.scene.robots[2]")
    click_scene(browser, r["x"], r["y"])
    wait_for(lambda: js(browser, "swarmView.selected") == 2, what="robot 2 selected")
    detail = wait_for(lambda: js(browser, "swarmView.detail"), what="robot 2's details")
    assert detail["robot"] == 2 and len(detail["sensors"]) == 12
    assert len(detail["outputs"]) == 2 and all(-1 <= v <= 1 for v in detail["outputs"])
    isl = detail["island"]
    assert isl["mu"] == len(isl["fitness"]) == len(isl["sizes"]) and isl["mu"] > 1
    genome = js(browser, "swarmView.genome")
    kinds = [n["kind"] for n in genome["nodes"]]
    assert kinds.count("input") == 12 and kinds.count("output") == 2
    assert genome["genes"] == genome["hidden"] + genome["n_links"] > 0
    assert not browser.find_element("id", "robot").get_attribute("hidden")
    assert "island: " in browser.find_element("id", "island").text
    assert browser.find_element("css selector", "#robots tbody tr.selected").text.startswith("2")
    # live: the details follow the robot as the run goes on
    browser.find_element("id", "play").click()
    t0 = detail["tick"]
    wait_for(lambda: js(browser, "swarmView.detail.tick") > t0 + 50, what="live details")

    # zoom about a point keeps that point where it was; pan moves the scene with the pointer
    js(browser, "(swarmView.fit(), 0)")
    k1 = js(browser, "swarmView.scale()")
    before = js(browser, "swarmView.toPixel(0.5, 0.5)")
    js(browser, f"(swarmView.zoomBy(2, {before[0]}, {before[1]}), 0)")
    assert js(browser, "swarmView.scale()") == pytest.approx(2 * k1)
    assert js(browser, "swarmView.toPixel(0.5, 0.5)") == pytest.approx(before)
    js(browser, "(swarmView.panBy(30, -20), 0)")
    after = js(browser, "swarmView.toPixel(0.5, 0.5)")
    assert after == pytest.approx([before[0] + 30, before[1] - 20])
    browser.find_element("id", "zoom-fit").click()
    assert js(browser, "swarmView.scale()") == pytest.approx(k1)


@pytest.mark.slow
def test_speed_up_to_as_fast_as_it_runs(browser, served):
    server = served(make_source(seed=6), speed=1.0)
    open_page(browser, server)
    labels = [o.text for o in browser.find_elements("css selector", "#speed option")]
    assert labels[-2:] == ["1024×", "max (as fast as it runs)"]
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element("id", "speed")).select_by_value("16")
    wait_for(lambda: js(browser, "swarmView.speed") == 16, what="speed 16")
    wait_for(lambda: (js(browser, "swarmView.rate") or 0) > 0, what="a rate")
    time.sleep(2.2)
    fixed = js(browser, "swarmView.rate")
    Select(browser.find_element("id", "speed")).select_by_value("max")
    wait_for(lambda: js(browser, "swarmView.speed") == "max", what="speed max")
    time.sleep(3.2)
    fastest = js(browser, "swarmView.rate")
    print(f"\nticks per second at 16x: {fixed:.0f}, at max: {fastest:.0f}")
    assert 0.5 * 16 * 50 < fixed < 1.5 * 16 * 50, fixed
    assert fastest > 2 * fixed, (fixed, fastest)
    assert "ticks/s" in browser.find_element("id", "rate").text


@pytest.mark.slow
def test_a_viewer_page_pauses_only_itself(browser, served):
    server = served(make_source(seed=4), speed=2.0)
    browser.get(server.viewer_url)  # no token: a viewer
    wait_for(lambda: js(browser, "window.swarmView && swarmView.frame !== null"), timeout=120,
             what="the first frame")
    assert js(browser, "swarmView.control") is False
    assert "viewer" in browser.find_element("id", "role").text
    assert js(browser, "document.getElementById('speed').disabled")
    browser.find_element("id", "play").click()
    held = js(browser, "swarmView.tick")
    t0 = server.source.tick
    time.sleep(1.0)
    assert js(browser, "swarmView.tick") == held  # this page froze
    assert server.paused is False and server.source.tick > t0 + 20  # the run did not
    browser.find_element("id", "play").click()
    wait_for(lambda: js(browser, "swarmView.tick") > held, what="the picture to go on")


@pytest.mark.slow
def test_a_hundred_robots_fit_the_page(browser, served, tmp_path):
    path = tmp_path / "hundred.toml"
    path.write_text(HUNDRED)
    server = served(make_source(experiment=str(path), window_ticks=250), speed=2.0)
    open_page(browser, server)
    assert len(js(browser, "swarmView.frame.scene.robots")) == 100
    wait_for(lambda: len(browser.find_elements("css selector", "#robots tbody tr")) == 100,
             what="100 rows")
    assert all(no_overflow(browser)), no_overflow(browser)
    box = js(browser, "[document.getElementById('robots-box').scrollHeight, "
                      "document.getElementById('robots-box').clientHeight]")
    assert box[0] > box[1]  # the table scrolls inside its box
    # the whole 10 x 10 m arena is on the canvas, inside the window
    corners = [js(browser, f"swarmView.toPixel({x}, {y})") for x in (0, 10) for y in (0, 10)]
    size = js(browser, "[arena.width, arena.height]")
    assert all(0 <= c <= size[0] and 0 <= r <= size[1] for c, r in corners), (corners, size)
    # select robot 57 from its row, zoom in on it: its number is drawn
    rows = browser.find_elements("css selector", "#robots tbody tr")
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", rows[57])
    rows[57].click()
    wait_for(lambda: js(browser, "swarmView.selected") == 57, what="robot 57")
    detail = wait_for(lambda: js(browser, "swarmView.detail"), timeout=60,
                      what="robot 57's details")
    assert detail["robot"] == 57 and len(detail["sensors"]) == 12
    assert detail["island"] is None and js(browser, "swarmView.genome.genes") > 0
    r = js(browser, "swarmView.frame.scene.robots[57]")
    c, row = js(browser, f"swarmView.toPixel({r['x']}, {r['y']})")
    js(browser, f"(swarmView.zoomBy(8, {c}, {row}), 0)")
    assert js(browser, "swarmView.scale() * swarmView.frame.scene.robots[0].radius") >= 6
    assert all(no_overflow(browser))
    # frames keep coming and are drawn at 100 robots
    f0, d0 = js(browser, "swarmView.frames"), js(browser, "swarmView.draws")
    time.sleep(3.0)
    f1, d1 = js(browser, "swarmView.frames"), js(browser, "swarmView.draws")
    print(f"\n100 robots: {(f1 - f0) / 3:.1f} frames/s received, {(d1 - d0) / 3:.1f} drawn")
    assert f1 > f0 and d1 > d0
