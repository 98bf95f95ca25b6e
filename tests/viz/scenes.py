"""Hand-made scene descriptions for the viz tests (docs/design.md "Scene description").

They follow docs/spec.md §4's defaults (2 x 2 m, 0.25 m stripes counter-clockwise from
the lower-left corner starting black, three green boxes) with positions
chosen by the test, so the tests need no arena code.
"""

from __future__ import annotations

import math

BLACK, GREEN, RED, BLUE = [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]


def stripes(width: float = 2.0, height: float = 2.0, length: float = 0.25) -> list[dict]:
    """Wall stripe segments along the perimeter, counter-clockwise, first black (docs/spec.md §4)."""
    corners = [(0.0, 0.0), (width, 0.0), (width, height), (0.0, height), (0.0, 0.0)]
    walls, s = [], 0.0
    for (ax, ay), (bx, by) in zip(corners[:-1], corners[1:], strict=True):
        side = math.hypot(bx - ax, by - ay)
        t = 0.0
        while t < side - 1e-12:
            k = int(round(s / length, 9))  # stripe index along the whole perimeter
            end = min(side, t + (length - (s - k * length)))
            f0, f1 = t / side, end / side
            walls.append({"x0": ax + (bx - ax) * f0, "y0": ay + (by - ay) * f0,
                          "x1": ax + (bx - ax) * f1, "y1": ay + (by - ay) * f1,
                          "color": BLACK if k % 2 == 0 else GREEN})
            s += end - t
            t = end
    return walls


def station(x: float, y: float, color=RED, supply: int = 20, mode: str = "red_blinking",
            occupant=None) -> dict:
    return {"x": x, "y": y, "radius": 0.05, "supply": supply, "max_supply": 20, "mode": mode,
            "color": list(color), "occupant": occupant}


def robot(x: float, y: float, heading: float = 0.0, sensors=None) -> dict:
    return {"x": x, "y": y, "heading": heading, "radius": 0.03, "color": list(BLUE),
            "fov": math.radians(72.0),
            "proximity_angles": [math.radians(24.0), 0.0, math.radians(-24.0)],
            "proximity_range": 0.1, "sensors": sensors if sensors is not None else [0.0] * 12}


def make_scene(tick: int = 0, stations=None, robots=None) -> dict:
    boxes = [{"x0": x, "y0": y, "x1": x + 0.3, "y1": y + 0.3, "color": [0.0, g, 0.0]}
             for (x, y), g in zip([(0.4, 0.4), (1.3, 0.5), (0.8, 1.3)], [0.35, 0.55, 0.75],
                                  strict=True)]
    return {"width": 2.0, "height": 2.0, "tick": tick, "walls": stripes(), "boxes": boxes,
            "stations": stations if stations is not None else [station(1.0, 1.0)],
            "robots": robots if robots is not None else [robot(0.3, 1.6)]}
