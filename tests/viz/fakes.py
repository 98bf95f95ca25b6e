"""A tiny stand-in for ``ArenaBatch`` (docs/design.md "Arena"): enough for the clips.

One arena, robots driving in circles, stations blinking per docs/spec.md §4 (black
while ``(t + phase) % 10 < 5``, else lit), so animation tests run without
compiling the arena kernel.
"""

from __future__ import annotations

import math

import numpy as np

from tests.viz.scenes import BLACK, BLUE, RED, make_scene, robot, station


class FakeBatch:
    def __init__(self, n_robots: int = 2, phases=(0, 3)):
        self.tick = 0
        self.phases = list(phases)
        self.stations_xy = [(1.0, 1.0), (1.5, 0.3)][: len(self.phases)]
        self.modes = ["red_blinking", "blue_blinking"][: len(self.phases)]
        self.n_robots = n_robots
        self.scores = np.zeros((1, n_robots))
        self.dispensed = np.zeros(1, dtype=np.int64)

    def color(self, k: int, t: int) -> list[float]:
        if (t + self.phases[k]) % 10 < 5:
            return list(BLACK)
        return list(RED if self.modes[k] == "red_blinking" else BLUE)

    def scene(self, a: int) -> dict:
        assert a == 0
        t = self.tick
        robots = [robot(0.3 + 0.1 * i + 0.1 * math.cos(0.02 * t), 1.6 + 0.1 * math.sin(0.02 * t),
                        heading=0.02 * t + math.pi / 2) for i in range(self.n_robots)]
        stations = [station(x, y, self.color(k, t), mode=m)
                    for k, ((x, y), m) in enumerate(zip(self.stations_xy, self.modes, strict=True))]
        return make_scene(tick=t, stations=stations, robots=robots)

    def run(self, n: int) -> None:
        self.tick += n
        self.scores[0, 0] += n // 25
        self.dispensed[0] += n // 25


class FakeSource:
    """A source for ``ViewServer`` (swarmevo.viz.live's interface) over :class:`FakeBatch`,
    so the server's tests run without compiling the arena kernel."""

    mode = "setup"

    def __init__(self, n_robots: int = 2) -> None:
        self.batch = FakeBatch(n_robots, phases=(0, 3))
        self.label, self.note, self.end = "fake arena", "a stand-in", None
        self.advanced = 0
        self.closed = False

    @property
    def tick(self) -> int:
        return self.batch.tick

    def advance(self, n: int) -> None:
        self.batch.run(n)
        self.advanced += n

    def frame(self) -> dict:
        n = self.batch.n_robots
        return {"t": "frame", "tick": self.batch.tick, "scene": self.batch.scene(0),
                "scores": [float(s) for s in self.batch.scores[0]],
                "islands": [{"best": None, "size": 3} for _ in range(n)], "migrations": [],
                "perf": [], "dispensed": int(self.batch.dispensed[0]), "finished": False}

    def robot_detail(self, r: int) -> dict | None:
        if not 0 <= r < self.batch.n_robots:
            return None
        return {"robot": r, "tick": self.batch.tick, "sensors": [0.0] * 12,
                "outputs": [0.5, -0.5], "island": None, "genome_key": f"fake-{r}",
                "genome": {"nodes": [], "links": [], "genes": 0, "hidden": 0, "n_links": 0}}

    def close(self) -> None:
        self.closed = True
