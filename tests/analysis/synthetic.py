"""Synthetic result directories in the shapes of docs/design.md "Results".

The runner is built elsewhere; these writers let the analysis be tested on
known data: planted factor effects, missing windows, a single replicate, a
missing evaluations file.
"""

from __future__ import annotations

from itertools import product
from pathlib import Path

import numpy as np
import pandas as pd

# Planted log-scale effects, close to Table II.
PLANTED = {
    "Intercept": 5.5, "Network": 0.75, "Struct": 1.0, "Rec": 0.0,
    "Network:Struct": -0.4, "Network:Rec": 0.3, "Struct:Rec": -0.2,
}

STRUCTURAL = [
    # name, network, structural, recombination
    (("H-" if n else "P-") + ("Rec-" if r else "") + ("Struct" if s else ""), "H" if n else "P",
     bool(s), bool(r))
    for n, s, r in product((0, 1), repeat=3)
]
STRUCTURAL = [(name.rstrip("-"), net, s, r) for name, net, s, r in STRUCTURAL]


def log_mean(net: str, s: bool, r: bool) -> float:
    n = float(net == "H")
    s, r = float(s), float(r)
    p = PLANTED
    return (p["Intercept"] + p["Network"] * n + p["Struct"] * s + p["Rec"] * r
            + p["Network:Struct"] * n * s + p["Network:Rec"] * n * r + p["Struct:Rec"] * s * r)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def write_config(d: Path, name: str, treatments: list[dict], ticks: int, window: int,
                 replicates: int, endpoints: list[dict], scale: float | None = None) -> None:
    lines = [f'name = "{name}"', "seed = 1", f"replicates = {replicates}",
             f"ticks = {ticks}", f"window_ticks = {window}"]
    if scale is not None:
        lines.append(f"scale = {scale}")
    lines += ["", "[arena]", "n_stations = 10", "", "[ea]", "mu = 10", ""]
    for t in treatments:
        lines.append("[[treatments]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in t.items()]
        lines.append("")
    for e in endpoints:
        lines.append("[[analysis.endpoints]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in e.items()]
        lines.append("")
    (d / "experiment.toml").write_text("\n".join(lines))


def write_windows(d: Path, rows: list[dict]) -> None:
    df = pd.DataFrame(rows).astype({"replicate": "int64", "window": "int64",
                                    "tick_first": "int64", "tick_last": "int64",
                                    "performance": "int64"})
    df.to_parquet(d / "windows.parquet", index=False)


def write_evaluations(d: Path, treatments: list[str], replicates: int, ticks: int,
                      period: int, rng: np.random.Generator) -> None:
    rows = []
    for t, rep, robot in product(treatments, range(replicates), range(4)):
        migr = 0
        for tick in range(0, ticks, period):
            rec = bool(rng.random() < 0.4)
            migr += int(rng.random() < 0.2)
            hidden = int(rng.integers(0, 8)) if t.startswith("H") or len(t) == 1 else 0
            rows.append({"treatment": t, "replicate": rep, "robot": robot, "tick": tick,
                         "score": float(rng.integers(0, 30)),
                         "genome_size": hidden + int(rng.integers(20, 140)), "hidden": hidden,
                         "recombinant": rec,
                         "mate_similarity": float(rng.uniform(0.5, 0.98)) if rec else np.nan,
                         "migrations": migr})
    pd.DataFrame(rows).to_parquet(d / "evaluations.parquet", index=False)


def structural_results(d: Path, replicates: int = 10, ticks: int = 200_000,
                       window: int = 10_000, sd: float = 0.1, seed: int = 0,
                       zeros: int = 0, evaluations: bool = True,
                       drop: float = 0.0) -> Path:
    """The 2x2x2 factorial at scale 0.1 with the PLANTED effects at every window."""
    rng = np.random.default_rng(seed)
    d.mkdir(parents=True, exist_ok=True)
    sched = [{"kind": "change", "tick": 0, "mode": "red_blinking"},
             {"kind": "gradual", "start": ticks // 20, "end": ticks // 2,
              "mode": "blue_blinking"}]
    treatments = [{"name": n, "network": net, "structural": s, "recombination": r,
                   "population": f"prepared-{net}", "schedule": sched}
                  for n, net, s, r in STRUCTURAL]
    write_config(d, "structural", treatments, ticks, window, replicates,
                 [{"tick": ticks, "treatments": []}], scale=0.1)
    rows = []
    last = ticks // window - 1
    for (n, net, s, r), rep in product(STRUCTURAL, range(replicates)):
        for w in range(ticks // window):
            if drop and w != last and rng.random() < drop:
                continue
            perf = np.exp(log_mean(net, s, r) + rng.normal(0, sd))
            rows.append({"treatment": n, "replicate": rep, "window": w,
                         "tick_first": w * window, "tick_last": (w + 1) * window - 1,
                         "performance": round(perf)})
    # plant zeros in the endpoint window
    ends = [i for i, row in enumerate(rows) if row["window"] == last]
    for i in rng.choice(ends, size=zeros, replace=False):
        rows[i]["performance"] = 0
    write_windows(d, rows)
    if evaluations:
        write_evaluations(d, [t[0] for t in STRUCTURAL], replicates, ticks, 2500 * 4, rng)
    return d


def incremental_results(d: Path, replicates: int = 6, seed: int = 1,
                        evaluations: bool = False) -> Path:
    """Treatments A-D at scale 0.01: endpoints at 30k (A-C) and 50k (A-D)."""
    rng = np.random.default_rng(seed)
    d.mkdir(parents=True, exist_ok=True)
    ticks, window = 50_000, 1_000
    scheds = {
        "A": [{"kind": "change", "tick": 0, "mode": "red_shining"},
              {"kind": "gradual", "start": 11_000, "end": 20_000, "mode": "red_blinking"},
              {"kind": "gradual", "start": 31_000, "end": 40_000, "mode": "blue_blinking"}],
        "B": [{"kind": "change", "tick": 0, "mode": "red_shining"},
              {"kind": "change", "tick": 15_000, "mode": "red_blinking"},
              {"kind": "change", "tick": 35_000, "mode": "blue_blinking"}],
        "C": [{"kind": "change", "tick": 0, "mode": "red_blinking"},
              {"kind": "change", "tick": 35_000, "mode": "blue_blinking"}],
        "D": [{"kind": "change", "tick": 0, "mode": "blue_blinking"}],
    }
    treatments = [{"name": n, "network": "H", "structural": True, "recombination": True,
                   "population": "random-H", "schedule": s} for n, s in scheds.items()]
    write_config(d, "incremental", treatments, ticks, window, replicates,
                 [{"tick": 30_000, "treatments": ["A", "B", "C"]},
                  {"tick": 50_000, "treatments": ["A", "B", "C", "D"]}], scale=0.01)
    base = {"A": 300, "B": 300, "C": 150, "D": 200}
    rows = [{"treatment": n, "replicate": rep, "window": w, "tick_first": w * window,
             "tick_last": (w + 1) * window - 1,
             "performance": max(0, round(rng.normal(base[n] if w < 35 else 250, 20)))}
            for n in scheds for rep in range(replicates) for w in range(ticks // window)]
    write_windows(d, rows)
    if evaluations:
        write_evaluations(d, list(scheds), replicates, ticks, 2500, rng)
    return d
