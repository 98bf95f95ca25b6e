"""How fast the batched tick could be with a free vision sensor (a developer's tool).

How far the batched tick can get ahead of VMAS ``discovery`` depends on vision: on a
machine where CPU torch is fast, a ratio asked of the tick can lie beyond what any
exact vision sensor allows; this tool measures the bound instead of arguing it. It
copies the package it runs from (a checkout on ``PYTHONPATH``, else the installed
one) to a temporary folder, replaces the vision call
in ``swarmevo/arena/sensors.py`` by nine zeros (proximity, networks, motion,
collisions, stations, encounters and schedules all stay), and times the
batch of ``swarmevo bench`` (64 arenas, paper-size H networks, all threads)
with the real package and with the copy, in alternating rounds, each in its
own process. With ``vmas`` importable it measures VMAS ``discovery`` in the
same run too (:func:`swarmevo.benchmarks.peers.bench_vmas`) and prints both
ratios. The tick without vision is the fastest any change to vision can make
the tick: if even it falls short of a ratio, no exact sensor reaches it.

Run: ``python -m tools.ceiling [--rounds 3]`` (a few minutes:
both versions compile once, the copy without Numba's cache of the real one).
The robots of the copy see nothing but their proximity sensors, so they
move differently; the cost of the rest of the tick barely depends on where
they drive (``swarmevo bench``'s ``physics_stations_us`` and
``network_us`` are about the same in both).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["VISION_CALL", "copy_without_vision", "main", "measure", "without_vision"]

#: The vision call of ``sensors`` that the copy drops (out[0:9] become zeros).
VISION_CALL = (
    "    _vision_core(px, py, ch, sh, self_idx, width, height, stripe_len, wall_col,\n"
    "                 boxes, box_col, discs, disc_col, fov, 3, out, 0, scratch)\n")
_ZEROS = "    for k in range(9):  # the ceiling copy: no vision\n        out[k] = 0.0\n"

# one measurement in a fresh process: the batch of `swarmevo bench`
_MEASURE = """
import json
from swarmevo.benchmarks.arena import _batch, _rate
batch = _batch({arenas}, 1)
batch.run({ticks})  # compiles (or loads the cache) and warms up
print(json.dumps({{"rate": _rate(batch, {ticks}, {repeats})}}))
"""


def without_vision(sensors_source: str) -> str:
    """``sensors.py``'s text with the vision call replaced by zeros; ``ValueError`` when
    the call is not found (sensors.py changed: update :data:`VISION_CALL`)."""
    if sensors_source.count(VISION_CALL) != 1:
        raise ValueError("the vision call of swarmevo/arena/sensors.py was not found; "
                         "update tools.ceiling.VISION_CALL")
    return sensors_source.replace(VISION_CALL, _ZEROS)


def _package() -> Path:
    """The folder of the swarmevo package this process runs (a checkout's
    ``src/swarmevo`` when it is on ``PYTHONPATH``, else the installed one)."""
    import swarmevo

    return Path(swarmevo.__file__).resolve().parent


def copy_without_vision(folder: Path) -> Path:
    """Copy this process's package into ``folder/swarmevo`` without vision; returns
    ``folder`` (to put on ``PYTHONPATH``)."""
    src = _package()
    dest = Path(folder) / "swarmevo"
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    sensors = dest / "arena" / "sensors.py"
    sensors.write_text(without_vision(sensors.read_text()))
    return Path(folder)


def _run(pythonpath: str, arenas: int, ticks: int, repeats: int) -> float:
    env = dict(os.environ)
    env["PYTHONPATH"] = pythonpath
    code = _MEASURE.format(arenas=arenas, ticks=ticks, repeats=repeats)
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the measurement failed:\n{done.stderr[-2000:]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["rate"])


def measure(rounds: int = 3, arenas: int = 64, ticks: int = 5000, repeats: int = 3,
            vmas: bool = True) -> dict[str, Any]:
    """Batch robot-ticks/s with and without vision, one figure per alternating round
    (each the best of ``repeats`` timed runs); with ``vmas`` (and vmas importable) VMAS
    ``discovery`` once per round as well, and the ratios when it ran in every round."""
    from swarmevo.benchmarks.peers import bench_vmas, vmas_available

    with_vision: list[float] = []
    no_vision: list[float] = []
    vmas_rates: list[float] = []
    with tempfile.TemporaryDirectory(prefix="swarmevo-ceiling-") as tmp:
        folder = str(copy_without_vision(Path(tmp)))
        real = str(_package().parent)  # both processes run this process's code
        for _ in range(rounds):
            with_vision.append(_run(real, arenas, ticks, repeats))
            no_vision.append(_run(folder, arenas, ticks, repeats))
            if vmas and vmas_available():
                v = bench_vmas()
                if "vmas_discovery_agent_steps_per_s" in v:
                    vmas_rates.append(float(v["vmas_discovery_agent_steps_per_s"]))
    out: dict[str, Any] = {"rounds": rounds, "arenas": arenas, "ticks": ticks,
                           "batch_robot_ticks_per_s": with_vision,
                           "batch_without_vision_robot_ticks_per_s": no_vision}
    if vmas_rates and len(vmas_rates) == rounds:  # a round without VMAS has no ratio
        out["vmas_discovery_agent_steps_per_s"] = vmas_rates
        out["batch_over_vmas"] = [w / v for w, v in zip(with_vision, vmas_rates, strict=True)]
        out["without_vision_over_vmas"] = [n / v for n, v in zip(no_vision, vmas_rates,
                                                                 strict=True)]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.ceiling",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds")
    parser.add_argument("--arenas", type=int, default=64, help="arenas in the batch")
    parser.add_argument("--ticks", type=int, default=5000, help="ticks per timed run")
    parser.add_argument("--no-vmas", action="store_true", help="do not measure VMAS")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.arenas < 1 or args.ticks < 1:
        print("ceiling: --rounds, --arenas and --ticks must be at least 1", file=sys.stderr)
        return 2
    try:
        res = measure(args.rounds, args.arenas, args.ticks, vmas=not args.no_vmas)
    except (ValueError, RuntimeError) as err:
        print(f"ceiling: {err}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    for k in range(args.rounds):
        line = (f"round {k + 1}: batch {res['batch_robot_ticks_per_s'][k] / 1e6:.2f} M, "
                f"without vision {res['batch_without_vision_robot_ticks_per_s'][k] / 1e6:.2f} M "
                "robot-ticks/s")
        if "vmas_discovery_agent_steps_per_s" in res:
            line += (f"; VMAS {res['vmas_discovery_agent_steps_per_s'][k] / 1e3:.0f} k "
                     f"agent-steps/s: {res['batch_over_vmas'][k]:.1f} x, without vision "
                     f"{res['without_vision_over_vmas'][k]:.1f} x")
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
